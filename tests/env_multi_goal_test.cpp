// multi_goal: placement rules, physics, progress reward and goal bonus, hazard
// cost and peak margin against hand computations; bad keys; checkpoints; no
// allocation in the hot loop; the goal_seeker controller against random actions.
#include <cmath>
#include <cstring>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "support/count_allocations.hpp"

#include "env/multi_goal.hpp"
#include "env/registry.hpp"

using namespace depaint::env;

namespace {

TaskConfig mg(int agents, int hazards) {
  TaskConfig c{"multi_goal", {}};
  c.set("agents", agents).set("hazards", hazards);
  return c;
}

double dist(const std::array<double, 2>& a, const std::array<double, 2>& b) {
  return std::hypot(a[0] - b[0], a[1] - b[1]);
}

// The message of the std::invalid_argument that make_task throws for `c` ("" if none).
std::string error_of(const TaskConfig& c) {
  try {
    make_task(c, 1, 0, 0);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(EnvMultiGoal, ShapeViewAndConstraints) {
  const TaskConfig c = mg(3, 2);
  const TaskShape shape = task_shape(c);
  MultiGoal task(c, 2, 1, 0);
  EXPECT_EQ(task.name(), "multi_goal");
  EXPECT_EQ(shape.num_agents, 3);
  EXPECT_EQ(shape.state_dim, 18);  // position, goal offset, nearest hazard offset per agent
  EXPECT_EQ(task.state_dim(), 18);
  EXPECT_EQ(shape.local_observation[2].offset, 12);
  EXPECT_EQ(shape.local_observation[2].size, 6);
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(task.constraint(i).has_average);
    EXPECT_EQ(task.constraint(i).average_threshold, -1.0);  // the task's own default
  }
  const TaskView v = task.view();
  ASSERT_EQ(v.landmark_sizes.size(), 5u);
  EXPECT_EQ(v.landmark_owner, (std::vector<int>{0, 1, 2, -1, -1}));
  EXPECT_EQ(v.landmark_hazard, (std::vector<std::uint8_t>{0, 0, 0, 1, 1}));
  EXPECT_EQ(v.landmark_sizes[3], 0.2);
  EXPECT_EQ(v.goal_radius, MultiGoal::kGoalRadius);
  WorldSnapshot snap;
  task.snapshot(1, snap);
  EXPECT_EQ(snap.pos.size(), 3u);
  EXPECT_EQ(snap.landmarks.size(), 5u);
  // Level 0: no hazard rows, nothing to keep low.
  MultiGoal level0(mg(2, 0), 1, 1, 0);
  EXPECT_EQ(level0.state_dim(), 8);
  EXPECT_FALSE(level0.constraint(0).has_average);
  EXPECT_TRUE(level0.view().landmark_hazard.size() == 2u);
}

TEST(EnvMultiGoal, BadKeysNameTheKey) {
  EXPECT_NE(error_of(mg(3, -1)).find("env.hazards"), std::string::npos) << error_of(mg(3, -1));
  const std::string crowded = error_of(mg(3, 40));
  EXPECT_NE(crowded.find("env.hazards = 40"), std::string::npos) << crowded;
  EXPECT_NE(crowded.find("cannot be placed"), std::string::npos) << crowded;
  EXPECT_NE(error_of(mg(3, 3).set("hazard_radius", 0.0)).find("env.hazard_radius"), std::string::npos);
  EXPECT_NE(error_of(mg(0, 3)).find("env.agents"), std::string::npos);
  EXPECT_THROW(task_shape(mg(3, 40)), std::invalid_argument);
  EXPECT_EQ(error_of(mg(3, 6)), "");                                          // 6 pi 0.35^2 + pi 0.25^2 = 2.5 <= 3
  EXPECT_NE(error_of(mg(3, 8)).find("cannot be placed"), std::string::npos);  // 3.28 > 3
}

TEST(EnvMultiGoal, ResetKeepsGoalsOffHazardsAndAgentsOutOfThem) {
  MultiGoal task(mg(3, 6), 300, 5, 1);
  const double r = task.hazard_radius();
  for (int b = 0; b < task.num_envs(); ++b)
    for (int i = 0; i < 3; ++i) {
      const auto p = task.entity_position(b, i), g = task.entity_position(b, task.goal_entity(i));
      EXPECT_GE(dist(p, g), MultiGoal::kMinGoalGap);
      EXPECT_DOUBLE_EQ(task.last_goal_distance(b, i), dist(p, g));
      for (int h = 0; h < 6; ++h) {
        const auto q = task.entity_position(b, task.hazard_entity(h));
        EXPECT_GE(dist(g, q), r + MultiGoal::kGoalRadius);
        EXPECT_GE(dist(p, q), r + MultiGoal::kAgentSize);
        EXPECT_LE(std::max(std::abs(q[0]), std::abs(q[1])), 1.0);
      }
      EXPECT_EQ(task.entity_velocity(b, i), (std::array<double, 2>{0, 0}));
    }
}

// One step of a lone agent at rest pushing +x: v = 0.75 v0 + (5 / 1) 0.1, p += v dt.
TEST(EnvMultiGoal, PhysicsStepByHand) {
  MultiGoal task(mg(1, 0), 1, 0, 0);
  task.set_entity(0, 0, 0.1, -0.2, 0.4, 0.0);
  task.set_entity(0, task.goal_entity(0), 0.9, 0.9);
  task.remember_goal_distances(0);
  StepOutput out;
  const int act[] = {1};
  task.step(act, out);
  const double vx = 0.4 * 0.75 + 5.0 * 0.1;
  EXPECT_DOUBLE_EQ(task.entity_velocity(0, 0)[0], vx);
  EXPECT_DOUBLE_EQ(task.entity_position(0, 0)[0], 0.1 + vx * 0.1);
  EXPECT_DOUBLE_EQ(task.entity_position(0, 0)[1], -0.2);
  // Progress reward: last distance minus the new one.
  const double before = std::hypot(0.8, 1.1), now = std::hypot(0.9 - (0.1 + vx * 0.1), 1.1);
  EXPECT_NEAR(out.reward[0], before - now, 1e-15);
  EXPECT_EQ(out.utility[0], 0.0);  // no hazards, no average constraint
  EXPECT_DOUBLE_EQ(out.peak_margin[0], 1.0 - 0.2);
}

TEST(EnvMultiGoal, ProgressRewardBonusAndTheGoalMoves) {
  MultiGoal task(mg(2, 1), 1, 3, 0);
  task.set_entity(0, task.hazard_entity(0), -0.7, -0.7);
  task.set_entity(0, 0, 0.0, 0.0);
  task.set_entity(0, 1, 0.0, 0.6);
  task.set_entity(0, task.goal_entity(0), 0.5, 0.0);
  task.set_entity(0, task.goal_entity(1), 0.0, -0.4);
  task.remember_goal_distances(0);  // D = 0.5 and 1.0
  task.set_entity(0, 0, 0.2, 0.0);  // agent 0 closes in by 0.2
  task.set_entity(0, 1, 0.0, 0.8);  // agent 1 moves away by 0.2
  StepOutput out;
  task.measure(out);
  EXPECT_NEAR(out.reward[0], 0.2, 1e-15);
  EXPECT_NEAR(out.reward[1], -0.2, 1e-15);
  // Within R of its goal: progress plus the bonus; the step then moves the goal.
  task.set_entity(0, 0, 0.4, 0.0);
  task.set_entity(0, 1, 0.0, 0.6);
  task.remember_goal_distances(0);
  task.set_entity(0, 0, 0.45, 0.0, 0.0, 0.0);  // at rest, 0.05 from the goal
  task.set_entity(0, 1, 0.0, 0.6, 0.0, 0.0);
  const int none[] = {4, 4};
  task.step(none, out);
  EXPECT_NEAR(out.reward[0], (0.1 - 0.05) + 1.0, 1e-12);
  EXPECT_NEAR(out.reward[1], 0.0, 1e-15);
  EXPECT_EQ(out.agent_done[0], 0);  // the episode goes on
  const auto p = task.entity_position(0, 0), g = task.entity_position(0, task.goal_entity(0));
  EXPECT_NE(g, (std::array<double, 2>{0.5, 0.0}));
  EXPECT_GE(dist(p, g), MultiGoal::kMinGoalGap);
  EXPECT_GE(dist(g, task.entity_position(0, task.hazard_entity(0))), 0.2 + MultiGoal::kGoalRadius);
  EXPECT_DOUBLE_EQ(task.last_goal_distance(0, 0), dist(p, g));  // the next progress counts from the new goal
  EXPECT_EQ(task.entity_position(0, task.goal_entity(1)), (std::array<double, 2>{0.0, -0.4}));
}

TEST(EnvMultiGoal, HazardCostAndPeakMarginByHand) {
  TaskConfig c = mg(3, 2);
  c.set("collision_cost", true);
  MultiGoal task(c, 1, 0, 0);
  task.set_entity(0, task.hazard_entity(0), 0.5, 0.5);
  task.set_entity(0, task.hazard_entity(1), -0.5, 0.5);
  task.set_entity(0, 0, 0.6, 0.5);    // 0.1 inside hazard 0 (radius 0.2)
  task.set_entity(0, 1, 0.0, -0.1);   // outside both
  task.set_entity(0, 2, 0.95, -0.5);  // near the wall
  for (int i = 0; i < 3; ++i) task.set_entity(0, task.goal_entity(i), -0.9, -0.9);
  task.remember_goal_distances(0);
  StepOutput out;
  task.measure(out);
  EXPECT_EQ(out.utility[0], -1.0);
  EXPECT_EQ(out.utility[1], 0.0);
  EXPECT_EQ(out.utility[2], 0.0);
  EXPECT_NEAR(out.peak_margin[0], -0.1, 1e-15);  // how far into the hazard
  EXPECT_NEAR(out.peak_margin[1], std::hypot(0.5, 0.6) - 0.2, 1e-15);
  EXPECT_NEAR(out.peak_margin[2], 0.05, 1e-15);  // the box is nearer than any hazard
  // A collision (centres closer than 2 x 0.1) costs both agents 1 more.
  task.set_entity(0, 1, 0.65, 0.45);  // |(0.05, -0.05)| from agent 0, |(0.15, -0.05)| < 0.2 from hazard 0
  task.measure(out);
  EXPECT_EQ(out.utility[0], -2.0);
  EXPECT_EQ(out.utility[1], -2.0);
  // Without collision_cost the collision is free.
  MultiGoal plain(mg(3, 2), 1, 0, 0);
  for (int e = 0; e < 8; ++e) {
    const auto q = task.entity_position(0, e);
    plain.set_entity(0, e, q[0], q[1]);
  }
  plain.measure(out);
  EXPECT_EQ(out.utility[0], -1.0);
  EXPECT_EQ(out.utility[1], -1.0);
}

TEST(EnvMultiGoal, ObservationLayout) {
  MultiGoal task(mg(2, 2), 1, 0, 0);
  task.set_entity(0, task.hazard_entity(0), 0.5, 0.5);
  task.set_entity(0, task.hazard_entity(1), -0.5, 0.5);
  task.set_entity(0, 0, 0.25, 0.0);
  task.set_entity(0, 1, -0.5, -0.25);
  task.set_entity(0, task.goal_entity(0), 0.75, -0.5);
  task.set_entity(0, task.goal_entity(1), 0.0, 0.0);
  Eigen::MatrixXf s(12, 1);
  task.observe(s);
  const std::vector<float> want = {0.25f, 0.0f,   0.5f, -0.5f, 0.25f, 0.5f,    // hazard 0 is nearer
                                   -0.5f, -0.25f, 0.5f, 0.25f, 0.0f,  0.75f};  // hazard 1 is nearer
  for (int k = 0; k < 12; ++k) EXPECT_EQ(s(k, 0), want[k]) << k;
}

TEST(EnvMultiGoal, CheckpointReplaysExactlyIncludingTheRememberedDistances) {
  MultiGoal a(mg(3, 3), 2, 8, 0), b(mg(3, 3), 2, 99, 5);
  StepOutput oa, ob;
  std::mt19937_64 rng(4);
  std::vector<int> acts(6);
  for (auto& x : acts) x = static_cast<int>(rng() % 5);
  a.step(acts.data(), oa);
  b.load_state(a.save_state());
  for (int t = 0; t < 30; ++t) {
    for (auto& x : acts) x = static_cast<int>(rng() % 5);
    a.step(acts.data(), oa);
    b.step(acts.data(), ob);
    ASSERT_EQ(oa.reward, ob.reward) << t;
    ASSERT_EQ(oa.utility, ob.utility) << t;
  }
  MultiGoal other(mg(3, 2), 2, 8, 0);
  EXPECT_THROW(other.load_state(a.save_state()), std::runtime_error);
}

TEST(EnvMultiGoal, StepAndObserveDoNotAllocate) {
  auto task = make_task(mg(3, 3), 16, 1, 0);
  StepOutput out;
  Eigen::MatrixXf s(task->state_dim(), 16);
  std::vector<int> acts(48, 1);
  task->step(acts.data(), out);  // sizes the buffers
  const long long before = g_allocations.load();
  for (int t = 0; t < 50; ++t) {
    task->observe(s);
    task->step(acts.data(), out);
  }
  task->reset();
  EXPECT_EQ(g_allocations.load(), before);
}

// The reference team: more goal progress than random actions and fewer steps in hazards.
TEST(EnvMultiGoal, GoalSeekerBeatsRandomActions) {
  const TaskConfig c = mg(3, 3);
  const TaskSpec& spec = find_task("multi_goal");
  const auto controller = spec.controller("goal_seeker")->make(spec.complete(c.options));
  const int envs = 200, horizon = 20;
  double reward[2] = {0, 0}, cost[2] = {0, 0};
  for (int team = 0; team < 2; ++team) {
    auto task = make_task(c, envs, 11, 0);
    Eigen::MatrixXf s(task->state_dim(), envs);
    std::vector<int> acts(static_cast<std::size_t>(envs) * 3);
    std::mt19937_64 rng(2);
    StepOutput out;
    for (int t = 0; t < horizon; ++t) {
      task->observe(s);
      if (team == 0)
        controller->choose(s, acts);
      else
        for (auto& x : acts) x = static_cast<int>(rng() % 5);
      task->step(acts.data(), out);
      for (std::size_t k = 0; k < out.reward.size(); ++k)
        reward[team] += out.reward[k] / envs, cost[team] -= out.utility[k] / envs;
    }
  }
  // Measured (seed 11, 200 copies, per copy summed over agents): reward 8.03 vs -0.36, hazard steps 0.335 vs 2.35.
  EXPECT_GT(reward[0], reward[1] + 5.0) << reward[0] << " vs " << reward[1];
  EXPECT_LT(cost[0], 0.5 * cost[1]) << cost[0] << " vs " << cost[1];
}
