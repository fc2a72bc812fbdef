// The library trainer (run/trainer.hpp): the same numbers as main before the
// trainer existed (digests of seeded runs), the callback's stop, the result's
// paths and summary, and the errors it refuses with before training.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "io/atomic_file.hpp"
#include "io/config.hpp"
#include "io/policy_file.hpp"
#include "run/trainer.hpp"
#include "support/learner_options.hpp"
#include "support/test_support.hpp"
#include "util/build_info.hpp"

namespace {

using depaint::testing::TempDir;
namespace run = depaint::run;
namespace io = depaint::io;

std::uint64_t fnv1a(const void* data, std::size_t size, std::uint64_t h = 0xcbf29ce484222325ULL) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t k = 0; k < size; ++k) h = (h ^ p[k]) * 0x100000001b3ULL;
  return h;
}

// metrics.csv without its wall_seconds column (the only column that may differ run to run).
std::uint64_t metrics_digest(const std::string& path) {
  std::istringstream in(io::read_file(path));
  std::string line, text;
  std::getline(in, line);
  std::size_t column = 0, start = 0;
  for (std::size_t c = 0;; ++c) {
    const std::size_t comma = line.find(',', start);
    if (line.substr(start, comma - start) == "wall_seconds") {
      column = c;
      break;
    }
    if (comma == std::string::npos) ADD_FAILURE() << "no wall_seconds column in " << path;
    if (comma == std::string::npos) return 0;
    start = comma + 1;
  }
  in.seekg(0);
  while (std::getline(in, line)) {
    std::vector<std::string> fields;
    std::size_t s = 0;
    for (;;) {
      const std::size_t comma = line.find(',', s);
      fields.push_back(line.substr(s, comma - s));
      if (comma == std::string::npos) break;
      s = comma + 1;
    }
    fields.erase(fields.begin() + static_cast<std::ptrdiff_t>(column));
    for (std::size_t f = 0; f < fields.size(); ++f) text += (f ? "," : "") + fields[f];
    text += "\n";
  }
  return fnv1a(text.data(), text.size());
}

// Every agent's parameters, agent 0 first (policy.bin's payload).
std::uint64_t policy_digest(const std::string& path) {
  const io::PolicyFile policy = io::read_policy_file(path);
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (const auto& theta : policy.theta) h = fnv1a(theta.data(), theta.size() * sizeof(float), h);
  return h;
}

struct Golden {
  const char* name;
  const char* config;  // under configs/, or "" for the defaults
  std::vector<std::string> overrides;
  std::uint64_t metrics, policy;
};

// Recorded with main before the library trainer (commit 334f6cf), Release with
// DEPAINT_NATIVE on an AVX-512 machine. Float results depend on the SIMD kernels
// the compiler picks, so other builds skip rather than compare.
const std::vector<Golden>& goldens() {
  static const std::vector<Golden> g = {
      {"coop", "", {"iterations=60", "seed=3"}, 0x2ed1e9d4add90889ULL, 0x2c96e57ffd21d841ULL},
      // Re-recorded when coincident bodies got a contact push: cornered
      // scripted prey no longer stay merged, so this scripted-prey run moved.
      {"pursuit",
       "predator_prey_pursuit_3v2.toml",
       {"iterations=60", "seed=1"},
       0xdd5c13cfc6eb5adeULL,
       0x9bec767d57a46d37ULL},
      {"cmix", "", {"algorithm=cmix", "iterations=40", "seed=2"}, 0x07c2e49c718fdd3dULL, 0xf4989ce9e6d04c34ULL},
  };
  return g;
}

bool golden_build() {
#if defined(__AVX512F__) && defined(NDEBUG)
  return true;
#else
  return false;
#endif
}

io::RunConfig config_of(const Golden& g) {
  const std::string path = *g.config ? std::string(DEPAINT_SOURCE_DIR) + "/configs/" + g.config : "";
  return io::load_config(path, g.overrides);
}

TEST(RunTrainer, SeededRunsMatchTheDigestsOfMainBeforeTheTrainer) {
  if (!golden_build()) GTEST_SKIP() << "digests were recorded for an AVX-512 Release build";
  for (const auto& g : goldens()) {
    TempDir dir;
    run::TrainOptions options;
    options.out_dir = dir / "run";
    options.plot = false;
    const run::TrainResult r = run::train(config_of(g), options);
    ASSERT_EQ(r.status, run::RunStatus::kCompleted) << g.name;
    EXPECT_EQ(metrics_digest(r.metrics_path), g.metrics) << g.name << ": metrics.csv changed";
    EXPECT_EQ(policy_digest(r.policy_path), g.policy) << g.name << ": policy parameters changed";
  }
}

