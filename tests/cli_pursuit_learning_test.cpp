// Pursuit learning, end to end through the shipped config: against scripted prey
// a predator trained with configs/predator_prey_pursuit_3v2.toml learns to
// capture, while still learning its constraints. capture_rate counts real
// captures (colliding predator-prey pairs per episode), not the shaped reward.
#include <gtest/gtest.h>

#include "io/metrics.hpp"
#include "support/test_support.hpp"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

double window_mean(const std::vector<double>& v, std::size_t begin, std::size_t end) {
  double s = 0;
  for (std::size_t k = begin; k < end; ++k) s += v[k];
  return s / static_cast<double>(end - begin);
}

// One predator (a team of one: no average constraint, W = [[1]]) against one
// scripted prey, 1000 iterations (about a second). Measured with this command
// (capture_rate, mean of the first vs the last 100 rows of metrics.csv):
//   seed 0: 0.013 -> 0.188   seed 1: 0.008 -> 0.194   seed 2: 0.004 -> 0.203
//   seed 3: 0.005 -> 0.252   seed 4: 0.006 -> 0.155
// peak violation rate 0.078-0.088 -> 0.0000-0.0004 on the same runs.
// Asserted: a rise of at least 0.08 captures per episode and at least 4x the
// start (smallest measured: +0.149 and 13x). Without the pursuit settings
// (configs/predator_prey_scripted_3v2.toml, --set predators=1 prey=1) the same
// budget measured 0.002 -> 0.000 on seeds 0 and 1: the rise comes from them.
TEST(CliPursuitLearning, PredatorLearnsToCaptureScriptedPrey) {
  depaint::testing::TempDir dir("pursuit");
  const fs::path out = fs::path(dir.path()) / "run";
  const std::string config = std::string(DEPAINT_SOURCE_DIR) + "/configs/predator_prey_pursuit_3v2.toml";
  const auto r = depaint::testing::run_command(
      DEPAINT_BIN, "train --quiet --no-plot --config " + config + " --out " + out.string() +
                       " --set predators=1 --set prey=1 --set iterations=1000 --set seed=0 --set threads=1"
                       " --set eval_episodes=10");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto m = depaint::io::read_metrics_csv((out / "metrics.csv").string());
  ASSERT_TRUE(m.count("capture_rate")) << "metrics.csv has no capture_rate column";
  const auto& capture = m.at("capture_rate");
  const auto& peak = m.at("peak_violation_rate");
  ASSERT_EQ(capture.size(), 1001u);
  const std::size_t n = capture.size(), w = 100;
  const double first = window_mean(capture, 0, w), last = window_mean(capture, n - w, n);
  EXPECT_GE(last, first + 0.08) << "capture rate first " << first << " last " << last;
  EXPECT_GE(last, 4.0 * first) << "capture rate first " << first << " last " << last;
  // The constraint is learned too: the chase must not take the predator out of the box.
  const double peak_first = window_mean(peak, 0, w), peak_last = window_mean(peak, n - w, n);
  EXPECT_LT(peak_last, 0.25 * peak_first) << "peak violation rate first " << peak_first << " last " << peak_last;
  // summary.json reports the same windows, capture_rate included.
  const auto summary = nlohmann::json::parse(depaint::testing::slurp(out / "summary.json"));
  EXPECT_NEAR(summary["first_window"]["capture_rate"].get<double>(), first, 1e-9);
  EXPECT_NEAR(summary["last_window"]["capture_rate"].get<double>(), last, 1e-9);
  EXPECT_GE(summary["evaluation"]["capture_rate"].get<double>(), 0.0);
}

}  // namespace
