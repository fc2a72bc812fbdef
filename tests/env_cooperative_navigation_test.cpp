// Cooperative navigation: hand-built states, reset rules, determinism, robustness.
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "support/count_allocations.hpp"

#include "env/cooperative_navigation.hpp"
#include "env/registry.hpp"
#include "env/task.hpp"
#include "util/random.hpp"

using namespace depaint::env;

namespace {

TaskConfig config_with(int n) {
  TaskConfig c;
  c.set("agents", n);
  return c;
}

// Fixed action sequence from a seeded generator (portable mapping: top bits mod 5).
std::vector<int> random_actions(std::mt19937_64& rng, std::size_t count) {
  std::vector<int> a(count);
  for (auto& x : a) x = static_cast<int>((rng() >> 32) % kParticleActions);
  return a;
}

bool same_bits(const Eigen::MatrixXf& a, const Eigen::MatrixXf& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() && std::memcmp(a.data(), b.data(), sizeof(float) * a.size()) == 0;
}

}  // namespace

TEST(EnvCoopNav, ShapesNamesAndConstraints) {
  TaskConfig c = config_with(5);
  c.set("average_threshold", 7.5);
  c.set("peak_threshold", 0.1);
  CooperativeNavigation task(c, 3, 1, 2);
  EXPECT_EQ(task.name(), "cooperative_navigation");
  EXPECT_EQ(task.num_agents(), 5);
  EXPECT_EQ(task.num_envs(), 3);
  EXPECT_EQ(task.state_dim(), 20);  // the paper's input size for n = 5
  for (int i = 0; i < 5; ++i) {
    EXPECT_TRUE(task.constraint(i).has_average);
    EXPECT_EQ(task.constraint(i).average_threshold, 7.5);
    EXPECT_EQ(task.constraint(i).peak_threshold, 0.1);
    EXPECT_EQ(task.agent_type(i), "agent");
  }
  EXPECT_EQ(task.world_model().num_entities, 10);
  EXPECT_EQ(task.world_model().size[0], 0.15);
  EXPECT_FALSE(task.world_model().collide[5]);  // landmarks do not collide
  EXPECT_FALSE(task.world_model().movable[5]);
}

TEST(EnvCoopNav, LoneAgentHasNoAverageConstraint) {
  CooperativeNavigation task(config_with(1), 1, 0, 0);
  EXPECT_FALSE(task.constraint(0).has_average);
  EXPECT_EQ(task.constraint(0).average_threshold, 0.0);
  StepOutput out;
  task.measure(out);
  EXPECT_EQ(out.utility[0], 0.0);
}

TEST(EnvCoopNav, FactoryNamesAndErrors) {
  auto task = make_task(config_with(3), 4, 9, 0);
  EXPECT_EQ(task->name(), "cooperative_navigation");
  EXPECT_EQ(task->state_dim(), 12);
  TaskConfig pp;
  pp.name = "predator_prey";  // tested in env_predator_prey_test.cpp
  EXPECT_EQ(make_task(pp, 1, 0, 0)->name(), "predator_prey");
  TaskConfig bad;
  bad.name = "simple_tag";
  try {
    make_task(bad, 1, 0, 0);
    FAIL() << "unknown task accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("simple_tag"), std::string::npos);
  }
  EXPECT_THROW(make_task(config_with(0), 1, 0, 0), std::invalid_argument);
  EXPECT_THROW(make_task(config_with(3), 0, 0, 0), std::invalid_argument);
}

