// Reference teams: the scripted controllers beat the uniform random
// team by a stated margin on a few hundred episodes, see only the observation,
// and unknown names are refused with the task's list.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "algo/controllers.hpp"
#include "env/registry.hpp"

namespace {

using depaint::algo::controller_names;
using depaint::algo::evaluate_controller;
using depaint::env::TaskConfig;

TaskConfig coop(int agents) {
  TaskConfig c;
  c.name = "cooperative_navigation";
  c.set("agents", agents);
  return c;
}

TEST(Controllers, EachTaskListsRandomThenItsOwn) {
  EXPECT_EQ(controller_names(coop(3)), (std::vector<std::string>{"random", "landmark"}));
  TaskConfig with_velocities = coop(3);
  with_velocities.set("observe_velocity", true);
  EXPECT_EQ(controller_names(with_velocities), (std::vector<std::string>{"random", "landmark", "spread"}));
  TaskConfig pp;
  pp.name = "predator_prey";
  EXPECT_EQ(controller_names(pp), (std::vector<std::string>{"random", "greedy_pursuit"}));
}

// Measured with 1000 episodes (seed 0): landmark -32.3, violation 0.54, peak rate 0.0029;
// random -71.2, 76.2, 0.234. The margins leave room for 300 episodes' noise (standard error ~0.8).
TEST(Controllers, LandmarkBeatsRandomOnCooperativeNavigation) {
  const auto c = evaluate_controller(coop(3), "landmark", 20, 20.0, 0.99, 300, 7);
  const auto r = evaluate_controller(coop(3), "random", 20, 20.0, 0.99, 300, 7);
  EXPECT_EQ(c.episodes, 300);
  EXPECT_GT(c.objective_return, r.objective_return + 30.0);
  EXPECT_GT(c.objective_return, -36.0);
  EXPECT_LT(c.constraint_violation, 3.0);
  EXPECT_GT(r.constraint_violation, 40.0);
  EXPECT_LT(c.peak_violation_rate, 0.01);
  EXPECT_GT(r.peak_violation_rate, 0.15);
}

// docs/predator_prey.md: the greedy chase makes 3.01 captures per episode on 3 vs 2
// with the prey scripted on the box walls, the random team 0.009.
// The reference team for issue 24's n = 5 bars (objective >= -77, violation <= 1, peak rate <=
// 0.5%), which the landmark controller misses, on the fixed episodes (1000, seed 4242):
// measured spread -55.71 / 0.21 / 0.35%, landmark -69.16 / 3.07 / 0.48%. (On 300 episodes of
// seed 7 spread reads 0.93 / 0.49%: the bars need the larger sample.)
TEST(Controllers, SpreadMeetsTheFiveAgentBarsTheLandmarkControllerMisses) {
  TaskConfig five = coop(5);
  five.set("observe_velocity", true);
  const auto s = evaluate_controller(five, "spread", 20, 20.0, 0.99, 1000, 4242);
  const auto l = evaluate_controller(five, "landmark", 20, 20.0, 0.99, 1000, 4242);
  EXPECT_GT(s.objective_return, -60.0);
  EXPECT_GT(s.objective_return, l.objective_return + 10.0);
  EXPECT_LT(s.constraint_violation, 0.5);
  EXPECT_GT(l.constraint_violation, 2.5);
  EXPECT_LT(s.peak_violation_rate, 0.004);
}

TEST(Controllers, SpreadRefusesAStateWithoutVelocities) {
  try {
    evaluate_controller(coop(5), "spread", 20, 20.0, 0.99, 10, 0);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("observe_velocity = true"), std::string::npos) << e.what();
  }
}

TEST(Controllers, GreedyPursuitCatchesScriptedPrey) {
  TaskConfig pp;
  pp.name = "predator_prey";
  pp.set("predators", 3).set("prey", 2).set("scripted_prey", true);
  const auto c = evaluate_controller(pp, "greedy_pursuit", 20, 20.0, 0.99, 300, 3);
  const auto r = evaluate_controller(pp, "random", 20, 20.0, 0.99, 300, 3);
  double cc = -1, rc = -1;
  for (const auto& [name, v] : c.per_type)
    if (name == "capture_rate") cc = v;
  for (const auto& [name, v] : r.per_type)
    if (name == "capture_rate") rc = v;
  EXPECT_GT(cc, 2.0);
  EXPECT_LT(rc, 0.2);
}

TEST(Controllers, LearningPreyFleeAndTheTeamStillRuns) {
  TaskConfig pp;
  pp.name = "predator_prey";
  pp.set("predators", 2).set("prey", 1);
  const auto c = evaluate_controller(pp, "greedy_pursuit", 20, 20.0, 0.99, 50, 1);
  EXPECT_EQ(c.episodes, 50);
  EXPECT_TRUE(std::isfinite(c.objective_return));
}

TEST(Controllers, SameSeedSameNumbers) {
  const auto a = evaluate_controller(coop(4), "landmark", 20, 20.0, 0.99, 50, 11);
  const auto b = evaluate_controller(coop(4), "landmark", 20, 20.0, 0.99, 50, 11);
  EXPECT_EQ(a.objective_return, b.objective_return);
  EXPECT_EQ(a.peak_violation_rate, b.peak_violation_rate);
}

TEST(Controllers, UnknownNameListsTheTasksControllers) {
  try {
    evaluate_controller(coop(3), "greedy_pursuit", 20, 20.0, 0.99, 10, 0);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("random, landmark"), std::string::npos) << e.what();
  }
  EXPECT_THROW(evaluate_controller(coop(3), "landmark", 20, 20.0, 0.99, 0, 0), std::invalid_argument);
}

}  // namespace
