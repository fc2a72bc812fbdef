// depaint train for CMIX (docs/cmix.md). The same loop, files and summary as the
// DePAint driver; only the learner differs.
#include "cli/train_cmix.hpp"

#include <chrono>
#include <csignal>
#include <filesystem>
#include <iostream>

#include "algo/cmix.hpp"
#include "cli/progress.hpp"
#include "cli/train_shared.hpp"
#include "io/atomic_file.hpp"
#include "io/metrics.hpp"
#include "io/policy_file.hpp"

namespace depaint::cli {

namespace {

volatile std::sig_atomic_t g_cmix_interrupted = 0;
extern "C" void on_cmix_interrupt(int) { g_cmix_interrupted = 1; }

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

  std::signal(SIGINT, on_cmix_interrupt);
  std::signal(SIGTERM, on_cmix_interrupt);
  int exit_code = 0;
  try {
    record(learner.initialise());
    for (int t = 1; t <= config.depaint.iterations; ++t) {
      if (g_cmix_interrupted) {
        exit_code = kExitInterrupted;
        break;
      }
      record(learner.iterate());
    }
  } catch (const algo::NonFiniteError& e) {
    metrics.flush();
    save_policy();  // the failing update was not applied
    progress.finish();
    std::cerr << "error: " << e.what() << "\n  saved the last good policy and the metrics in " << args.out_dir
              << "\n";
    return kExitNonFinite;
  }
  metrics.flush();
  save_policy();
  progress.finish();
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  if (exit_code == kExitInterrupted) {
    std::cerr << "interrupted after iteration " << learner.iterations_done() << "; metrics and policy saved in "
              << args.out_dir << "\n";
    return exit_code;
  }
  return finish_training(args, config, policy_of(learner, resolved), metrics.rows(), learner.iterations_done(),
                         learner.num_agents());
}

}  // namespace depaint::cli