// task_shape gives what a built task says, without building one; view() describes the bodies.
TEST(EnvTasks, ShapeWithoutAWorldMatchesTheBuiltTaskAndViewDescribesIt) {
  std::vector<TaskConfig> configs = {config_with(4), TaskConfig{"predator_prey", {}}.set("predators", 2).set("prey", 3),
                                     TaskConfig{"predator_prey", {}}.set("predators", 2).set("scripted_prey", true)};
  configs[2].set("scripted_prey_inset", 0.25);
  for (const auto& c : configs) {
    const TaskShape shape = task_shape(c);
    const auto task = make_task(c, 2, 1, 0);
    EXPECT_EQ(shape.num_agents, task->num_agents()) << c.name;
    EXPECT_EQ(shape.state_dim, task->state_dim()) << c.name;
    EXPECT_EQ(shape.step_figures, task->step_figures()) << c.name;
    ASSERT_EQ(shape.agent_types.size(), static_cast<std::size_t>(task->num_agents()));
    for (int i = 0; i < task->num_agents(); ++i) EXPECT_EQ(shape.agent_types[i], task->agent_type(i));
    const TaskView view = task->view();
    WorldSnapshot snap;
    task->snapshot(1, snap);
    EXPECT_EQ(snap.pos.size(), view.bodies.size());
    EXPECT_EQ(snap.landmarks.size(), view.landmark_sizes.size());
    for (std::size_t e = 0; e < view.bodies.size(); ++e)
      EXPECT_EQ(view.bodies[e].learner, static_cast<int>(e) < task->num_agents());
    EXPECT_EQ(view.physics.dt, 0.1);
  }
  const TaskView cn = make_task(configs[0], 1, 0, 0)->view();
  EXPECT_EQ(cn.landmark_sizes.size(), 4u);
  EXPECT_EQ(cn.goal_radius, CooperativeNavigation::kGoalRadius);
  EXPECT_EQ(make_task(configs[1], 1, 0, 0)->view().bodies[4].type, "prey");
  EXPECT_EQ(make_task(configs[2], 1, 0, 0)->view().prey_wall, 0.75);
  EXPECT_EQ(make_task(configs[1], 1, 0, 0)->view().prey_wall, 0.0);
  // Bad options name the key, whether the task is built or only sized.
  EXPECT_THROW(task_shape(config_with(1)), std::invalid_argument);
  EXPECT_THROW(task_shape(TaskConfig{"predator_prey", {}}.set("agents", 3)), std::invalid_argument);
  EXPECT_THROW(task_shape(TaskConfig{"predator_prey", {}}.set("scripted_prey_inset", 0.5)), std::invalid_argument);
}

TEST(EnvCoopNav, ObservationLayout) {
  CooperativeNavigation task(config_with(2), 2, 0, 0);
  task.set_agent(1, 0, 0.5, -0.25);
  task.set_landmark(1, 0, -0.5, 0.75);
  task.set_agent(1, 1, 0.125, 0.0);
  task.set_landmark(1, 1, 0.125, 1.0);
  Eigen::MatrixXf s(8, 2);
  task.observe(s);
  const float expect[8] = {0.5f, -0.25f, -1.0f, 1.0f, 0.125f, 0.0f, 0.0f, 1.0f};
  for (int r = 0; r < 8; ++r) EXPECT_EQ(s(r, 1), expect[r]) << "row " << r;
  // Column 0 is copy 0's own state: [p_0, l_0 - p_0, ...].
  const auto p0 = task.agent_position(0, 0);
  const auto l0 = task.landmark_position(0, 0);
  EXPECT_EQ(s(0, 0), static_cast<float>(p0[0]));
  EXPECT_EQ(s(3, 0), static_cast<float>(l0[1] - p0[1]));
  Eigen::MatrixXf wrong(7, 2);
  EXPECT_THROW(task.observe(wrong), std::invalid_argument);
  // A block of a larger matrix (how rollouts call it).
  Eigen::MatrixXf big = Eigen::MatrixXf::Zero(8, 6);
  task.observe(big.middleCols(2, 2));
  EXPECT_EQ(big(0, 3), 0.5f);
  EXPECT_EQ(big(0, 5), 0.0f);
}

