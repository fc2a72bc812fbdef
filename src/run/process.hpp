// What differs between backends, for the trainer: who this process is, which
// communicator it built, and how it agrees with the other processes. The
// in-process backend is one process holding every agent; MPI is one agent per
// rank (run/process_mpi.cpp).
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "algo/learner.hpp"
#include "comm/communicator.hpp"
#include "comm/link_model.hpp"
#include "io/config.hpp"
#include "run/trainer.hpp"

namespace depaint::run {

struct Process {
  int rank = 0;
  bool root = true;  // writes the team outputs (config.toml, metrics.csv, policy.bin, summary.json)
  std::unique_ptr<comm::Communicator> comm;  // null for centralized learners
  // The minimum of a value over every process (resume agreement); identity in one process.
  std::function<int(int)> min_over_all = [](int v) { return v; };
  // True when any process asks to stop (signal agreement), so all stop after the same iteration.
  std::function<bool(bool)> any_over_all = [](bool v) { return v; };
  // Continue message numbering after a resume.
  std::function<void(int)> continue_at_iteration = [](int) {};
  // Every agent's policy copy, on the root (elsewhere: empty).
  std::function<std::vector<std::vector<float>>(const algo::Learner&)> team_policy;
  // One line about this process's traffic at the end (MPI), or "".
  std::function<std::string(const algo::Learner&, int iterations_ran)> traffic_report;
};

// The link model of a run (all zero: inactive), the same for every backend.
inline comm::LinkOptions link_options(const io::RunConfig& c) {
  comm::LinkOptions link;
  link.drop_rate = c.link_drop_rate;
  link.delay = c.link_delay;
  link.straggler_rate = c.straggler_rate;
  link.straggler_count = c.straggler_count;
  link.edge_down_rate = c.edge_down_rate;
  link.naive_tracking = c.lossy_tracking == "naive";
  link.seed = c.problem.seed;
  return link;
}

// The loop itself, the same for every backend (run/trainer.cpp).
TrainResult run_training(const io::RunConfig& config, const TrainOptions& options,
                         const IterationCallback& on_iteration, Process& process);

// backend = "mpi": the MPI session, the rank check and the communicator around run_training.
TrainResult train_mpi(const io::RunConfig& config, const TrainOptions& options, const IterationCallback& on_iteration);

// An error that rank 0 has already reported; other ranks exit with it silently.
struct ReportedError : io::ConfigError {
  using io::ConfigError::ConfigError;
};

}  // namespace depaint::run
