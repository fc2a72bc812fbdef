// backend = "mpi": one agent per MPI rank (docs/mpi.md).
//
// Rank i builds only agent i (its environment copies, critics, private
// rewards, utilities and thresholds: the learner builds records for
// comm.local_agents() = {i} alone) and talks to its graph neighbours only.
// Rank 0 writes the team outputs; every rank writes its own checkpoints, and
// with private metrics its own metrics.rank<i>.csv. The final policy file needs
// every agent's theta, so it is gathered to rank 0 once at the end: output, not
// learning. Stopping (a signal) is agreed on by all ranks after each
// iteration, one integer each, so every rank stops after the same iteration.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include "io/atomic_file.hpp"
#include "run/previous_run.hpp"
#include "run/process.hpp"

#ifdef DEPAINT_HAVE_MPI
#include "comm/mpi.hpp"
#include "graph/mixing.hpp"
#endif

namespace depaint::run {

#ifndef DEPAINT_HAVE_MPI

TrainResult train_mpi(const io::RunConfig&, const TrainOptions&, const IterationCallback&) {
  throw io::ConfigError(
      "backend: \"mpi\" is not available: this depaint was built without MPI (install openmpi-bin and "
      "libopenmpi-dev, reconfigure and rebuild; see docs/mpi.md)");
}

#else

namespace {

// MPI_Init only for this backend, so a plain run never needs mpirun.
struct MpiSession {
  MpiSession() {
    int initialized = 0;
    MPI_Initialized(&initialized);
    int provided = 0;
    if (!initialized) MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);  // main thread only
  }
  ~MpiSession() {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (finalized) return;
    if (comm::MpiCommunicator::lost_a_rank()) {
      // Async with a rank gone: MPI_Finalize would wait for it for ever. The outputs are written;
      // exit without it (mpirun then reports this rank as ending without MPI_Finalize).
      std::fprintf(stderr, "warning: a rank was lost: this one leaves without MPI_Finalize (docs/mpi.md)\n");
      std::fflush(stderr);
      return;
    }
    MPI_Finalize();
  }
};

// `mpirun --enable-recovery` (Open MPI 4.1.4) exits 0 whatever the ranks do: measured for an
// MPI_Abort, a rank's exit(1) and a config error on every rank. mpirun tells its ranks through
// this variable.
bool under_recovery() {
  const char* v = std::getenv("OMPI_MCA_orte_enable_recovery");
  return v != nullptr && (std::string(v) == "1" || std::string(v) == "true");
}

// What made this rank stop, in the run folder (run/previous_run.hpp), when the folder exists:
// under --enable-recovery mpirun's exit status does not show the failure.
void record_failure(const std::string& out_dir, int rank, const std::string& message) {
  std::error_code ec;
  if (out_dir.empty() || !std::filesystem::is_directory(out_dir, ec)) return;
  try {
    io::write_file_atomic(failure_record_path(out_dir, rank),
                          "error: rank " + std::to_string(rank) + ": " + message + "\n");
  } catch (const std::exception&) {  // the error itself is already on stderr
  }
}

// Exit codes of the depaint tool (cli/commands.hpp), for MPI_Abort.
int abort_code_of(const std::exception& e) {
  if (dynamic_cast<const algo::NonFiniteError*>(&e) != nullptr) return 3;
  if (dynamic_cast<const io::ConfigError*>(&e) != nullptr || dynamic_cast<const std::invalid_argument*>(&e) != nullptr)
    return 2;
  return 1;
}

// Every rank must run the same configuration (ranks started with
// different seeds, horizons or tasks ran to the end, and config.toml recorded
// rank 0's only). threads may differ (machines differ; results do not). Each
// rank sends rank 0 its resolved config; "" when all agree, else (on rank 0)
// the error naming the first differing rank and keys, and on the others a
// non-empty marker. One collective per rank, before anything else is sized.
std::string config_disagreement(const io::RunConfig& config, int rank, int size) {
  io::RunConfig normal = config;
  normal.problem.threads = 0;
  const std::string text = io::to_toml(normal);
  unsigned long long hash = 1469598103934665603ull;  // FNV-1a: only to spot a difference
  for (unsigned char ch : text) hash = (hash ^ ch) * 1099511628211ull;
  unsigned long long low = 0, high = 0;
  MPI_Allreduce(&hash, &low, 1, MPI_UNSIGNED_LONG_LONG, MPI_MIN, MPI_COMM_WORLD);
  MPI_Allreduce(&hash, &high, 1, MPI_UNSIGNED_LONG_LONG, MPI_MAX, MPI_COMM_WORLD);
  if (low == high) return "";
  // Rank 0 collects every rank's text and names what differs from its own.
  long long len = static_cast<long long>(text.size());
  std::vector<long long> lens(rank == 0 ? static_cast<std::size_t>(size) : 0);
  MPI_Gather(&len, 1, MPI_LONG_LONG, lens.data(), 1, MPI_LONG_LONG, 0, MPI_COMM_WORLD);
  std::vector<int> counts, displs;
  std::string all;
  if (rank == 0) {
    long long total = 0;
    for (long long l : lens) {
      displs.push_back(static_cast<int>(total));
      counts.push_back(static_cast<int>(l));
      total += l;
    }
    all.resize(static_cast<std::size_t>(total));
  }
  MPI_Gatherv(text.data(), static_cast<int>(len), MPI_CHAR, all.data(), counts.data(), displs.data(), MPI_CHAR, 0,
              MPI_COMM_WORLD);
  if (rank != 0) return "differs";
  for (int j = 1; j < size; ++j) {
    const std::string other = all.substr(static_cast<std::size_t>(displs[j]), static_cast<std::size_t>(counts[j]));
    if (other == text) continue;
    std::string keys;
    try {
      for (const auto& k : io::differing_keys(normal, io::parse_config(other, "rank " + std::to_string(j), {})))
        keys += (keys.empty() ? "" : ", ") + k;
    } catch (const std::exception& e) {
      keys = e.what();
    }
    return "backend mpi: rank " + std::to_string(j) + " was started with a different configuration than rank 0 (" +
           (keys.empty() ? std::string("its resolved config differs") : keys) +
           "); every rank must get the same --config and --set options";
  }
  return "backend mpi: the ranks were started with different configurations";
}

}  // namespace