// observe_velocity: each agent's 4 floats of the spec's state, then its velocity; the world, the
// rewards and the margins are the same bits as without it, the shape and the controller follow the stride.
TEST(EnvCoopNav, ObserveVelocityAddsEachAgentsVelocity) {
  TaskConfig with = config_with(3);
  with.set("observe_velocity", true);
  EXPECT_EQ(task_shape(with).state_dim, 18);
  EXPECT_EQ(task_shape(with).local_observation[2].offset, 12);
  EXPECT_EQ(task_shape(with).local_observation[2].size, 6);
  CooperativeNavigation plain(config_with(3), 4, 9, 0), seen(with, 4, 9, 0);
  ASSERT_EQ(seen.state_dim(), 18);
  std::mt19937_64 rng(5);
  StepOutput out_plain, out_seen;
  Eigen::MatrixXf s4(12, 4), s6(18, 4);
  double moving = 0;
  for (int t = 0; t < 15; ++t) {
    const std::vector<int> a = random_actions(rng, 4 * 3);
    plain.step(a.data(), out_plain);
    seen.step(a.data(), out_seen);
    EXPECT_EQ(out_plain.reward, out_seen.reward) << "step " << t;
    EXPECT_EQ(out_plain.peak_margin, out_seen.peak_margin) << "step " << t;
    plain.observe(s4);
    seen.observe(s6);
    for (int b = 0; b < 4; ++b)
      for (int i = 0; i < 3; ++i) {
        for (int r = 0; r < 4; ++r) ASSERT_EQ(s6(6 * i + r, b), s4(4 * i + r, b)) << "copy " << b << " agent " << i;
        const auto v = seen.agent_velocity(b, i);
        EXPECT_EQ(s6(6 * i + 4, b), static_cast<float>(v[0]));
        EXPECT_EQ(s6(6 * i + 5, b), static_cast<float>(v[1]));
        moving += std::abs(v[0]) + std::abs(v[1]);
      }
  }
  EXPECT_GT(moving, 0.0);  // the velocity rows were not all zeros
  // The landmark controller reads positions at the new stride: the same actions as on the plain state.
  const TaskSpec spec = cooperative_navigation_spec();
  ASSERT_EQ(spec.controllers.front().name, "landmark");
  const auto c4 = spec.controllers.front().make(spec.complete(config_with(3).options));
  const auto c6 = spec.controllers.front().make(spec.complete(with.options));
  std::vector<int> a4(12), a6(12);
  c4->choose(s4, a4);
  c6->choose(s6, a6);
  EXPECT_EQ(a4, a6);
}

// observe_nearest_agent: after the spec's 4 floats (and the velocity), p_j - p_i of agent i's
// nearest other agent; the world and the measures are the same bits as without it.
TEST(EnvCoopNav, ObserveNearestAgentAddsTheOffsetToTheNearestOtherAgent) {
  TaskConfig both = config_with(3), nearest_only = config_with(3);
  both.set("observe_velocity", true).set("observe_nearest_agent", true);
  nearest_only.set("observe_nearest_agent", true);
  EXPECT_EQ(task_shape(both).state_dim, 24);
  EXPECT_EQ(task_shape(both).local_observation[2].offset, 16);
  EXPECT_EQ(task_shape(both).local_observation[2].size, 8);
  EXPECT_EQ(task_shape(nearest_only).state_dim, 18);
  CooperativeNavigation task(both, 1, 0, 0), plain(config_with(3), 1, 0, 0), near(nearest_only, 1, 0, 0);
  for (CooperativeNavigation* t : {&task, &plain, &near}) {
    t->set_agent(0, 0, 0.0, 0.0, 0.25, -0.5);
    t->set_agent(0, 1, 0.3, 0.4);   // 0.5 from agent 0
    t->set_agent(0, 2, -0.6, 0.0);  // 0.6 from agent 0, 0.9849 from agent 1
  }
  Eigen::MatrixXf s(24, 1), s4(12, 1), s6(18, 1);
  task.observe(s);
  plain.observe(s4);
  near.observe(s6);
  const float expected[3][2] = {{0.3f, 0.4f}, {-0.3f, -0.4f}, {0.6f, 0.0f}};
  for (int i = 0; i < 3; ++i) {
    for (int r = 0; r < 4; ++r) EXPECT_EQ(s(8 * i + r, 0), s4(4 * i + r, 0)) << "agent " << i;
    const auto v = task.agent_velocity(0, i);
    EXPECT_EQ(s(8 * i + 4, 0), static_cast<float>(v[0]));
    EXPECT_EQ(s(8 * i + 5, 0), static_cast<float>(v[1]));
    for (int r = 0; r < 2; ++r) {
      EXPECT_FLOAT_EQ(s(8 * i + 6 + r, 0), expected[i][r]) << "agent " << i;
      EXPECT_EQ(s6(6 * i + 4 + r, 0), s(8 * i + 6 + r, 0)) << "agent " << i;  // right after the spec's 4
    }
  }
  std::mt19937_64 rng(3);
  StepOutput a, b;
  for (int t = 0; t < 10; ++t) {
    const std::vector<int> act = random_actions(rng, 3);
    task.step(act.data(), a);
    plain.step(act.data(), b);
    EXPECT_EQ(a.reward, b.reward) << "step " << t;
    EXPECT_EQ(a.utility, b.utility) << "step " << t;
    EXPECT_EQ(a.peak_margin, b.peak_margin) << "step " << t;
  }
}

