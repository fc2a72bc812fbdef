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
    nlohmann::json j = {{"policy", args.policy_path},
                        {"episodes", r.episodes},
                        {"seed", args.seed},
                        {"objective_return", r.objective_return},
                        {"utility_return", r.utility_return},
                        {"constraint_violation", r.constraint_violation},
                        {"peak_violation_rate", r.peak_violation_rate}};
    for (const auto& [name, value] : r.per_type) j[name] = value;
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << "policy                " << args.policy_path << "\n"
            << "task                  " << config.task.name << ", " << policy.num_agents << " agents\n"
            << "episodes              " << r.episodes << " (seed " << args.seed << ")\n"
            << "objective_return      " << r.objective_return << "\n"
            << "utility_return        " << r.utility_return << "\n"
            << "constraint_violation  " << r.constraint_violation << "\n"
            << "peak_violation_rate   " << r.peak_violation_rate << "\n";
  for (const auto& [name, value] : r.per_type) std::cout << name << "  " << value << "\n";
  return 0;
}

}  // namespace depaint::cli
