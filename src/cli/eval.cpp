// depaint eval: run a saved team (decentralized execution) and print the same
// figures training reports.
#include <iostream>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "env/registry.hpp"
#include "io/config.hpp"
#include "io/metrics.hpp"  // format_double
#include "io/policy_file.hpp"
#include "run/trainer.hpp"

namespace depaint::cli {

namespace {

void print_line(const std::string& name, double value, double error) {
  std::cout << name << std::string(name.size() < 22 ? 22 - name.size() : 1, ' ') << value << " \u00b1 " << error
            << "\n";
}

void print_figures(const algo::EvaluationResult& r) {
  const auto& se = r.standard_error;
  print_line("objective_return", r.objective_return, se.objective_return);
  print_line("utility_return", r.utility_return, se.utility_return);
  print_line("constraint_violation", r.constraint_violation, se.constraint_violation);
  print_line("peak_violation_rate", r.peak_violation_rate, se.peak_violation_rate);
  for (std::size_t k = 0; k < r.per_type.size(); ++k)
    print_line(r.per_type[k].first, r.per_type[k].second, k < se.per_type.size() ? se.per_type[k].second : 0.0);
}

// --controller: a reference team on the task of --config/--set (no policy file).
int run_controller_eval(const EvalArgs& args) {
  const io::RunConfig config = io::load_config(args.config_path, args.overrides);
  const auto r = run::evaluate_controller(config, args.controller, args.episodes, args.seed);
  if (args.json) {
    nlohmann::json j = {{"controller", args.controller}, {"task", config.task.name}, {"seed", args.seed}};
    j.update(run::evaluation_json(r));
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << "controller            " << args.controller << "\n"
            << "task                  " << config.task.name << "\n"
            << "episodes              " << r.episodes << " (seed " << args.seed
            << "; each figure \u00b1 its standard error)\n";
  print_figures(r);
  return 0;
}

}  // namespace

int run_eval(const EvalArgs& args) {
  if (!args.controller.empty()) return run_controller_eval(args);
  if (args.policy_path.empty()) throw io::ConfigError("eval: give --policy FILE or --controller NAME");
  const run::SavedTeam saved = run::load_saved_team(args.policy_path);
  const io::PolicyFile& policy = saved.policy;
  io::RunConfig config = saved.config;
  const algo::LearnerSpec& learner = config.learner_spec();
  if (!args.actions.empty()) {
    if (learner.action_key.empty())
      throw io::ConfigError("eval --actions: " + learner.label +
                            " policies act greedily; they have no action "
                            "distribution to sample from or take the mode of");
    learner.option(learner.action_key)->set(config.learner, args.actions);
  }
  if (!args.reward_mode.empty()) {
    // Only what R_i pays changes; observations, utilities and peak margins are the same in every mode.
    if (env::find_task(config.task.name).option("reward_mode") == nullptr)
      throw io::ConfigError("eval --reward-mode: the task " + config.task.name + " has no env.reward_mode");
    config.task.set("reward_mode", args.reward_mode);
  }
  // M enters only the scored violation (Chat = C - M 1[K < k]), not what the team does: a run
  // trained with another M is compared with the others at theirs.
  if (args.peak_penalty >= 0) config.problem.peak_penalty = args.peak_penalty;
  // The embedded config says which learner wrote the file (CMIX: greedy max-min Q execution).
  const auto r = run::evaluate(config, policy.theta, args.episodes, args.seed);
  if (args.json) {
    nlohmann::json j = {{"policy", args.policy_path}, {"seed", args.seed}};
    if (!args.reward_mode.empty()) j["reward_mode"] = args.reward_mode;
    if (args.peak_penalty >= 0) j["peak_penalty"] = config.problem.peak_penalty;
    if (!learner.action_key.empty())
      j["actions"] =
          learner.action_rule(config.learner_settings()) == algo::ActionRule::kMostProbable ? "mode" : "sample";
    j.update(run::evaluation_json(r));
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << "policy                " << args.policy_path << "\n"
            << "task                  " << config.task.name << ", " << count_of(policy.num_agents, "agent")
            << (args.reward_mode.empty() ? "" : ", scored with reward_mode " + args.reward_mode)
            << (args.peak_penalty < 0 ? "" : ", violation with peak penalty " + io::format_double(args.peak_penalty))
            << "\n"
            << "episodes              " << r.episodes << " (seed " << args.seed
            << "; each figure \u00b1 its standard error)\n";
  print_figures(r);
  return 0;
}

}  // namespace depaint::cli