TEST(EnvCoopNav, RewardUtilityMarginDoneOnHandBuiltState) {
  CooperativeNavigation task(config_with(3), 1, 0, 0);
  task.set_agent(0, 0, 0.0, 0.0);
  task.set_agent(0, 1, 0.2, 0.0);  // collides with agent 0 (0.2 < 0.3)
  task.set_agent(0, 2, 0.9, 0.5);
  task.set_landmark(0, 0, 0.1, 0.0);   // 0.1 away: done
  task.set_landmark(0, 1, 0.2, 0.5);   // 0.5 away
  task.set_landmark(0, 2, 0.9, -0.5);  // 1.0 away
  StepOutput out;
  task.measure(out);
  ASSERT_EQ(out.reward.size(), 3u);
  // One collision, counted once for each of its two agents, never against oneself.
  EXPECT_NEAR(out.reward[0], -0.1 - 1.0, 1e-12);
  EXPECT_NEAR(out.reward[1], -0.5 - 1.0, 1e-12);
  EXPECT_NEAR(out.reward[2], -1.0, 1e-12);
  EXPECT_NEAR(out.utility[0], 0.2, 1e-12);
  EXPECT_NEAR(out.utility[1], 0.2, 1e-12);
  EXPECT_NEAR(out.utility[2], std::sqrt(0.7 * 0.7 + 0.5 * 0.5), 1e-12);  // closer to agent 1
  EXPECT_NEAR(out.peak_margin[0], 1.0, 1e-12);
  EXPECT_NEAR(out.peak_margin[1], 0.8, 1e-12);
  EXPECT_NEAR(out.peak_margin[2], 0.1, 1e-12);
  EXPECT_EQ(out.agent_done[0], 1);
  EXPECT_EQ(out.agent_done[1], 0);
  EXPECT_EQ(out.agent_done[2], 0);
  EXPECT_EQ(out.episode_done[0], 0);
  EXPECT_TRUE(out.figures.empty());  // cooperative navigation has no step figures

  // Three agents piled together: each collides with the two others.
  task.set_agent(0, 0, 0.0, 0.0);
  task.set_agent(0, 1, 0.1, 0.0);
  task.set_agent(0, 2, 0.0, 0.1);
  task.set_landmark(0, 0, 0.0, 0.0);
  task.set_landmark(0, 1, 0.1, 0.0);
  task.set_landmark(0, 2, 0.0, 0.1);
  task.measure(out);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(out.reward[i], -2.0, 1e-12) << "agent " << i;
    EXPECT_EQ(out.agent_done[i], 1);
  }
  EXPECT_EQ(out.episode_done[0], 1);
  EXPECT_NEAR(out.utility[0], 0.1, 1e-12);

  // Outside the box: negative margin, from the larger coordinate.
  task.set_agent(0, 2, -0.3, -1.25);
  task.measure(out);
  EXPECT_NEAR(out.peak_margin[2], -0.25, 1e-12);
  EXPECT_EQ(out.agent_done[2], 0);
  EXPECT_EQ(out.episode_done[0], 0);
}

TEST(EnvCoopNav, BoxComesFromConfig) {
  TaskConfig c = config_with(2);
  c.set("box", 2.0);
  CooperativeNavigation task(c, 1, 0, 0);
  task.set_agent(0, 0, 1.5, -0.5);
  task.set_agent(0, 1, -1.0, 1.0);
  StepOutput out;
  task.measure(out);
  EXPECT_NEAR(out.peak_margin[0], 0.5, 1e-12);
  EXPECT_NEAR(out.peak_margin[1], 1.0, 1e-12);
}

TEST(EnvCoopNav, StepMeasuresTheStateAfterMoving) {
  CooperativeNavigation task(config_with(2), 1, 0, 0);
  task.set_agent(0, 0, 0.9, 0.0);
  task.set_agent(0, 1, -0.9, 0.0);
  task.set_landmark(0, 0, 0.5, 0.0);
  task.set_landmark(0, 1, -0.5, 0.0);
  const int actions[] = {1, 4};  // agent 0 pushes +x: v 0.5, moves 0.05
  StepOutput out;
  task.step(actions, out);
  EXPECT_NEAR(task.agent_position(0, 0)[0], 0.95, 1e-12);
  EXPECT_NEAR(task.agent_velocity(0, 0)[0], 0.5, 1e-12);
  EXPECT_NEAR(out.peak_margin[0], 0.05, 1e-12);
  EXPECT_NEAR(out.reward[0], -0.45, 1e-12);
  EXPECT_NEAR(out.reward[1], -0.4, 1e-12);
  EXPECT_NEAR(out.utility[0], 1.85, 1e-12);
  EXPECT_EQ(task.landmark_position(0, 0)[0], 0.5);  // landmarks are static
  // Walking into the goal: |0.95 - 0.5| shrinks below 0.15 after moving -x.
  task.set_agent(0, 0, 0.62, 0.0);
  const int left[] = {0, 4};
  task.step(left, out);  // p = 0.57, 0.07 from goal
  EXPECT_EQ(out.agent_done[0], 1);
  EXPECT_EQ(out.agent_done[1], 0);
}