#ifdef DEPAINT_MPIEXEC
TEST(RunTrainer, ThreeMpiRanksMatchTheDigestOfMainBeforeTheTrainer) {
  if (!golden_build()) GTEST_SKIP() << "digests were recorded for an AVX-512 Release build";
  TempDir dir;
  const auto r =
      depaint::testing::run_command("OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 " DEPAINT_MPIEXEC,
                                    "--oversubscribe -n 3 " DEPAINT_BIN
                                    " train --backend mpi --quiet --no-plot --set iterations=30 --set seed=5 --out " +
                                        (dir / "mpi"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(metrics_digest(dir / "mpi/metrics.csv"), 0xfcdd013c6af7459eULL);
  EXPECT_EQ(policy_digest(dir / "mpi/policy.bin"), 0x8dc3fea76be763aeULL);
}
#endif

TEST(RunTrainer, CallbackSeesEveryRowAndCanStopTheRunKeepingWhatWasReported) {
  TempDir dir;
  const io::RunConfig config = io::load_config("", {"iterations=50", "batch=2", "horizon=5"});
  run::TrainOptions options;
  options.out_dir = dir / "run";
  options.plot = false;
  std::vector<int> seen;
  const run::TrainResult r = run::train(config, options, [&](const io::MetricsRow& row) {
    seen.push_back(row.iteration);
    return row.iteration < 7;  // stop after iteration 7 was reported
  });
  EXPECT_EQ(r.status, run::RunStatus::kStopped);
  EXPECT_EQ(r.iterations_done, 7);
  ASSERT_EQ(seen.size(), 8u);
  for (int t = 0; t < 8; ++t) EXPECT_EQ(seen[t], t);
  const auto columns = io::read_metrics_csv(r.metrics_path);
  EXPECT_EQ(columns.at("iteration").size(), 8u);
  EXPECT_EQ(io::read_policy_file(r.policy_path).num_agents, 3);
  EXPECT_FALSE(std::filesystem::exists(r.summary_path)) << "a stopped run has no summary";
}

TEST(RunTrainer, CompletedRunReturnsItsSummaryAndPaths) {
  TempDir dir;
  const io::RunConfig config = io::load_config("", {"iterations=5", "batch=2", "horizon=5", "eval_episodes=3"});
  run::TrainOptions options;
  options.out_dir = dir / "run";
  options.plot = false;
  std::string logged;
  options.log = [&](const std::string& line) { logged += line; };
  const run::TrainResult r = run::train(config, options);
  ASSERT_EQ(r.status, run::RunStatus::kCompleted);
  EXPECT_EQ(r.iterations_done, 5);
  EXPECT_EQ(r.summary["iterations"].get<int>(), 5);
  EXPECT_EQ(r.summary["evaluation"]["episodes"].get<int>(), 3);
  EXPECT_EQ(r.summary.dump(2) + "\n", io::read_file(r.summary_path));
  EXPECT_EQ(io::to_toml(config) + "# written by " + depaint::util::build_line() + "\n", io::read_file(r.config_path));
  EXPECT_EQ(r.summary["depaint"]["commit"].get<std::string>(), depaint::util::build_info().commit);
  EXPECT_CONTAINS(logged, "# resolved configuration");
  EXPECT_TRUE(r.plot_path.empty());
}

TEST(RunTrainer, RefusesWhatCannotRunBeforeWritingAnything) {
  TempDir dir;
  run::TrainOptions options;
  options.out_dir = dir / "run";
  auto cmix = io::load_config("", {"algorithm=cmix", "checkpoint_every=2"});
  EXPECT_CONTAINS(depaint::testing::error_of<io::ConfigError>([&] { run::train(cmix, options); }),
                  "checkpoints and --resume are not supported");
  auto bad_graph = io::load_config("", {"topology=file:/nonexistent/edges.txt"});
  EXPECT_CONTAINS(depaint::testing::error_of<io::ConfigError>([&] { run::train(bad_graph, options); }), "topology:");
  options.resume = true;
  auto plain = io::load_config("", {"iterations=3"});
  EXPECT_CONTAINS(depaint::testing::error_of<io::ConfigError>([&] { run::train(plain, options); }),
                  "no iteration has a checkpoint");
  EXPECT_FALSE(std::filesystem::exists(dir / "run/metrics.csv"));
}

TEST(RunTrainer, EvaluateDispatchesOnTheAlgorithmThatMadeThePolicy) {
  TempDir dir;
  for (const char* algorithm : {"depaint", "cmix"}) {
    const bool cmix = std::string(algorithm) == "cmix";
    const io::RunConfig config = io::load_config("", {std::string("algorithm=") + algorithm, "iterations=2",
                                                      cmix ? "episodes=2" : "batch=2", "horizon=4", "eval_episodes=4"});
    run::TrainOptions options;
    options.out_dir = dir / algorithm;
    options.plot = false;
    const run::TrainResult r = run::train(config, options);
    ASSERT_EQ(r.status, run::RunStatus::kCompleted) << algorithm;
    const auto policy = io::read_policy_file(r.policy_path);
    const auto again = run::evaluate(config, policy.theta, 4, config.problem.seed + 1000003);
    EXPECT_EQ(again.objective_return, r.summary["evaluation"]["objective_return"].get<double>()) << algorithm;
  }
}

}  // namespace
