// Five agents, end to end through the shipped file: configs/cooperative_navigation_best.toml
// with agents = 5 against the paper's settings at the same environment steps (issue 24's n = 5
// result at a small budget). Both on a ring, one thread, on the file's task (velocities in the
// state, env.observe_velocity = true, so the margin is the learner's settings', not the sensors'),
// evaluated with sampled actions (the stochastic policies that were trained) on 200 episodes.
// The budget is 2.0M agent-environment steps: the file's B = 80 at 5 agents for 250 iterations,
// the paper's B = 10 for 2007. Measured with these commands (final evaluation: objective,
// violation, peak rate):
//   seed   shipped file                 paper's settings
//   0      -93.76, 6.73, 0.0138         -101.35, 5.93, 0.0103
//   1      -94.94, 4.57, 0.0078         -99.79, 4.84, 0.0087
//   2      -97.49, 5.45, 0.0099         -104.11, 5.15, 0.0081
// The shipped file is ahead by 4.9-7.6 in objective at a violation within 0.8 of the
// paper's. At 1.0M steps (125 iterations at B = 80) it is not ahead yet (behind by 1.3-3.1 on
// seeds 0-2, with 3-4x the violation), so the test needs this budget: 72-138 s per run measured
// with other runs sharing the 2 cores. Asserted on seed 0: ahead by at least 3.0 in objective (below every measured
// lead), with a violation at most 2.0 above the paper's.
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
                       " --set eval_actions=sample --set env.observe_velocity=true " +
                       arguments);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return nlohmann::json::parse(depaint::testing::slurp(out / "summary.json"));
}

TEST(CliFiveAgentsLearning, ShippedFileBeatsThePapersSettingsAtTheSameSteps) {
  depaint::testing::TempDir dir("five_agents");
  const std::string config = std::string(DEPAINT_SOURCE_DIR) + "/configs/cooperative_navigation_best.toml";
  const auto shipped_run = summary_of(fs::path(dir.path()) / "shipped", "--config " + config + " --set iterations=250");
  const auto paper_run = summary_of(fs::path(dir.path()) / "paper", "--set iterations=2007");
  ASSERT_EQ(shipped_run["env_steps"].get<long long>(), 2008000);  // the same budget
  ASSERT_EQ(paper_run["env_steps"].get<long long>(), 2008000);
  const auto& shipped = shipped_run["evaluation"];
  const auto& paper = paper_run["evaluation"];
  const double shipped_objective = shipped["objective_return"].get<double>();
  const double paper_objective = paper["objective_return"].get<double>();
  const double shipped_violation = shipped["constraint_violation"].get<double>();
  const double paper_violation = paper["constraint_violation"].get<double>();
  RecordProperty("objective", std::to_string(shipped_objective) + " vs " + std::to_string(paper_objective));
  EXPECT_GE(shipped_objective, paper_objective + 3.0)
      << "shipped " << shipped_objective << ", paper " << paper_objective;
  EXPECT_LE(shipped_violation, paper_violation + 2.0)
      << "shipped " << shipped_violation << ", paper " << paper_violation;
}

}  // namespace
