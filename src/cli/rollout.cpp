// depaint rollout: run a saved (or untrained) team decentralized and record
// every step as JSON Lines. depaint render: draw a recorded episode as an
// animated PNG and a summary PNG. Formats: docs/formats.md.
#include "cli/rollout.hpp"

#include <iostream>

#include <CLI/CLI.hpp>

#include "algo/depaint.hpp"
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
    throw io::ConfigError("rollout --random: no task given; name one with --config FILE and/or --set key=value "
                          "(e.g. --set agents=3)");
  if (!a.random && !a.config_path.empty())
    throw io::ConfigError("rollout: --config is for --random; a policy runs the task embedded in " + a.policy_path +
                          " (change it with --set)");

  io::RunConfig config;
  std::vector<std::vector<float>> team;
  std::string label;
  if (a.random) {
    config = io::load_config(a.config_path, a.overrides);
    if (config.algorithm != "depaint")
      throw io::ConfigError("rollout --random: algorithm = \"" + config.algorithm +
                            "\" is not supported (an untrained team is a DePAint policy)");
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
    if (trained.algorithm != "depaint")
      throw io::ConfigError("rollout: " + a.policy_path + " is a " + trained.algorithm +
                            " policy; rollout records DePAint teams only");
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

int run_render(const VizArgs& a) {
  const viz::Rollout r = viz::read_rollout(a.render_in);
  const std::string summary = viz::render_summary_png(r, a.episode, a.size);
  const std::string animation = viz::render_animation_apng(r, a.episode, a.size, a.delay_ms);
  const std::string anim_path = viz::animation_path(a.render_out);
  io::write_file_atomic(a.render_out, summary);
  io::write_file_atomic(anim_path, animation);
  std::cout << a.render_out << "\n" << anim_path << "\n";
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
  a.rollout_cmd->add_option("--episodes", a.episodes, "episodes")->capture_default_str()->check(CLI::PositiveNumber);
  a.rollout_cmd->add_option("--seed", a.seed, "seed of the episodes (as in eval)")->capture_default_str();
  a.rollout_cmd->add_option("--out", a.rollout_out, "rollout file to write (.jsonl)")->required();

  a.render_cmd = app.add_subcommand("render", "draw a recorded episode: FILE (summary PNG) and FILE_anim.png (APNG)");
  a.render_cmd->add_option("rollout", a.render_in, "rollout file from `depaint rollout`")->required();
  a.render_cmd->add_option("--out", a.render_out, "summary PNG; the animation goes beside it")->required();
  a.render_cmd->add_option("--episode", a.episode, "episode to draw (0-based)")->capture_default_str();
  a.render_cmd->add_option("--size", a.size, "image side in pixels")->capture_default_str();
  a.render_cmd->add_option("--delay", a.delay_ms, "milliseconds per animation frame")
      ->capture_default_str()->check(CLI::Range(1, 60000));
}

bool viz_command_selected(const VizArgs& a) {
  return (a.rollout_cmd && *a.rollout_cmd) || (a.render_cmd && *a.render_cmd);
}

int run_viz_command(const VizArgs& a) { return *a.rollout_cmd ? run_rollout(a) : run_render(a); }

}  // namespace depaint::cli
