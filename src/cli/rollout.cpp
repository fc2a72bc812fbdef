// depaint rollout: run a saved (or untrained) team decentralized and record
// every step as JSON Lines. depaint render: draw a recorded episode as an
// animated PNG and a summary PNG. Formats: docs/formats.md.
#include "cli/rollout.hpp"

#include <iostream>

#include <CLI/CLI.hpp>

#include "cli/validators.hpp"
#include "env/task.hpp"
#include "io/atomic_file.hpp"
#include "io/config.hpp"
#include "io/policy_file.hpp"
#include "run/trainer.hpp"
#include "viz/render.hpp"
#include "viz/rollout.hpp"

namespace depaint::cli {

namespace {

// --set may change how the task runs (horizon, box, thresholds) but not which
// bodies learn: the policy's networks are sized for its own team. Whatever
// task it is, a key that on its own changes the task's shape is refused.
void check_same_team(const env::TaskConfig& trained, const env::TaskConfig& asked, const std::string& path) {
  const auto refuse = [&](const std::string& key, const std::string& was, const std::string& now) {
    throw io::ConfigError("--set " + key + "=" + now + ": the policy " + path + " was trained with " + key + " = " +
                          was + "; a policy cannot run a different team (train one for it)");
  };
  if (asked.name != trained.name) refuse("env.name", trained.name, asked.name);
  const env::TaskShape shape = env::task_shape(trained);
  const auto same_team = [&](const env::TaskShape& other) {
    return other.num_agents == shape.num_agents && other.state_dim == shape.state_dim &&
           other.agent_types == shape.agent_types;
  };
  for (const auto& [key, value] : asked.options.values()) {
    if (trained.options.has(key) && trained.options.value(key) == value) continue;
    env::TaskConfig one_change = trained;
    one_change.set(key, value);
    bool same = false;
    try {
      same = same_team(env::task_shape(one_change));
    } catch (const std::invalid_argument&) {
      same = false;  // valid only together with other changes: still not the trained team
    }
    if (!same)
      refuse("env." + key, trained.options.has(key) ? env::option_text(trained.options.value(key)) : "(default)",
             env::option_text(value));
  }
  if (!same_team(env::task_shape(asked)))
    throw io::ConfigError("--set: together these [env] changes give another team than the policy " + path +
                          " was trained for; a policy cannot run a different team (train one for it)");
}

int run_rollout(const VizArgs& a) {
  if (a.random && !a.policy_path.empty())
    throw io::ConfigError("rollout: --random records an untrained team; drop --policy or --random");
  if (!a.random && a.policy_path.empty())
    throw io::ConfigError("rollout: give --policy FILE (a trained team) or --random (an untrained one)");
  if (a.random && a.config_path.empty() && a.overrides.empty())
    throw io::ConfigError(
        "rollout --random: no task given; name one with --config FILE and/or --set key=value "
        "(e.g. --set agents=3)");
  if (!a.random && !a.config_path.empty())
    throw io::ConfigError("rollout: --config is for --random; a policy runs the task embedded in " + a.policy_path +
                          " (change it with --set)");

  io::RunConfig config;
  std::vector<std::vector<float>> team;
  std::string label;
  if (a.random) {
    config = io::load_config(a.config_path, a.overrides);
    team = viz::untrained_team(config);
    label = "random";
  } else {
    run::SavedTeam saved = run::load_saved_team(a.policy_path);  // PolicyError: exit code 2
    io::PolicyFile& policy = saved.policy;
    const std::string source = a.policy_path + " (embedded config)";
    const io::RunConfig& trained = saved.config;
    // Another task first: its keys would not fit the embedded config's [env].
    std::vector<std::string> naming{"env.name=" + trained.task.name};
    naming.insert(naming.end(), a.overrides.begin(), a.overrides.end());
    if (const std::string asked = io::task_chosen_by(naming); asked != trained.task.name)
      check_same_team(trained.task, env::TaskConfig{asked, {}}, a.policy_path);
    config = io::parse_config(policy.config_toml, source, a.overrides);
    check_same_team(trained.task, config.task, a.policy_path);
    run::check_team_fits(policy, config, a.policy_path);
    team = std::move(policy.theta);
    label = a.policy_path;
  }
  const viz::Rollout r = viz::record_rollout(config, team, a.episodes, a.seed, label);
  viz::write_rollout(a.rollout_out, r);
  double returns = 0;
  std::size_t steps = 0;
  for (const auto& ep : r.episodes) {
    returns += viz::team_return(ep, ep.steps.size());
    steps += ep.steps.size();
  }
  std::cout << a.rollout_out << ": " << r.episodes.size() << " episodes, " << steps << " steps, mean team return "
            << returns / static_cast<double>(r.episodes.size()) << "\n";
  return 0;
}

// --episodes "0,2,5" or "1-3" (or both: "0,2-4"), in the order given.
std::vector<int> parse_episode_list(const std::string& text) {
  std::vector<int> out;
  std::size_t start = 0;
  auto bad = [&] {
    return viz::RolloutError("--episodes " + text + ": expected episode numbers such as 0,1,2 or a range 0-3");
  };
  while (start <= text.size()) {
    std::size_t end = text.find(',', start);
    if (end == std::string::npos) end = text.size();
    const std::string item = text.substr(start, end - start);
    const std::size_t dash = item.find('-');
    auto number = [&](const std::string& t) {
      if (t.empty() || t.size() > 9 || t.find_first_not_of("0123456789") != std::string::npos) throw bad();
      return std::stoi(t);
    };
    if (dash == std::string::npos) {
      out.push_back(number(item));
    } else {
      const int lo = number(item.substr(0, dash)), hi = number(item.substr(dash + 1));
      if (hi < lo) throw bad();
      if (hi - lo > 100000) throw viz::RolloutError("--episodes " + text + ": too many episodes");
      for (int e = lo; e <= hi; ++e) out.push_back(e);
    }
    start = end + 1;
  }
  if (out.empty()) throw bad();
  return out;
}

int run_render(const VizArgs& a) {
  const viz::RenderOutputs outs = viz::render_outputs(a.render_out);  // the format first: no work for a bad name
  viz::ViewMode mode = viz::ViewMode::episode;
  if (a.view == "box")
    mode = viz::ViewMode::box;
  else if (a.view != "episode")
    throw viz::RolloutError("--view " + a.view + ": choose episode (zoom to the episode) or box (the task's box)");
  const viz::Rollout r = viz::read_rollout(a.render_in);
  const std::vector<int> episodes =
      a.episode_list.empty() ? std::vector<int>{a.episode} : parse_episode_list(a.episode_list);
  const std::string summary = viz::render_summary_png(r, episodes.front(), a.size, mode);
  const viz::Animation animation = viz::render_animation(r, episodes, a.size, a.delay_ms, mode);
  if (outs.format == "mp4") {
    viz::write_mp4(animation, outs.animation);
  } else {
    io::write_file_atomic(outs.animation, outs.format == "gif"
                                              ? viz::encode_gif(animation)
                                              : viz::assemble_apng(animation.png, animation.delays_ms));
  }
  io::write_file_atomic(outs.summary, summary);
  std::cout << outs.summary << "\n" << outs.animation << "\n";
  return 0;
}

}  // namespace

void add_viz_commands(CLI::App& app, VizArgs& a) {
  a.rollout_cmd = app.add_subcommand("rollout", "record every step of a team's episodes (JSON Lines)");
  a.rollout_cmd->add_option("--policy", a.policy_path, "policy.bin from a training run");
  a.rollout_cmd->add_flag("--random", a.random, "an untrained team instead (theta^0 of the config's seed)");
  a.rollout_cmd->add_option("--config", a.config_path, "with --random: TOML config of the task")
      ->check(CLI::ExistingFile);
  a.rollout_cmd->add_option("--set", a.overrides, "override a config key: key=value (repeatable; not the team size)");
  a.rollout_cmd->add_option("--episodes", a.episodes, "episodes")->capture_default_str()->check(cli::positive_count());
  a.rollout_cmd->add_option("--seed", a.seed, "seed of the episodes (as in eval)")->capture_default_str();
  a.rollout_cmd->add_option("--out", a.rollout_out, "rollout file to write (.jsonl)")->required();

  a.render_cmd = app.add_subcommand(
      "render", "draw recorded episodes: a summary PNG and an animation (format from --out's extension)");
  a.render_cmd->add_option("rollout", a.render_in, "rollout file from `depaint rollout`")->required();
  a.render_cmd
      ->add_option("--out", a.render_out,
                   "X.png: summary X.png + animated X_anim.png; X.apng, X.gif, X.mp4 (ffmpeg): the "
                   "animation X.* + summary X_summary.png")
      ->required();
  a.render_cmd->add_option("--episode", a.episode, "episode to draw (0-based)")->capture_default_str();
  a.render_cmd
      ->add_option("--episodes", a.episode_list,
                   "several episodes played one after another in the animation: 0,1,2 or 0-2 "
                   "(the summary shows the first)")
      ->excludes(a.render_cmd->get_option("--episode"));
  a.render_cmd
      ->add_option("--view", a.view,
                   "episode: zoom to what the episode visits; box: the task's box plus a margin, the same "
                   "scale for every team")
      ->capture_default_str();
  a.render_cmd->add_option("--size", a.size, "image side in pixels")->capture_default_str();
  a.render_cmd->add_option("--delay", a.delay_ms, "milliseconds per animation frame")
      ->capture_default_str()
      ->check(CLI::Range(1, 60000));
}

bool viz_command_selected(const VizArgs& a) {
  return (a.rollout_cmd && *a.rollout_cmd) || (a.render_cmd && *a.render_cmd);
}

int run_viz_command(const VizArgs& a) { return *a.rollout_cmd ? run_rollout(a) : run_render(a); }

}  // namespace depaint::cli