TrainResult train_mpi(const io::RunConfig& config, const TrainOptions& options, const IterationCallback& on_iteration) {
  MpiSession session;
  int rank = 0, size = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  const bool root = rank == 0;

  // Set-up is the same computation on every rank, so a bad config fails on all
  // of them alike: rank 0 says why, the others exit with it silently.
  if (root && under_recovery())
    std::fprintf(stderr,
                 "warning: mpirun --enable-recovery: mpirun will exit with 0 even if this run fails; a rank that "
                 "stops on an error leaves %s (docs/mpi.md, \"mpirun --enable-recovery\")\n",
                 (std::filesystem::path(options.out_dir) / "failed.rank<r>.txt").string().c_str());
  auto fail_setup = [&](const std::string& message) -> TrainResult {
    if (root) throw io::ConfigError(message);
    // mpirun ends the job when the first rank exits non-zero: give rank 0 time to say why.
    std::this_thread::sleep_for(std::chrono::seconds(2));
    throw ReportedError(message);
  };
  if (const std::string why = config_disagreement(config, rank, size); !why.empty()) return fail_setup(why);
  const int n = env::task_shape(config.task).num_agents;
  if (size != n)
    return fail_setup("backend mpi: the job has " + std::to_string(size) + " ranks but the team has " +
                      std::to_string(n) + " agents; start it with `mpirun -n " + std::to_string(n) +
                      " depaint train ... --backend mpi`");
  graph::Topology topology;
  try {
    topology = graph::make_topology(config.topology, n);
  } catch (const std::exception& e) {
    return fail_setup(std::string("topology: ") + e.what());
  }

  // Async runs as typed: the per-iteration logging gather to rank 0
  // would make every rank wait for rank 0, so each rank writes its own
  // metrics.rank<i>.csv, as with --private-metrics.
  TrainOptions typed = options;
  if (config.mpi_mode == "async" && !options.private_metrics) {
    typed.private_metrics = true;
    if (root && options.notice)
      options.notice(
          "# mpi_mode = \"async\": each rank writes its own metrics.rank<i>.csv (a team metrics.csv "
          "would make every rank wait for rank 0 each iteration; docs/mpi.md)\n");
  }

  // From here on an error on one rank would leave its neighbours waiting: report it and abort the job.
  try {
    comm::MpiOptions mpi;
    mpi.timeout_seconds = config.comm_timeout_seconds;
    mpi.spin_seconds = config.comm_spin_seconds;
    mpi.private_metrics = typed.private_metrics;
    mpi.link = link_options(config);
    mpi.async = config.mpi_mode == "async";
    mpi.max_staleness = config.async_max_staleness;
    mpi.delay_seconds = config.link_delay_seconds;
    mpi.before_abort = [out = options.out_dir, rank](const std::string& message) {
      record_failure(out, rank, message);
    };
    if (!options.audit_dir.empty()) {
      std::filesystem::create_directories(options.audit_dir);
      mpi.audit_path = (std::filesystem::path(options.audit_dir) / ("rank" + std::to_string(rank) + ".txt")).string();
    }
    auto owned = comm::make_mpi_communicator(topology.graph, topology.weights, MPI_COMM_WORLD, mpi);
    comm::MpiCommunicator& comm = *owned;
    Process process;
    process.rank = rank;
    process.root = root;
    process.comm = std::move(owned);
    process.min_over_all = [&comm](int v) { return comm.min_over_ranks(v); };
    process.any_over_all = [&comm](bool v) { return comm.any_rank(v); };
    process.continue_at_iteration = [&comm](int t) { comm.set_iteration(t); };
    process.team_policy = [&comm, root, n](const algo::Learner& learner) {
      const std::vector<float> mine = learner.policy_copy(0);
      const std::size_t d = mine.size();
      std::vector<float> all(root ? d * static_cast<std::size_t>(n) : 0);
      comm.gather_to_root(mine.data(), d, all.data());
      std::vector<std::vector<float> > thetas;
      for (int i = 0; root && i < n; ++i)
        thetas.emplace_back(all.begin() + static_cast<std::ptrdiff_t>(i * d),
                            all.begin() + static_cast<std::ptrdiff_t>((i + 1) * d));
      return thetas;
    };
    const int degree = topology.graph.degree(rank);
    const bool async = mpi.async;
    process.traffic_report = [&comm, rank, degree, async](const algo::Learner&, int ran) {
      char line[256];
      std::snprintf(
          line, sizeof line,
          "# rank %d: sent %zu floats of learning messages to %d neighbours in %d iterations (%zu per iteration)\n",
          rank, comm.floats_sent(), degree, ran, ran > 0 ? comm.floats_sent() / static_cast<std::size_t>(ran) : 0);
      std::string text(line);
      if (async) {
        std::snprintf(line, sizeof line,
                      "# rank %d: async, %d neighbours dropped after the timeout; %d of %d sent their final message\n",
                      rank, comm.neighbours_dropped(), comm.neighbours_finished(), degree);
        text += line;
      }
      return text;
    };
    return run_training(config, typed, on_iteration, process);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: rank %d: %s\n", rank, e.what());
    std::fflush(stderr);
    record_failure(options.out_dir, rank, e.what());
    MPI_Abort(MPI_COMM_WORLD, abort_code_of(e));
    throw;
  }
}

#endif

}  // namespace depaint::run
