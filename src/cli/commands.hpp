// The depaint subcommands. Each returns the process exit code.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace depaint::cli {

struct TrainArgs {
  std::string config_path;  // empty: defaults only
  std::string out_dir = "runs/train";
  std::vector<std::string> overrides;  // key=value
  bool quiet = false;                  // no progress bar
  bool plot = true;                    // write DIR/curves.png at the end
  std::string resume_dir;              // continue the run in this folder from its checkpoints (= out_dir)
  bool force = false;                  // replace a run already in out_dir
  bool private_metrics = false;        // mpi: no logging gather; each rank writes metrics.rank<i>.csv
  std::string audit_dir;               // mpi: each rank lists every message it sends in DIR/rank<i>.txt
};
int run_train(const TrainArgs& args);

struct EvalArgs {
  std::string policy_path;
  std::string controller;              // instead of a policy: "random" or a task's controller
  std::string config_path;             // --controller: the task (empty: defaults)
  std::vector<std::string> overrides;  // --controller: key=value
  int episodes = 100;
  std::uint64_t seed = 12345;
  std::string actions;       // --policy: sample | mode; empty: the run's depaint.eval_actions
  std::string reward_mode;   // --policy: dense | sparse | delayed; empty: the run's env.reward_mode
  double peak_penalty = -1;  // --policy: M of the scored violation; < 0: the run's peak_penalty
  bool json = false;
};
int run_eval(const EvalArgs& args);

// "1 episode", "4 runs": a count and its noun.
inline std::string count_of(long long n, const std::string& noun) {
  return std::to_string(n) + " " + noun + (n == 1 ? "" : "s");
}

// Exit codes: 0 ok, 1 runtime failure, 2 bad input (config, paths, files), 3 numerical failure, 130 interrupted.
inline constexpr int kExitRuntime = 1, kExitBadInput = 2, kExitNonFinite = 3, kExitInterrupted = 130;

}  // namespace depaint::cli
