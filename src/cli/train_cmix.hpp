// `depaint train` with algorithm = "cmix": the centralized baseline, writing the
// same config.toml, metrics.csv, policy.bin, summary.json and curves.png.
#pragma once

#include "cli/commands.hpp"
#include "io/config.hpp"

namespace depaint::cli {

int run_train_cmix(const TrainArgs& args, const io::RunConfig& config);

}  // namespace depaint::cli
