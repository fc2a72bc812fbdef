#include "io/plot.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include "support/test_support.hpp"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "io/atomic_file.hpp"
#include "io/gnuplot.hpp"
#include "io/metrics.hpp"

namespace {

namespace fs = std::filesystem;
using namespace depaint::io;
using depaint::testing::error_of;
using depaint::testing::TempDir;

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
  // A missing folder is bad input (FileError: exit 2 in the CLI, issue 28).
  EXPECT_CONTAINS(error_of<std::invalid_argument>([&] { plot_runs({tmp / "absent"}, tmp / "x.png", {}); }),
                  tmp / "absent");
  fs::create_directory(tmp / "empty");
  EXPECT_CONTAINS(error_of<std::invalid_argument>([&] { plot_runs({tmp / "empty"}, tmp / "x.png", {}); }),
                  "no metrics.csv");
  fs::create_directory(tmp / "partial");
  write_file_atomic(tmp / "partial/metrics.csv", "iteration,env_steps,objective_return\n0,10,1\n");
  EXPECT_CONTAINS(error_of([&] { plot_runs({tmp / "partial"}, tmp / "x.png", {}); }), "column utility_return missing");
  EXPECT_CONTAINS(error_of([&] { plot_runs({}, tmp / "x.png", {}); }), "no result folders");
  make_run(tmp / "ok", 10, 0.0, false);
  // An --out in a folder that does not exist is named before gnuplot runs (issue 28: its raw script was shown).
  const std::string e =
      error_of<std::invalid_argument>([&] { plot_runs({tmp / "ok"}, tmp / "no/such/dir/x.png", {}); });
  EXPECT_CONTAINS(e, "cannot write");
  EXPECT_EQ(e.find("gnuplot"), std::string::npos) << e;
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

// A newline in a title used to end gnuplot's string and ran the next line.
TEST(Plot, UserTextCannotRunGnuplotCommands) {
  TempDir tmp;
  const std::string pwned = tmp / "pwned";
  make_run(tmp / "it's a run", 20, 0.0, false);
  const std::string title = "x\nsystem(\"touch " + pwned + "\")\n#";
  const std::string out = tmp / "p.svg";
  plot_runs({"label\nsystem(\"touch " + pwned + "\")=" + (tmp / "it's a run")}, out, {title, 900, 600, 1});
  EXPECT_FALSE(fs::exists(pwned)) << "user text ran a gnuplot command";
  const std::string svg = read_file(out);
  EXPECT_CONTAINS(svg, "touch " + pwned);  // the title is still drawn, newlines as spaces
  EXPECT_EQ(gp_quote("a'b\nc\rd`e`@f"), "'a''b c d`e`@f'");
  // Nor can a label add lines to the data file through its comment line.
  const PlotScript ps = plot_script({"a\n1 2 3=" + (tmp / "it's a run")}, out, {}, "D", "T");
  EXPECT_EQ(ps.data.find("\n1 2 3"), std::string::npos);
  EXPECT_CONTAINS(ps.gnuplot, "title 'a 1 2 3'");
}

TEST(Plot, FormatFromTheExtension) {
  TempDir tmp;
  make_run(tmp / "r", 20, 0.0, false);
  plot_runs({tmp / "r"}, tmp / "c.pdf", {});
  EXPECT_EQ(read_file(tmp / "c.pdf").substr(0, 5), "%PDF-");
  plot_runs({tmp / "r"}, tmp / "c.svg", {});
  EXPECT_CONTAINS(read_file(tmp / "c.svg").substr(0, 400), "<svg");
  plot_runs({tmp / "r"}, tmp / "c.PNG", {});
  EXPECT_EQ(read_file(tmp / "c.PNG").substr(0, 4), "\x89PNG");
  // Bad input (exit 2 from the CLI), not a runtime failure.
  const std::string e = error_of<std::invalid_argument>([&] { plot_runs({tmp / "r"}, tmp / "c.jpg", {}); });
  EXPECT_CONTAINS(e, "\".jpg\"");
  EXPECT_CONTAINS(e, ".png, .pdf or .svg");
  EXPECT_FALSE(fs::exists(tmp / "c.jpg"));
}

// Data lines of block `index` of plot_script's data, as numbers.
std::vector<std::vector<double>> block(const std::string& data, int index) {
  std::vector<std::vector<double>> rows;
  int b = 0;
  std::size_t pos = 0;
  bool blank = false;
  while (pos < data.size()) {
    std::size_t end = data.find('\n', pos);
    if (end == std::string::npos) end = data.size();
    const std::string line = data.substr(pos, end - pos);
    pos = end + 1;
    if (line.empty()) {
      if (!blank) ++b;
      blank = true;
      continue;
    }
    blank = false;
    if (line[0] == '#' || b / 2 != index) continue;
    std::vector<double> v;
    std::size_t at = 0;
    while (at < line.size()) {
      std::size_t next = line.find(' ', at);
      if (next == std::string::npos) next = line.size();
      v.push_back(std::strtod(line.substr(at, next - at).c_str(), nullptr));
      at = next + 1;
    }
    rows.push_back(v);
  }
  return rows;
}

TEST(Plot, AxesBandsLegendsAndFlatPanels) {
  TempDir tmp;
  // Two seeds far apart: mean +- sd leaves [0, 1] for the rate and 0 for the violation.
  for (int s = 0; s < 2; ++s) {
    const std::string dir = tmp / (s ? "s1" : "s0");
    ensure_writable_dir(dir);
    MetricsWriter w(dir + "/metrics.csv");
    for (int it = 0; it < 200; ++it) {
      MetricsRow r;
      r.iteration = it;
      r.env_steps = 600LL * (it + 1);  // ends at 120k
      r.objective_return = s ? -10 : -50;
      r.utility_return = 1;
      r.constraint_violation = s ? 0.0 : 4.0;
      r.peak_violation_rate = s ? 0.0 : 0.6;
      r.consensus_error = 0;  // flat
      r.lambda_mean = s;
      w.append(r);
    }
    w.flush();
  }
  const PlotScript two = plot_script({tmp / "s0", tmp / "s1"}, tmp / "x.png", {}, "D", "T");
  const auto rows = block(two.data, 0);
  ASSERT_EQ(rows.size(), 200u);
  for (const auto& r : rows) {
    ASSERT_EQ(r.size(), 1u + 3 * 6);
    EXPECT_GE(r[1 + 3 * 2 + 1], 0.0);  // violation band low
    EXPECT_GE(r[1 + 3 * 3 + 1], 0.0);  // rate band low
    EXPECT_LE(r[1 + 3 * 3 + 2], 1.0);  // rate band high
    EXPECT_GE(r[1 + 3 * 5 + 1], 0.0);  // lambda band low
  }
  EXPECT_LT(rows.back()[1 + 3 * 2 + 1], rows.back()[1 + 3 * 2]);  // the band is still there
  EXPECT_CONTAINS(two.gnuplot, "set xrange [0:120000]");
  EXPECT_CONTAINS(two.gnuplot, "set ylabel 'fraction of agent-steps'");
  EXPECT_CONTAINS(two.gnuplot, "title '2 runs'");
  EXPECT_CONTAINS(two.gnuplot, "'constant 0'");    // the consensus panel
  EXPECT_CONTAINS(two.gnuplot, "'constant -30'");  // the objective's mean (-50 and -10) is flat too
  const PlotScript one = plot_script({tmp / "s0"}, tmp / "x.png", {}, "D", "T");
  EXPECT_CONTAINS(one.gnuplot, "title '1 run'");
  EXPECT_EQ(one.gnuplot.find("runs'"), std::string::npos);
  const PlotScript named = plot_script({"mine=" + (tmp / "s0")}, tmp / "x.png", {}, "D", "T");
  EXPECT_CONTAINS(named.gnuplot, "title 'mine'");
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
