// Five agents, end to end through the shipped file: configs/cooperative_navigation_best.toml
// with agents = 5 against the paper's settings at the same environment steps (issue 24's n = 5
// result at a small budget). Both on a ring, one thread, evaluated with sampled actions (the
// stochastic policies that were trained) on 200 episodes. The budget is 1.0M agent-environment
// steps: the shipped file's B = 40 for 250 iterations, the paper's B = 10 for 1003.
// Measured with these commands (final evaluation: objective, violation, peak rate):
//   seed   shipped file                 paper's settings
//   0      -93.21, 9.10, 0.0210         -97.38, 8.10, 0.0176
//   1      -93.38, 7.03, 0.0155         -97.32, 6.81, 0.0146
//   2      -95.21, 7.22, 0.0157         -100.27, 7.02, 0.0144
// The shipped file is ahead by 3.9-5.1 in objective at a violation within 1.0 of the paper's
// (at 2.0M steps, docs/results.md, by 13 at 5 seeds). Below 1M it is not ahead yet (0.6M
// steps: behind by 0.4-1.3 on seeds 0-2), so the test needs this budget: about 40 s for each
// run. Asserted on seed 0: ahead by at least 2.0 in objective (half the smallest measured
// margin), with a violation at most 2.0 above the paper's.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "support/test_support.hpp"

namespace {

namespace fs = std::filesystem;

nlohmann::json summary_of(const fs::path& out, const std::string& arguments) {
  const auto r = depaint::testing::run_command(
      DEPAINT_BIN, "train --quiet --no-plot --out " + out.string() +
                       " --set agents=5 --set topology=ring --set seed=0 --set threads=1 --set eval_episodes=200"
                       " --set eval_actions=sample " +
                       arguments);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return nlohmann::json::parse(depaint::testing::slurp(out / "summary.json"));
}

TEST(CliFiveAgentsLearning, ShippedFileBeatsThePapersSettingsAtTheSameSteps) {
  depaint::testing::TempDir dir("five_agents");
  const std::string config = std::string(DEPAINT_SOURCE_DIR) + "/configs/cooperative_navigation_best.toml";
  const auto shipped_run = summary_of(fs::path(dir.path()) / "shipped", "--config " + config + " --set iterations=250");
  const auto paper_run = summary_of(fs::path(dir.path()) / "paper", "--set iterations=1003");
  ASSERT_EQ(shipped_run["env_steps"].get<long long>(), 1004000);  // the same budget
  ASSERT_EQ(paper_run["env_steps"].get<long long>(), 1004000);
  const auto& shipped = shipped_run["evaluation"];
  const auto& paper = paper_run["evaluation"];
  const double shipped_objective = shipped["objective_return"].get<double>();
  const double paper_objective = paper["objective_return"].get<double>();
  const double shipped_violation = shipped["constraint_violation"].get<double>();
  const double paper_violation = paper["constraint_violation"].get<double>();
  RecordProperty("objective", std::to_string(shipped_objective) + " vs " + std::to_string(paper_objective));
  EXPECT_GE(shipped_objective, paper_objective + 2.0)
      << "shipped " << shipped_objective << ", paper " << paper_objective;
  EXPECT_LE(shipped_violation, paper_violation + 2.0)
      << "shipped " << shipped_violation << ", paper " << paper_violation;
}

}  // namespace
