// depaint train: resolve the config, build the graph and the agents, run
// Algorithm 1, and leave config.toml, metrics.csv, policy.bin, summary.json and
// curves.png in the output folder.
#include <csignal>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>

#include <nlohmann/json.hpp>

#include "algo/cmix.hpp"
#include "algo/depaint.hpp"
#include "cli/checkpoint.hpp"
#include "cli/commands.hpp"
#include "cli/progress.hpp"
#include "cli/train_shared.hpp"
#include "cli/train_cmix.hpp"
#include "comm/in_process.hpp"
#include "graph/mixing.hpp"
#include "io/atomic_file.hpp"
#include "io/config.hpp"
#include "io/metrics.hpp"
#include "io/plot.hpp"
#include "io/policy_file.hpp"

namespace depaint::cli {

namespace {


io::PolicyFile policy_of(const algo::Depaint& learner, const std::string& config_toml) {
  io::PolicyFile file;
  file.num_agents = learner.num_agents();
  file.layer_sizes = learner.policy_net().sizes();
  file.config_toml = config_toml;
  for (std::size_t k = 0; k < learner.local_agents().size(); ++k) {
    const auto theta = learner.theta(static_cast<int>(k));
    file.theta.emplace_back(theta.begin(), theta.end());
  }
  return file;
}

}  // namespace

io::MetricsRow row_of(const algo::IterationStats& s, double wall) {
  io::MetricsRow row;
  row.iteration = s.iteration;
  row.env_steps = s.env_steps;
  row.objective_return = s.objective_return;
  row.utility_return = s.utility_return;
  row.constraint_violation = s.constraint_violation;
  row.peak_violation_rate = s.peak_violation_rate;
  row.consensus_error = s.consensus_error;
  row.lambda_mean = s.lambda_mean;
  row.wall_seconds = wall;
  row.extra = s.per_type;
  return row;
}

namespace {

volatile std::sig_atomic_t g_interrupted = 0;
extern "C" void on_interrupt(int) { g_interrupted = 1; }

}  // namespace

int run_training_loop(const TrainArgs& args, io::MetricsWriter& metrics, ProgressBar& progress,
                      const std::function<void()>& save_policy, const std::function<int()>& iterations_done,
                      const std::function<bool(const std::function<bool()>& stop)>& loop) {
  g_interrupted = 0;
  std::signal(SIGINT, on_interrupt);
  std::signal(SIGTERM, on_interrupt);
  bool stopped_early = false;
  try {
    stopped_early = loop([] { return g_interrupted != 0; });
  } catch (const algo::NonFiniteError& e) {
    metrics.flush();
    save_policy();  // the last good state: the failing update was not applied
    progress.finish();
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
    std::cerr << "error: " << e.what() << "\n  saved the last good policy and the metrics in "
              << args.out_dir << "\n";
    return kExitNonFinite;
  }
  metrics.flush();
  save_policy();
  progress.finish();
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  if (stopped_early) {
    std::cerr << "interrupted after iteration " << iterations_done() << "; metrics and policy saved in "
              << args.out_dir << "\n";
    return kExitInterrupted;
  }
  return 0;
}

namespace {

nlohmann::json evaluation_json(const algo::EvaluationResult& r) {
  nlohmann::json j = {{"episodes", r.episodes},
                      {"objective_return", r.objective_return},
                      {"utility_return", r.utility_return},
                      {"constraint_violation", r.constraint_violation},
                      {"peak_violation_rate", r.peak_violation_rate}};
  for (const auto& [name, value] : r.per_type) j[name] = value;
  return j;
}

}  // namespace

int run_train(const TrainArgs& args) {
  const io::RunConfig config = io::load_config(args.config_path, args.overrides);
  if (config.algorithm == "cmix") return run_train_cmix(args, config);
  if (config.algorithm != "depaint")
    throw io::ConfigError("algorithm: \"" + config.algorithm + "\" is not available in this build (only \"depaint\")");
  if (config.backend == "mpi") return run_train_mpi(args, config);
  const std::string resolved = io::to_toml(config);
  std::cout << "# resolved configuration\n" << resolved << std::flush;

  io::ensure_writable_dir(args.out_dir);
  const std::filesystem::path out(args.out_dir);
  io::write_file_atomic((out / "config.toml").string(), resolved);

  const int n = env::make_task(config.task, 1, 0, 0)->num_agents();
  graph::Topology topology;
  try {
    topology = graph::make_topology(config.topology, n);
  } catch (const std::exception& e) {
    throw io::ConfigError(std::string("topology: ") + e.what());
  }
  comm::InProcessCommunicator comm(topology.graph, topology.weights, config.depaint.threads);
  algo::Depaint learner(config.depaint, config.task, comm);

  io::MetricsWriter metrics((out / "metrics.csv").string());
  ProgressBar progress(config.depaint.iterations, !args.quiet);
  const auto start = std::chrono::steady_clock::now();
  double wall_offset = 0;  // a resumed run continues the clock of the rows it keeps
  auto wall = [&] {
    return wall_offset + std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  auto record = [&](const algo::IterationStats& s) {
    metrics.append(row_of(s, wall()));
    if (progress.update(s)) metrics.flush();  // what the screen reported is on disk
  };
  auto save_policy = [&] { io::write_policy_file((out / "policy.bin").string(), policy_of(learner, resolved)); };

  const int code = run_training_loop(
      args, metrics, progress, save_policy, [&] { return learner.iterations_done(); },
      [&](const std::function<bool()>& stop) {
        // Checkpoints (and the test-only fault hook) after an iteration; metrics
        // first, so metrics.csv always covers every checkpoint on disk.
        const std::uint64_t fingerprint = config_fingerprint(config);
        auto after = [&](int t) {
          if (config.checkpoint_every > 0 && t % config.checkpoint_every == 0) {
            metrics.flush();
            for (std::size_t k = 0; k < learner.local_agents().size(); ++k)
              save_checkpoint(args.out_dir, learner, static_cast<int>(k), fingerprint, config.checkpoint_keep);
          }
          test_fault_hook(t, 0);
        };
        int first = 1;
        if (!args.resume_dir.empty()) {
          std::vector<std::vector<int>> have;
          for (int agent : learner.local_agents()) have.push_back(checkpoint_iterations(args.out_dir, agent));
          const int t0 = common_checkpoint(have, [](int v) { return v; });
          if (t0 < 0)
            throw io::ConfigError("--resume " + args.out_dir + ": no iteration has a checkpoint of every agent");
          for (std::size_t k = 0; k < learner.local_agents().size(); ++k)
            load_checkpoint(args.out_dir, learner, static_cast<int>(k), t0, fingerprint);
          for (auto& row : metrics_rows_until((out / "metrics.csv").string(), t0)) metrics.append(row);
          if (!metrics.rows().empty()) wall_offset = metrics.rows().back().wall_seconds;
          std::cout << "# resumed from the checkpoints of iteration " << t0 << "\n";
          first = t0 + 1;
        } else {
          record(learner.initialise());
          after(0);
        }
        for (int t = first; t <= config.depaint.iterations; ++t) {
          if (stop()) return true;
          record(learner.iterate());
          after(t);
        }
        return false;
      });
  if (code != 0) return code;

  return finish_training(args, config, policy_of(learner, resolved), metrics.rows(), learner.iterations_done(), n);
}

int finish_training(const TrainArgs& args, const io::RunConfig& config, const io::PolicyFile& policy,
                    const std::vector<io::MetricsRow>& rows, int iterations_done, int n) {
  const std::filesystem::path out(args.out_dir);
  // Final decentralized evaluation: every agent acts from its own copy.
  const auto eval = config.algorithm == "cmix"
                        ? algo::evaluate_cmix(config.task, config.depaint, config.cmix, policy.theta,
                                              config.eval_episodes, config.depaint.seed + 1000003)
                        : algo::evaluate_team(config.task, config.depaint, policy.theta,
                                              config.eval_episodes, config.depaint.seed + 1000003);
  auto mean_of = [&](auto field, std::size_t first, std::size_t last) {
    double sum = 0;
    for (std::size_t k = first; k < last; ++k) sum += field(rows[k]);
    return last > first ? sum / static_cast<double>(last - first) : 0.0;
  };
  const std::size_t window = std::min<std::size_t>(100, rows.size());
  nlohmann::json summary;
  summary["iterations"] = iterations_done;
  summary["env_steps"] = rows.back().env_steps;
  summary["wall_seconds"] = rows.back().wall_seconds;
  for (const auto& [name, field] :
       std::vector<std::pair<std::string, double (*)(const io::MetricsRow&)>>{
           {"objective_return", [](const io::MetricsRow& r) { return r.objective_return; }},
           {"utility_return", [](const io::MetricsRow& r) { return r.utility_return; }},
           {"constraint_violation", [](const io::MetricsRow& r) { return r.constraint_violation; }},
           {"peak_violation_rate", [](const io::MetricsRow& r) { return r.peak_violation_rate; }},
           {"lambda_mean", [](const io::MetricsRow& r) { return r.lambda_mean; }}}) {
    summary["first_window"][name] = mean_of(field, 0, window);
    summary["last_window"][name] = mean_of(field, rows.size() - window, rows.size());
  }
  // Task-specific columns (capture_rate, per-type returns): same order in every row.
  for (std::size_t e = 0; e < rows.front().extra.size(); ++e) {
    const auto field = [e](const io::MetricsRow& r) { return r.extra[e].second; };
    const std::string& name = rows.front().extra[e].first;
    summary["first_window"][name] = mean_of(field, 0, window);
    summary["last_window"][name] = mean_of(field, rows.size() - window, rows.size());
  }
  summary["window_iterations"] = window;
  summary["evaluation"] = evaluation_json(eval);
  io::write_file_atomic((out / "summary.json").string(), summary.dump(2) + "\n");

  std::cout << "# results (" << args.out_dir << ")\n"
            << "iterations            " << iterations_done << "\n"
            << "env_steps             " << rows.back().env_steps << "\n"
            << "wall_seconds          " << rows.back().wall_seconds << "\n"
            << "objective_return      first " << window << " it: " << summary["first_window"]["objective_return"].get<double>()
            << "   last " << window << " it: " << summary["last_window"]["objective_return"].get<double>() << "\n"
            << "constraint_violation  first: " << summary["first_window"]["constraint_violation"].get<double>()
            << "   last: " << summary["last_window"]["constraint_violation"].get<double>() << "\n"
            << "peak_violation_rate   first: " << summary["first_window"]["peak_violation_rate"].get<double>()
            << "   last: " << summary["last_window"]["peak_violation_rate"].get<double>() << "\n";
  for (const auto& [name, value] : rows.front().extra)
    std::cout << name << std::string(name.size() < 22 ? 22 - name.size() : 1, ' ')
              << "first: " << summary["first_window"][name].get<double>()
              << "   last: " << summary["last_window"][name].get<double>() << "\n";
  std::cout << "evaluation (" << eval.episodes << " episodes, each agent acting from its own copy): objective "
            << eval.objective_return << ", utility " << eval.utility_return << ", violation "
            << eval.constraint_violation << ", peak rate " << eval.peak_violation_rate;
  for (const auto& [name, value] : eval.per_type) std::cout << ", " << name << " " << value;
  std::cout << "\n";
  if (args.plot) {
    const std::string png = (out / "curves.png").string();
    try {
      io::PlotOptions options;
      options.title = std::string(config.algorithm == "cmix" ? "CMIX: " : "DePAint: ") + config.task.name +
                      ", " + std::to_string(n) + " agents, " + config.topology;
      options.smooth = std::max(1, config.depaint.iterations / 100);
      io::plot_runs({args.out_dir}, png, options);
      std::cout << "plot                  " << png << "\n";
    } catch (const std::exception& e) {
      std::cerr << "warning: no plot: " << e.what() << "\n";
      return kExitRuntime;
    }
  }
  return 0;
}

}  // namespace depaint::cli
