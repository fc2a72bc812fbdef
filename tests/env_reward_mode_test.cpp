// env.reward_mode for every particle task: sparse pays only on reaching (each
// task's own event, by hand), delayed pays the episode's summed dense reward at
// its last step (env::EpisodeStepper) and 0 before; dense is the default.
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "env/cooperative_navigation.hpp"
#include "env/episodes.hpp"
#include "env/multi_goal.hpp"
#include "env/predator_prey.hpp"

using namespace depaint::env;

namespace {

TaskConfig with_mode(TaskConfig c, const std::string& mode) {
  c.set("reward_mode", mode);
  return c;
}

}  // namespace

TEST(EnvRewardMode, DenseIsTheDefaultAndBadValuesNameTheKey) {
  for (const std::string name : {"cooperative_navigation", "predator_prey", "multi_goal"}) {
    EXPECT_EQ(make_task(TaskConfig{name, {}}, 1, 0, 0)->reward_mode(), RewardMode::kDense) << name;
    EXPECT_EQ(make_task(with_mode(TaskConfig{name, {}}, "sparse"), 1, 0, 0)->reward_mode(), RewardMode::kSparse);
    EXPECT_EQ(make_task(with_mode(TaskConfig{name, {}}, "delayed"), 1, 0, 0)->reward_mode(), RewardMode::kDelayed);
    try {
      make_task(with_mode(TaskConfig{name, {}}, "often"), 1, 0, 0);
      ADD_FAILURE() << name << ": no error";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("env.reward_mode = \"often\" is not one of dense | sparse | delayed"),
                std::string::npos)
          << e.what();
    }
  }
}

TEST(EnvRewardMode, SparseCooperativeNavigationPaysOnlyOnTheLandmark) {
  CooperativeNavigation task(with_mode(TaskConfig{}.set("agents", 2), "sparse"), 1, 0, 0);
  task.set_agent(0, 0, 0.0, 0.0);
  task.set_landmark(0, 0, 0.1, 0.0);  // 0.1 < 0.15: on it
  task.set_agent(0, 1, 0.2, 0.0);     // colliding with agent 0 (0.2 < 0.3): no penalty when sparse
  task.set_landmark(0, 1, 0.9, 0.9);
  StepOutput out;
  task.measure(out);
  EXPECT_EQ(out.reward[0], 1.0);
  EXPECT_EQ(out.reward[1], 0.0);
  EXPECT_EQ(out.agent_done[0], 1);  // the rest of the measures are the dense task's
  EXPECT_NEAR(out.utility[0], 0.2, 1e-15);
}

TEST(EnvRewardMode, SparsePredatorPreyPaysOnlyCaptures) {
  TaskConfig c{"predator_prey", {}};
  c.set("predators", 2).set("prey", 1).set("pursuit_shaping", 0.5);
  PredatorPrey task(with_mode(c, "sparse"), 1, 0, 0);
  task.set_body(0, 0, 0.0, 0.0);
  task.set_body(0, 1, 0.8, 0.8);
  task.set_body(0, 2, 0.1, 0.0);  // captured by predator 0 (0.1 < 0.125)
  StepOutput out;
  task.measure(out);
  EXPECT_EQ(out.reward[0], 1.0);
  EXPECT_EQ(out.reward[1], 0.0);  // no pursuit term when sparse
  EXPECT_EQ(out.reward[2], -1.0);
  EXPECT_EQ(out.figures[0], 1.0);
}

TEST(EnvRewardMode, SparseMultiGoalPaysOnlyTheBonus) {
  TaskConfig c{"multi_goal", {}};
  c.set("agents", 2).set("hazards", 0).set("goal_bonus", 2.5);
  MultiGoal task(with_mode(c, "sparse"), 1, 0, 0);
  task.set_entity(0, 0, 0.0, 0.0);
  task.set_entity(0, task.goal_entity(0), 0.1, 0.0);
  task.set_entity(0, 1, 0.5, 0.5);
  task.set_entity(0, task.goal_entity(1), -0.5, -0.5);
  task.remember_goal_distances(0);
  task.set_entity(0, 1, 0.0, 0.4);  // progress, which sparse does not pay
  StepOutput out;
  task.measure(out);
  EXPECT_EQ(out.reward[0], 2.5);
  EXPECT_EQ(out.reward[1], 0.0);
}

// Delayed: the same episodes as dense (same seed), rewards 0 but at each copy's
// last step, which holds the dense rewards summed in step order.
TEST(EnvRewardMode, DelayedPaysTheEpisodeSumAtItsLastStep) {
  for (const std::string name : {"cooperative_navigation", "predator_prey", "multi_goal"}) {
    const int envs = 8, horizon = 15;
    auto dense = make_task(TaskConfig{name, {}}, envs, 4, 1);
    auto delayed = make_task(with_mode(TaskConfig{name, {}}, "delayed"), envs, 4, 1);
    const int n = dense->num_agents();
    EpisodeStepper ed(envs, horizon), el(envs, horizon);
    StepOutput od, ol;
    std::vector<double> sum(static_cast<std::size_t>(envs) * n, 0.0);
    std::mt19937_64 rng(3);
    std::vector<int> acts(static_cast<std::size_t>(envs) * n);
    for (int round = 0; round < 2; ++round) {  // two episodes: the held sums restart
      dense->reset();
      delayed->reset();
      ed.start();
      el.start();
      std::fill(sum.begin(), sum.end(), 0.0);
      while (!ed.over()) {
        for (auto& a : acts) a = static_cast<int>(rng() % 5);
        ed.step(*dense, acts.data(), od);
        el.step(*delayed, acts.data(), ol);
        ASSERT_EQ(od.utility, ol.utility) << name;  // only the reward is held back
        for (int b = 0; b < envs; ++b) {
          if (!ed.alive()[b]) continue;
          const bool last = ed.terminated()[b] || ed.truncated()[b];
          for (int i = 0; i < n; ++i) {
            const std::size_t k = static_cast<std::size_t>(b) * n + i;
            sum[k] += od.reward[k];
            EXPECT_EQ(ol.reward[k], last ? sum[k] : 0.0) << name << " copy " << b << " step " << ed.t();
          }
        }
      }
    }
  }
}
