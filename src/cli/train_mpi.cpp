// depaint train --backend mpi: one agent per MPI rank (docs/mpi.md).
//
// Rank i builds only agent i (its environment copies, critics, private
// rewards, utilities and thresholds: algo::Depaint builds records for
// comm.local_agents() = {i} alone) and talks to its graph neighbours only.
// Rank 0 writes the team outputs (config.toml, metrics.csv, policy.bin,
// summary.json, curves.png); every rank writes its own checkpoints, and with
// --private-metrics its own metrics.rank<i>.csv. The final policy file needs
// every agent's theta, so it is gathered to rank 0 once at the end: output,
// not learning.
#include <cmath>
#include <cstdio>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <limits>

#include "cli/checkpoint.hpp"
#include "cli/progress.hpp"
#include "cli/train_shared.hpp"
#include "graph/mixing.hpp"
#include "io/atomic_file.hpp"

#ifdef DEPAINT_HAVE_MPI
#include "comm/mpi.hpp"
#endif

namespace depaint::cli {

#ifndef DEPAINT_HAVE_MPI

int run_train_mpi(const TrainArgs&, const io::RunConfig&) {
  throw io::ConfigError(
      "backend: \"mpi\" is not available: this depaint was built without MPI (install openmpi-bin and "
      "libopenmpi-dev, reconfigure and rebuild; see docs/mpi.md)");
}

#else

namespace {

// MPI_Init only for this backend, so a plain `depaint train` never needs mpirun.
struct MpiSession {
  MpiSession() {
    int provided = 0;
    MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);  // MPI is called from the main thread only
  }
  ~MpiSession() {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (!finalized) MPI_Finalize();
  }
};

int exit_code_of(const std::exception& e) {
  if (dynamic_cast<const algo::NonFiniteError*>(&e) != nullptr) return kExitNonFinite;
  if (dynamic_cast<const io::ConfigError*>(&e) != nullptr || dynamic_cast<const std::invalid_argument*>(&e) != nullptr)
    return kExitBadInput;
  return kExitRuntime;
}

}  // namespace

