// Pieces of `depaint train` shared by the in-process driver (train.cpp) and the
// MPI driver (train_mpi.cpp), so both write the same files the same way.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "algo/depaint.hpp"
#include "cli/commands.hpp"
#include "cli/progress.hpp"
#include "io/config.hpp"
#include "io/metrics.hpp"
#include "io/policy_file.hpp"

namespace depaint::cli {

io::MetricsRow row_of(const algo::IterationStats& s, double wall);

// After training (on the process that holds every agent's theta): the final
// decentralized evaluation, summary.json, the results on stdout, curves.png.
int finish_training(const TrainArgs& args, const io::RunConfig& config, const io::PolicyFile& policy,
                    const std::vector<io::MetricsRow>& rows, int iterations_done, int n);

// The part of an in-process training run that does not depend on the learner.
// `loop(stop)` runs the iterations, checks `stop()` (true once SIGINT or
// SIGTERM arrived) between them and returns true when it stopped early. On every
// way out the metrics are flushed and the policy saved; a non-finite update (not
// applied, so the saved policy is the last good one) returns kExitNonFinite, an
// interrupt kExitInterrupted, each with its message; otherwise 0, and the caller
// goes on to finish_training.
int run_training_loop(const TrainArgs& args, io::MetricsWriter& metrics, ProgressBar& progress,
                      const std::function<void()>& save_policy, const std::function<int()>& iterations_done,
                      const std::function<bool(const std::function<bool()>& stop)>& loop);

// `depaint train` with backend = "mpi" (one agent per MPI rank); errors clearly
// when this build has no MPI.
int run_train_mpi(const TrainArgs& args, const io::RunConfig& config);

}  // namespace depaint::cli
