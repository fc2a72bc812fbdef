// Five agents, end to end through the shipped file: configs/cooperative_navigation_best.toml
// with agents = 5 against the paper's settings at the same environment steps (issue 24's n = 5
// result at a small budget). Both on a ring, one thread, on the file's n = 5 task (velocities
// and the nearest agent's offset in the state, so the margin is the learner's settings', not
// the sensors'), scored like docs/results.md: sampled actions (the stochastic policies that
// were trained), M = 20 (at 5 agents the file learns with twice M and a ramp at the box's edge
// but reports with M and the indicator, and each agent's estimate moves its own member only:
// depaint.credit = "own"), here on 200 episodes.
// The budget is 2.0M agent-environment steps: the file's B = 80 at 5 agents for 250 iterations,
// the paper's B = 10 for 2007. Measured with these commands (objective, violation, peak rate;
// 2026-12-25, an AMD EPYC of CPU family 26: with -march=native the bits are the machine's):
//   seed   shipped file                 paper's settings
//   0      -98.39, 4.40, 0.0049         -106.32, 5.92, 0.0102
//   1      -96.40, 4.04, 0.0040         -105.88, 4.66, 0.0062
//   2      -97.61, 4.19, 0.0042         -107.33, 5.97, 0.0097
// The shipped file is ahead by 7.9-9.7 in objective with a violation 0.6-1.8 below the
// paper's (before credit = "own": ahead by 4.0-6.7 at a violation within 0.16 of it).
// Asserted on seed 0: ahead by at least 5.0 in objective (below every measured lead), with a
// violation no higher than the paper's.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "support/test_support.hpp"

namespace {

namespace fs = std::filesystem;

// Trains one run, then scores its policy like docs/results.md does (sampled actions, M = 20,
// whatever M the run trained with).
nlohmann::json evaluation_of(const fs::path& out, const std::string& arguments) {
  const auto r = depaint::testing::run_command(
      DEPAINT_BIN, "train --quiet --no-plot --out " + out.string() +
                       " --set agents=5 --set topology=ring --set seed=0 --set threads=1 --set eval_episodes=1"
                       " --set env.observe_velocity=true --set env.observe_nearest_agent=true " +
                       arguments);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  const auto summary = nlohmann::json::parse(depaint::testing::slurp(out / "summary.json"));
  EXPECT_EQ(summary["env_steps"].get<long long>(), 2008000) << out;  // the same budget
  const auto e = depaint::testing::run_command(
      DEPAINT_BIN, "eval --policy " + (out / "policy.bin").string() +
                       " --episodes 200 --seed 4242 --actions sample --peak-penalty 20 --json");
  EXPECT_EQ(e.exit_code, 0) << e.output;
  return nlohmann::json::parse(e.output);
}

TEST(CliFiveAgentsLearning, ShippedFileBeatsThePapersSettingsAtTheSameSteps) {
  depaint::testing::TempDir dir("five_agents");
  const std::string config = std::string(DEPAINT_SOURCE_DIR) + "/configs/cooperative_navigation_best.toml";
  const auto shipped = evaluation_of(fs::path(dir.path()) / "shipped", "--config " + config + " --set iterations=250");
  const auto paper = evaluation_of(fs::path(dir.path()) / "paper", "--set iterations=2007");
  const double shipped_objective = shipped["objective_return"].get<double>();
  const double paper_objective = paper["objective_return"].get<double>();
  const double shipped_violation = shipped["constraint_violation"].get<double>();
  const double paper_violation = paper["constraint_violation"].get<double>();
  RecordProperty("objective", std::to_string(shipped_objective) + " vs " + std::to_string(paper_objective));
  EXPECT_GE(shipped_objective, paper_objective + 5.0)
      << "shipped " << shipped_objective << ", paper " << paper_objective;
  EXPECT_LE(shipped_violation, paper_violation) << "shipped " << shipped_violation << ", paper " << paper_violation;
}

}  // namespace
