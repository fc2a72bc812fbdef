// depaint eval: run a saved team (decentralized execution) and print the same
// figures training reports.
#include <iostream>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "io/config.hpp"
#include "io/policy_file.hpp"
#include "run/trainer.hpp"

namespace depaint::cli {

int run_eval(const EvalArgs& args) {
  const run::SavedTeam saved = run::load_saved_team(args.policy_path);
  const io::PolicyFile& policy = saved.policy;
  const io::RunConfig& config = saved.config;
  // The embedded config says which learner wrote the file (CMIX: greedy max-min Q execution).
  const auto r = run::evaluate(config, policy.theta, args.episodes, args.seed);
  if (args.json) {
    nlohmann::json j = {{"policy", args.policy_path}, {"seed", args.seed}};
    j.update(run::evaluation_json(r));
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  const auto& se = r.standard_error;
  auto line = [](const std::string& name, double value, double error) {
    std::cout << name << std::string(name.size() < 22 ? 22 - name.size() : 1, ' ') << value << " \u00b1 " << error
              << "\n";
  };
  std::cout << "policy                " << args.policy_path << "\n"
            << "task                  " << config.task.name << ", " << count_of(policy.num_agents, "agent") << "\n"
            << "episodes              " << r.episodes << " (seed " << args.seed << "; each figure \u00b1 its standard error)\n";
  line("objective_return", r.objective_return, se.objective_return);
  line("utility_return", r.utility_return, se.utility_return);
  line("constraint_violation", r.constraint_violation, se.constraint_violation);
  line("peak_violation_rate", r.peak_violation_rate, se.peak_violation_rate);
  for (std::size_t k = 0; k < r.per_type.size(); ++k)
    line(r.per_type[k].first, r.per_type[k].second, k < se.per_type.size() ? se.per_type[k].second : 0.0);
  return 0;
}

}  // namespace depaint::cli
