// depaint train for CMIX (docs/cmix.md). The same loop, files and summary as the
// DePAint driver; only the learner differs.
#include "cli/train_cmix.hpp"

#include <chrono>
#include <filesystem>
#include <functional>
#include <iostream>

#include "algo/cmix.hpp"
#include "cli/progress.hpp"
#include "cli/train_shared.hpp"
#include "io/atomic_file.hpp"
#include "io/metrics.hpp"
#include "io/policy_file.hpp"

namespace depaint::cli {

namespace {

// policy.bin for CMIX: layer_sizes of one agent Q network ({4, hidden, K*5}); the
// container's n "local copies" are all the same joint parameters (agent 0's Q
// network, ..., agent n-1's), since centralized training has one parameter set.
io::PolicyFile policy_of(const algo::Cmix& learner, const std::string& config_toml) {
  io::PolicyFile file;
  file.num_agents = learner.num_agents();
  file.layer_sizes = learner.model().agent_net().sizes();
  file.config_toml = config_toml;
  file.theta.assign(static_cast<std::size_t>(learner.num_agents()), learner.agent_params());
  return file;
}

}  // namespace

int run_train_cmix(const TrainArgs& args, const io::RunConfig& config) {
  if (config.backend != "in_process")
    throw io::ConfigError("backend: CMIX is centralized; it runs with backend = \"in_process\" only");
  if (!args.resume_dir.empty() || config.checkpoint_every > 0)
    throw io::ConfigError("algorithm = \"cmix\": checkpoints and --resume are not supported (DePAint only)");
  const std::string resolved = io::to_toml(config);
  std::cout << "# resolved configuration\n" << resolved << std::flush;

  io::ensure_writable_dir(args.out_dir);
  const std::filesystem::path out(args.out_dir);
  io::write_file_atomic((out / "config.toml").string(), resolved);

  algo::Cmix learner(config.cmix, config.depaint, config.task);
  io::MetricsWriter metrics((out / "metrics.csv").string());
  ProgressBar progress(config.depaint.iterations, !args.quiet);
  const auto start = std::chrono::steady_clock::now();
  auto wall = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  auto record = [&](const algo::IterationStats& s) {
    metrics.append(row_of(s, wall()));
    if (progress.update(s)) metrics.flush();  // what the screen reported is on disk
  };
  auto save_policy = [&] { io::write_policy_file((out / "policy.bin").string(), policy_of(learner, resolved)); };

  const int code = run_training_loop(
      args, metrics, progress, save_policy, [&] { return learner.iterations_done(); },
      [&](const std::function<bool()>& stop) {
        record(learner.initialise());
        for (int t = 1; t <= config.depaint.iterations; ++t) {
          if (stop()) return true;
          record(learner.iterate());
        }
        return false;
      });
  if (code != 0) return code;
  return finish_training(args, config, policy_of(learner, resolved), metrics.rows(), learner.iterations_done(),
                         learner.num_agents());
}

}  // namespace depaint::cli
