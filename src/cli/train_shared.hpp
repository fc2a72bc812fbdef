// Pieces of `depaint train` shared by the in-process driver (train.cpp) and the
// MPI driver (train_mpi.cpp), so both write the same files the same way.
#pragma once

#include <string>
#include <vector>

#include "algo/depaint.hpp"
#include "cli/commands.hpp"
#include "io/config.hpp"
#include "io/metrics.hpp"
#include "io/policy_file.hpp"

namespace depaint::cli {

io::MetricsRow row_of(const algo::IterationStats& s, double wall);

// After training (on the process that holds every agent's theta): the final
// decentralized evaluation, summary.json, the results on stdout, curves.png.
int finish_training(const TrainArgs& args, const io::RunConfig& config, const io::PolicyFile& policy,
                    const std::vector<io::MetricsRow>& rows, int iterations_done, int n);

// `depaint train` with backend = "mpi" (one agent per MPI rank); errors clearly
// when this build has no MPI.
int run_train_mpi(const TrainArgs& args, const io::RunConfig& config);

}  // namespace depaint::cli