TEST(EnvCoopNav, ResetDrawsValidStarts) {
  CooperativeNavigation task(config_with(5), 200, 42, 3);
  for (int round = 0; round < 5; ++round) {
    for (int b = 0; b < task.num_envs(); ++b) {
      for (int i = 0; i < 5; ++i) {
        const auto p = task.agent_position(b, i);
        const auto l = task.landmark_position(b, i);
        const auto v = task.agent_velocity(b, i);
        EXPECT_GE(std::hypot(l[0] - p[0], l[1] - p[1]), 0.25);
        for (double x : {p[0], p[1], l[0], l[1]}) {
          EXPECT_GE(x, -1.0);
          EXPECT_LT(x, 1.0);
        }
        EXPECT_EQ(v[0], 0.0);
        EXPECT_EQ(v[1], 0.0);
      }
    }
    task.reset();
  }
}

TEST(EnvCoopNav, ResetSpreadsOverTheSquare) {
  // Mean near 0 and variance near 1/3 of the uniform [-1, 1]: guards the int -> double mapping.
  CooperativeNavigation task(config_with(3), 2000, 5, 0);
  double sum = 0, sq = 0;
  int count = 0;
  for (int b = 0; b < task.num_envs(); ++b)
    for (int i = 0; i < 3; ++i)
      for (double x : task.agent_position(b, i)) {
        sum += x;
        sq += x * x;
        ++count;
      }
  EXPECT_NEAR(sum / count, 0.0, 0.03);
  EXPECT_NEAR(sq / count, 1.0 / 3.0, 0.02);
}

TEST(EnvCoopNav, SameSeedSameTrajectoryBitForBit) {
  const int n = 4, envs = 6;
  auto a = make_task(config_with(n), envs, 1234, 7);
  auto b = make_task(config_with(n), envs, 1234, 7);
  Eigen::MatrixXf sa(4 * n, envs), sb(4 * n, envs);
  StepOutput oa, ob;
  std::mt19937_64 act_rng(99);
  for (int t = 0; t < 60; ++t) {
    if (t % 20 == 0) {
      a->reset();
      b->reset();
    }
    a->observe(sa);
    b->observe(sb);
    ASSERT_TRUE(same_bits(sa, sb)) << "step " << t;
    const auto actions = random_actions(act_rng, static_cast<std::size_t>(envs) * n);
    a->step(actions.data(), oa);
    b->step(actions.data(), ob);
    ASSERT_EQ(oa.reward, ob.reward);
    ASSERT_EQ(oa.utility, ob.utility);
    ASSERT_EQ(oa.peak_margin, ob.peak_margin);
    ASSERT_EQ(oa.agent_done, ob.agent_done);
    ASSERT_EQ(oa.episode_done, ob.episode_done);
  }
}

TEST(EnvCoopNav, DifferentSeedsStreamsAndCopiesDiffer) {
  const int n = 3;
  Eigen::MatrixXf base(12, 4), other(12, 4);
  make_task(config_with(n), 4, 1, 0)->observe(base);
  make_task(config_with(n), 4, 1, 1)->observe(other);
  EXPECT_FALSE(same_bits(base, other)) << "streams must differ";
  make_task(config_with(n), 4, 2, 0)->observe(other);
  EXPECT_FALSE(same_bits(base, other)) << "seeds must differ";
  for (int b = 1; b < 4; ++b) EXPECT_NE(base.col(0), base.col(b)) << "copy " << b;
  // Consecutive resets draw new episodes.
  auto t = make_task(config_with(n), 4, 1, 0);
  t->reset();
  t->observe(other);
  EXPECT_FALSE(same_bits(base, other));
}

