#include "io/plot.hpp"

#include <gtest/gtest.h>

#include "support/test_support.hpp"
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "io/atomic_file.hpp"
#include "io/metrics.hpp"

namespace {

namespace fs = std::filesystem;
using namespace depaint::io;
using depaint::testing::TempDir;
using depaint::testing::error_of;

// A synthetic run folder: `rows` iterations of smooth curves shifted by `phase`.
void make_run(const std::string& dir, int rows, double phase, bool predator_prey) {
  ensure_writable_dir(dir);
  MetricsWriter w(dir + "/metrics.csv");
  for (int it = 0; it < rows; ++it) {
    MetricsRow r;
    r.iteration = it;
    r.env_steps = 600LL * (it + 1);
    r.objective_return = -150 + 40 * (1 - std::exp(-it / 30.0)) + 3 * std::sin(it + phase);
    r.utility_return = 8 + 4 * std::tanh(it / 40.0) + std::cos(it * 0.3 + phase);
    r.constraint_violation = std::max(0.0, 2 - it / 25.0 + 0.2 * std::sin(phase + it));
    r.peak_violation_rate = 0.3 * std::exp(-it / 50.0);
    r.consensus_error = 1e-3 * it / (1.0 + it);
    r.lambda_mean = 0.5 * (1 - std::exp(-it / 20.0)) + 0.05 * phase;
    r.wall_seconds = 0.01 * it;
    if (predator_prey) r.extra = {{"predator_return", 0.1 * it}, {"prey_return", -0.1 * it}};
    w.append(r);
  }
  w.flush();
}

bool is_png(const std::string& path) {
  const std::string bytes = read_file(path);
  return bytes.size() > 10000 && bytes.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0;
}

TEST(Plot, TwoRunsMakeAPng) {
  TempDir tmp;
  make_run(tmp / "seed0", 120, 0.0, false);
  make_run(tmp / "seed1", 100, 1.0, false);  // shorter: the common prefix is plotted
  const std::string out = tmp / "curves.png";
  plot_runs({tmp / "seed0", tmp / "seed1"}, out, {"two seeds", 900, 600, 5});
  EXPECT_TRUE(is_png(out));
  // Nothing but the inputs and the PNG is left behind (no tmp png).
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(tmp.path())) ++entries;
  EXPECT_EQ(entries, 3);
}

TEST(Plot, LabelledGroupsAndPerTypePanels) {
  TempDir tmp;
  make_run(tmp / "a0", 60, 0.0, true);
  make_run(tmp / "a1", 60, 0.5, true);
  make_run(tmp / "b0", 60, 2.0, true);
  const std::string out = tmp / "groups.png";
  plot_runs({"beta=0.2=" + (tmp / "a0"), "beta=0.2=" + (tmp / "a1"), "no momentum=" + (tmp / "b0")}, out, {});
  EXPECT_TRUE(is_png(out));
}

TEST(Plot, ReplacesAnExistingPng) {
  TempDir tmp;
  make_run(tmp / "r", 30, 0.0, false);
  const std::string out = tmp / "p.png";
  write_file_atomic(out, "old");
  plot_runs({tmp / "r"}, out, {});
  EXPECT_TRUE(is_png(out));
}

TEST(Plot, Errors) {
  TempDir tmp;
  EXPECT_CONTAINS(error_of([&] { plot_runs({tmp / "absent"}, tmp / "x.png", {}); }), tmp / "absent");
  fs::create_directory(tmp / "empty");
  EXPECT_CONTAINS(error_of([&] { plot_runs({tmp / "empty"}, tmp / "x.png", {}); }), "no metrics.csv");
  fs::create_directory(tmp / "partial");
  write_file_atomic(tmp / "partial/metrics.csv", "iteration,env_steps,objective_return\n0,10,1\n");
  EXPECT_CONTAINS(error_of([&] { plot_runs({tmp / "partial"}, tmp / "x.png", {}); }), "column utility_return missing");
  EXPECT_CONTAINS(error_of([&] { plot_runs({}, tmp / "x.png", {}); }), "no result folders");
  make_run(tmp / "ok", 10, 0.0, false);
  // gnuplot cannot write into a folder that does not exist; its message is passed on.
  const std::string e = error_of([&] { plot_runs({tmp / "ok"}, tmp / "no/such/dir/x.png", {}); });
  EXPECT_CONTAINS(e, "gnuplot failed");
  EXPECT_FALSE(fs::exists(tmp / "x.png"));
}

TEST(Plot, MissingGnuplotIsExplained) {
  TempDir tmp;
  make_run(tmp / "r", 10, 0.0, false);
  const char* old = std::getenv("PATH");
  const std::string saved = old ? old : "";
  ::setenv("PATH", (tmp / "empty-bin").c_str(), 1);
  const std::string e = error_of([&] { plot_runs({tmp / "r"}, tmp / "x.png", {}); });
  ::setenv("PATH", saved.c_str(), 1);
  EXPECT_CONTAINS(e, "gnuplot not found: apt-get install gnuplot-nox");
}

}  // namespace

TEST(PlotTicks, NiceStepIsTheSmallest125StepWithinTheTickBudget) {
  using depaint::io::nice_tick_step;
  EXPECT_DOUBLE_EQ(nice_tick_step(800400, 5), 200000);  // 160k per interval -> 200k
  EXPECT_DOUBLE_EQ(nice_tick_step(800400, 4), 500000);  // 200.1k -> 500k (200k would need 5)
  EXPECT_DOUBLE_EQ(nice_tick_step(1000000, 5), 200000);
  EXPECT_DOUBLE_EQ(nice_tick_step(100, 10), 10);
  EXPECT_DOUBLE_EQ(nice_tick_step(0.3, 3), 0.1);
  EXPECT_DOUBLE_EQ(nice_tick_step(7, 1), 10);
  for (double span : {3.0, 47.0, 12345.0, 6.02e7})
    for (int n : {1, 3, 6}) {
      const double step = nice_tick_step(span, n);
      EXPECT_LE(span / step, n + 1e-9) << span << " " << n;
      // One notch finer (5 -> 2 -> 1 -> 0.5 of the decade) would exceed the budget.
      const double m = step / std::pow(10.0, std::floor(std::log10(step)));
      const double finer = step * (m > 4 ? 0.4 : 0.5);
      EXPECT_GT(span / finer, n - 1e-9) << span << " " << n;
    }
  EXPECT_EQ(nice_tick_step(0, 5), 1.0);
  EXPECT_EQ(nice_tick_step(-3, 5), 1.0);
}
