// One training run as a library object: the loop, checkpoints and resume,
// metrics and policy writing, interrupt handling, the final evaluation and the
// summary, for every learner (DePAint, CMIX) and backend (in-process, MPI).
// The `depaint train` command and the Python package's `depaint.train` are two
// thin callers of `train()`; neither repeats any of it.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "algo/figures.hpp"
#include "io/config.hpp"
#include "io/metrics.hpp"
#include "io/policy_file.hpp"

namespace depaint::run {

struct TrainOptions {
  std::string out_dir = "runs/train";  // config.toml, metrics.csv, policy.bin, summary.json, curves.png
  bool resume = false;                 // continue the run in out_dir from its checkpoints (see resume_config)
  bool force = false;                  // replace a run already in out_dir (without it, that is an error)
  bool plot = true;                    // curves.png at the end
  bool catch_signals = true;           // SIGINT/SIGTERM stop the run between iterations (and keep it)
  bool private_metrics = false;        // mpi: no logging gather; each rank writes metrics.rank<i>.csv
  std::string audit_dir;               // mpi: each rank lists every message it sends in DIR/rank<i>.txt
  bool catch_hangup = true;            // SIGHUP (terminal or ssh closed) too, when catch_signals
  // Said at once even to a quiet caller: a run under mpirun that is stopping (mpirun
  // kills the ranks soon after a signal, so a message after saving may be lost).
  std::function<void(const std::string&)> notice;
  // Why a run stopped on a numerical failure, said by the writing process once
  // the last good policy is on disk (before the MPI ranks exit); empty: nowhere.
  std::function<void(const std::string&)> error;
  // The resolved configuration, as the run starts, goes here; empty: nowhere.
  std::function<void(const std::string&)> log;
};

// Called after every iteration with the row just appended to metrics.csv (team
// figures; on MPI only on the process that writes them). Return false to stop
// the run there: it ends as an interrupt does, with everything reported kept.
using IterationCallback = std::function<bool(const io::MetricsRow& row)>;

enum class RunStatus {
  kCompleted,  // every iteration ran; summary.json written
  kStopped,    // the callback returned false, or SIGINT/SIGTERM arrived
  kNonFinite,  // a non-finite update (not applied); the last good policy is saved
};

struct TrainResult {
  RunStatus status = RunStatus::kCompleted;
  int iterations_done = 0;
  std::string message;              // why it stopped early (kStopped, kNonFinite)
  bool writes_team_outputs = true;  // false on MPI ranks other than 0
  std::string out_dir, config_path, metrics_path, policy_path, summary_path, plot_path;  // plot_path "" without a plot
  std::string plot_error;  // the plot could not be made (the run itself is fine)
  nlohmann::json summary;  // summary.json's content (kCompleted, on the writing process)
  int resumed_from = -1;   // the checkpoint iteration a resumed run continued from (-1: not resumed)
  std::string traffic;     // MPI: this process's learning traffic, one line ("" in-process)
};

// Runs `config` (already resolved and validated by io::load_config) to the end.
// Throws io::ConfigError for bad input (unwritable out_dir, bad topology, no
// checkpoint to resume from, wrong MPI rank count) before anything is trained.
TrainResult train(const io::RunConfig& config, const TrainOptions& options = {},
                  const IterationCallback& on_iteration = {});

// The configuration that continues the run in `out_dir`: its own config.toml,
// then `overrides` ("key=value", as --set). A setting given again must agree
// with the run's; only those that cannot change its numbers may differ
// (iterations, threads, backend, checkpoint_every, checkpoint_keep,
// comm_timeout_seconds, eval_episodes). `config_path` (may be empty), when
// given, must agree likewise. A finished run (summary.json) continues only when
// iterations is raised above what it ran. Throws io::ConfigError naming the keys.
io::RunConfig resume_config(const std::string& out_dir, const std::string& config_path,
                            const std::vector<std::string>& overrides);

// Decentralized evaluation of a saved team with the learner that made it
// (config.algorithm): member j acts from agent j's own copy.
algo::EvaluationResult evaluate(const io::RunConfig& config, const std::vector<std::vector<float>>& thetas,
                                int episodes, std::uint64_t seed);
// A reference team (algo::controller_names: "random" or one of the task's
// scripted controllers) on the config's task, scored as `evaluate` scores a saved
// team: the same episodes for the same seed. Unknown names: io::ConfigError.
algo::EvaluationResult evaluate_controller(const io::RunConfig& config, const std::string& name, int episodes,
                                           std::uint64_t seed);
// An evaluation as summary.json's "evaluation" (and `depaint eval --json`) hold it:
// every figure, and "standard_error" with each figure's standard error.
nlohmann::json evaluation_json(const algo::EvaluationResult& result);

// A saved team and the config embedded in it, checked to fit each other: the
// team size is the task's and layer_sizes are what the config's learner builds
// (eval and rollout both load through this). Throws io::PolicyError naming the file.
struct SavedTeam {
  io::PolicyFile policy;
  io::RunConfig config;  // the embedded one
};
SavedTeam load_saved_team(const std::string& path);
// The check load_saved_team makes, for a config changed after loading (rollout --set).
void check_team_fits(const io::PolicyFile& policy, const io::RunConfig& config, const std::string& path);

}  // namespace depaint::run