TEST(EnvCoopNav, CopyStreamDoesNotDependOnBatchSize) {
  // Copy b is seeded by (seed, stream, b) alone, so B = 2 and B = 5 agree on copies 0 and 1.
  Eigen::MatrixXf small(12, 2), large(12, 5);
  make_task(config_with(3), 2, 77, 4)->observe(small);
  make_task(config_with(3), 5, 77, 4)->observe(large);
  EXPECT_TRUE(same_bits(small, Eigen::MatrixXf(large.leftCols(2))));
}

TEST(EnvCoopNav, GeneratorSnapshotReplaysReset) {
  CooperativeNavigation task(config_with(3), 2, 11, 0);
  const std::mt19937_64 saved = task.generator(1);
  task.reset_env(1);
  const auto first = task.landmark_position(1, 2);
  task.generator(1) = saved;
  task.reset_env(1);
  EXPECT_EQ(task.landmark_position(1, 2), first);
}

TEST(EnvCoopNav, PortableUniformMapping) {
  // The 53-bit mapping, and the standard-fixed generator it relies on.
  std::mt19937_64 rng(0);
  const std::uint64_t first = std::mt19937_64(0)();
  const double u = depaint::util::uniform01(rng);
  EXPECT_EQ(u, static_cast<double>(first >> 11) / 9007199254740992.0);
  EXPECT_GE(u, 0.0);
  EXPECT_LT(u, 1.0);
  // The standard fixes mt19937_64's 10000th output for the default seed.
  std::mt19937_64 def;
  def.discard(9999);
  EXPECT_EQ(def(), 9981545732273789042ULL);
  EXPECT_NE(depaint::util::mix_seed(1, 0, 0), depaint::util::mix_seed(0, 1, 0));
  EXPECT_NE(depaint::util::mix_seed(0, 1, 0), depaint::util::mix_seed(0, 0, 1));
}

TEST(EnvCoopNav, LongRandomRolloutsStayFinite) {
  const int n = 5, envs = 64;
  auto task = make_task(config_with(n), envs, 3, 1);
  Eigen::MatrixXf s(4 * n, envs);
  StepOutput out;
  std::mt19937_64 act_rng(5);
  for (int t = 0; t < 3000; ++t) {
    if (t % 100 == 0) task->reset();
    // Every so often everybody pushes the same way, piling agents into contact.
    std::vector<int> actions = random_actions(act_rng, static_cast<std::size_t>(envs) * n);
    if ((t / 10) % 3 == 0)
      for (std::size_t k = 0; k < actions.size(); ++k) actions[k] = static_cast<int>((k % n) % 2);
    task->step(actions.data(), out);
    task->observe(s);
    ASSERT_TRUE(s.allFinite()) << "step " << t;
    for (std::size_t k = 0; k < out.reward.size(); ++k) {
      ASSERT_TRUE(std::isfinite(out.reward[k]));
      ASSERT_TRUE(std::isfinite(out.utility[k]));
      ASSERT_TRUE(std::isfinite(out.peak_margin[k]));
      ASSERT_GE(out.utility[k], 0.0);
    }
  }
}

TEST(EnvCoopNav, StepOutputResize) {
  StepOutput out;
  out.resize(4, 3);
  EXPECT_EQ(out.reward.size(), 12u);
  EXPECT_EQ(out.utility.size(), 12u);
  EXPECT_EQ(out.peak_margin.size(), 12u);
  EXPECT_EQ(out.agent_done.size(), 12u);
  EXPECT_EQ(out.episode_done.size(), 4u);
  EXPECT_TRUE(out.figures.empty());
}

TEST(EnvCoopNav, StepAndObserveDoNotAllocate) {
  const int n = 5, envs = 8;
  auto task = make_task(config_with(n), envs, 1, 0);
  Eigen::MatrixXf s(4 * n, envs);
  StepOutput out;
  std::mt19937_64 act_rng(1);
  const auto actions = random_actions(act_rng, static_cast<std::size_t>(envs) * n);
  const long long start = g_allocations.load();
  task->step(actions.data(), out);  // first call sizes `out`: proves the counter counts
  const long long before = g_allocations.load();
  EXPECT_GT(before - start, 0);
  for (int t = 0; t < 100; ++t) {
    task->step(actions.data(), out);
    task->observe(s);
  }
  const long long after = g_allocations.load();
  EXPECT_EQ(after - before, 0);
  EXPECT_TRUE(s.allFinite());
}