int run_train_mpi(const TrainArgs& args, const io::RunConfig& config) {
  MpiSession session;
  int rank = 0, size = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  const bool root = rank == 0;
  const std::filesystem::path out(args.out_dir);

  // Set-up is the same computation on every rank, so a bad config fails on all
  // of them alike: rank 0 says why, every rank exits non-zero.
  std::unique_ptr<graph::Topology> topology;
  int n = 0;
  try {
    n = env::make_task(config.task, 1, 0, 0)->num_agents();
    if (size != n) {
      if (root)
        std::cerr << "error: backend mpi: the job has " << size << " ranks but the team has " << n
                  << " agents; start it with `mpirun -n " << n << " depaint train ... --backend mpi`\n";
      return kExitBadInput;
    }
    topology = std::make_unique<graph::Topology>(graph::make_topology(config.topology, n));
  } catch (const std::exception& e) {
    if (root) std::cerr << "error: " << (dynamic_cast<const io::ConfigError*>(&e) ? "" : "topology: ") << e.what() << "\n";
    return exit_code_of(e);
  }

  // From here on an error on one rank would leave its neighbours waiting: report it and abort the job.
  try {
    const std::string resolved = io::to_toml(config);
    if (root) {
      std::cout << "# resolved configuration\n" << resolved << std::flush;
      io::ensure_writable_dir(args.out_dir);
      io::write_file_atomic((out / "config.toml").string(), resolved);
    }
    comm::MpiOptions options;
    options.timeout_seconds = config.comm_timeout_seconds;
    options.private_metrics = args.private_metrics;
    if (!args.audit_dir.empty()) {
      std::filesystem::create_directories(args.audit_dir);
      options.audit_path = (std::filesystem::path(args.audit_dir) / ("rank" + std::to_string(rank) + ".txt")).string();
    }
    comm::MpiCommunicator comm(topology->graph, topology->weights, MPI_COMM_WORLD, options);
    algo::Depaint learner(config.depaint, config.task, comm);

    // Team metrics on rank 0; with --private-metrics, each rank's own figures instead.
    std::unique_ptr<io::MetricsWriter> team, own;
    const std::string own_path = (out / ("metrics.rank" + std::to_string(rank) + ".csv")).string();
    if (args.private_metrics) {
      std::filesystem::create_directories(out);
      own = std::make_unique<io::MetricsWriter>(own_path);
    } else if (root) {
      team = std::make_unique<io::MetricsWriter>((out / "metrics.csv").string());
    }
    // The progress bar shows team figures, which only rank 0 has (and only when they are gathered).
    ProgressBar progress(config.depaint.iterations, !args.quiet && root && !args.private_metrics);
    const auto start = std::chrono::steady_clock::now();
    double wall_offset = 0;
    auto wall = [&] {
      return wall_offset + std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    };
    auto flush = [&] {
      if (team) team->flush();
      if (own) own->flush();
    };
    auto record = [&](const algo::IterationStats& s) {
      const double w = wall();
      if (team) {
        team->append(row_of(s, w));
        if (progress.update(s)) team->flush();
      }
      if (own) {
        // This agent alone. env_steps: Depaint's counter, which here sums only this
        // rank's entry (the others are zero without the gather).
        const auto f = learner.agent_figures(0);
        io::MetricsRow r;
        r.iteration = s.iteration;
        r.env_steps = s.env_steps;
        r.objective_return = f.objective_return;
        r.utility_return = f.utility_return;
        r.constraint_violation = f.constraint_violation;
        r.peak_violation_rate = f.alive_steps > 0 ? f.peak_violations / f.alive_steps : 0.0;
        r.consensus_error = std::numeric_limits<double>::quiet_NaN();  // needs the others' parameters
        r.lambda_mean = f.lambda;
        r.wall_seconds = w;
        own->append(r);
      }
    };
    const std::uint64_t fingerprint = config_fingerprint(config);
    auto after = [&](int t) {
      if (config.checkpoint_every > 0 && t % config.checkpoint_every == 0) {
        flush();
        save_checkpoint(args.out_dir, learner, 0, fingerprint, config.checkpoint_keep);
      }
      test_fault_hook(t, rank);
    };

    int first = 1;
    if (!args.resume_dir.empty()) {
      const int t0 = common_checkpoint({checkpoint_iterations(args.out_dir, rank)},
                                       [&](int v) { return comm.min_over_ranks(v); });
      if (t0 < 0) throw io::ConfigError("--resume " + args.out_dir + ": no iteration has a checkpoint of every rank");
      load_checkpoint(args.out_dir, learner, 0, t0, fingerprint);
      comm.set_iteration(t0 + 1);
      for (auto* m : {team.get(), own.get()}) {
        if (m == nullptr) continue;
        const std::string path = m == team.get() ? (out / "metrics.csv").string() : own_path;
        for (auto& row : metrics_rows_until(path, t0)) m->append(row);
        if (!m->rows().empty()) wall_offset = m->rows().back().wall_seconds;
      }
      if (root) std::cout << "# resumed from the checkpoints of iteration " << t0 << "\n";
      first = t0 + 1;
    } else {
      record(learner.initialise());
      after(0);
    }
    for (int t = first; t <= config.depaint.iterations; ++t) {
      record(learner.iterate());
      after(t);
    }
    flush();
    progress.finish();

    // Output, not learning: every agent's theta to rank 0 for policy.bin.
    const auto theta = learner.theta(0);
    const std::size_t d = theta.size();
    std::vector<float> all(root ? d * static_cast<std::size_t>(n) : 0);
    comm.gather_to_root(theta.data(), d, all.data());
    // Iterations whose messages this process sent (a resumed run starts after its checkpoint).
    const std::size_t ran = static_cast<std::size_t>(learner.iterations_done() - first + 1 + (args.resume_dir.empty() ? 1 : 0));
    std::printf("# rank %d: sent %zu floats of learning messages to %d neighbours in %zu iterations (%zu per iteration)\n",
                rank, comm.floats_sent(), topology->graph.degree(rank), ran, ran > 0 ? comm.floats_sent() / ran : 0);
    std::fflush(stdout);
    if (!root) return 0;

    io::PolicyFile policy;
    policy.num_agents = n;
    policy.layer_sizes = learner.policy_net().sizes();
    policy.config_toml = resolved;
    for (int i = 0; i < n; ++i)
      policy.theta.emplace_back(all.begin() + static_cast<std::ptrdiff_t>(i * d),
                                all.begin() + static_cast<std::ptrdiff_t>((i + 1) * d));
    io::write_policy_file((out / "policy.bin").string(), policy);
    if (!team) return 0;  // private metrics: no team metrics for a summary
    return finish_training(args, config, policy, team->rows(), learner.iterations_done(), n);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: rank %d: %s\n", rank, e.what());
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, exit_code_of(e));
    return exit_code_of(e);
  }
}

#endif

}  // namespace depaint::cli
