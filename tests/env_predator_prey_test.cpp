// Predator-prey: bodies, physics per type, rewards / utilities / margins on
// hand-built states, the lone-type constraint, scripted prey, captures, determinism.
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "env/particle_world.hpp"
#include "env/predator_prey.hpp"
#include "env/task.hpp"

using namespace depaint::env;

namespace {

TaskConfig pp_config(int predators, int prey, bool scripted = false) {
  TaskConfig c;
  c.name = "predator_prey";
  c.set("predators", predators);
  c.set("prey", prey);
  c.set("scripted_prey", scripted);
  return c;
}

// Park every body far apart (no contact force worth speaking of) so a test can place a few.
void spread_out(PredatorPrey& task, int b) {
  const int ne = task.num_predators() + task.num_prey();
  for (int e = 0; e < ne; ++e) task.set_body(b, e, -0.9 + 0.45 * (e % 5), -0.9 + 0.6 * (e / 5));
}

double speed(const std::array<double, 2>& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1]); }

}  // namespace

TEST(EnvPredatorPrey, ShapesTypesAndBodies) {
  PredatorPrey full(pp_config(3, 2), 4, 1, 0);
  EXPECT_EQ(full.name(), "predator_prey");
  EXPECT_EQ(full.num_agents(), 5);
  EXPECT_EQ(full.num_envs(), 4);
  EXPECT_EQ(full.state_dim(), 20);
  // One step figure, the captures, logged as capture_rate.
  ASSERT_EQ(full.step_figures().size(), 1u);
  EXPECT_EQ(full.step_figures()[0].name, "capture_count");
  EXPECT_EQ(full.step_figures()[0].column, "capture_rate");
  for (int i = 0; i < 3; ++i) EXPECT_EQ(full.agent_type(i), "predator");
  for (int i = 3; i < 5; ++i) EXPECT_EQ(full.agent_type(i), "prey");
  EXPECT_THROW(full.agent_type(5), std::out_of_range);
  for (int i = 0; i < 5; ++i) {
    EXPECT_TRUE(full.constraint(i).has_average) << i;
    EXPECT_EQ(full.constraint(i).average_threshold, 10.0) << i;
    EXPECT_EQ(full.constraint(i).peak_threshold, 0.0) << i;
  }
  const WorldModel& m = full.world_model();
  ASSERT_EQ(m.num_entities, 5);
  for (int e = 0; e < 5; ++e) {
    const bool pred = e < 3;
    EXPECT_EQ(m.size[e], pred ? 0.075 : 0.05) << e;
    EXPECT_EQ(m.sensitivity[e], pred ? 3.0 : 4.0) << e;
    EXPECT_EQ(m.max_speed[e], pred ? 1.0 : 1.3) << e;
    EXPECT_EQ(m.mass[e], 1.0) << e;
    EXPECT_TRUE(m.movable[e] && m.collide[e]) << e;
  }

  // Scripted prey: the learners are the predators, the state still shows the prey.
  PredatorPrey scripted(pp_config(3, 2, true), 2, 1, 0);
  EXPECT_EQ(scripted.num_agents(), 3);
  EXPECT_EQ(scripted.state_dim(), 20);
  EXPECT_EQ(scripted.agent_type(2), "predator");
  EXPECT_THROW(scripted.agent_type(3), std::out_of_range);
  EXPECT_THROW(scripted.constraint(3), std::out_of_range);
}

TEST(EnvPredatorPrey, FactoryAndErrors) {
  auto task = make_task(pp_config(2, 1), 3, 5, 1);
  EXPECT_EQ(task->name(), "predator_prey");
  EXPECT_EQ(task->num_agents(), 3);
  EXPECT_NE(dynamic_cast<PredatorPrey*>(task.get()), nullptr);
  EXPECT_EQ(make_task(pp_config(1, 1, true), 1, 0, 0)->num_agents(), 1);
  try {
    make_task(pp_config(0, 1), 1, 0, 0);
    FAIL() << "no predators accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("env.predators"), std::string::npos) << e.what();
  }
  try {
    make_task(pp_config(2, 0), 1, 0, 0);
    FAIL() << "no prey accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("env.prey"), std::string::npos) << e.what();
  }
  EXPECT_THROW(make_task(pp_config(1, 1), 0, 0, 0), std::invalid_argument);
}

TEST(EnvPredatorPrey, ResetIsUniformInTheSquareAtRest) {
  PredatorPrey task(pp_config(3, 2), 64, 3, 0);
  double min_x = 1, max_x = -1;
  for (int b = 0; b < 64; ++b)
    for (int e = 0; e < 5; ++e) {
      const auto p = task.body_position(b, e);
      const auto v = task.body_velocity(b, e);
      EXPECT_GE(p[0], -1.0);
      EXPECT_LT(p[0], 1.0);
      EXPECT_GE(p[1], -1.0);
      EXPECT_LT(p[1], 1.0);
      EXPECT_EQ(v[0], 0.0);
      EXPECT_EQ(v[1], 0.0);
      min_x = std::min(min_x, p[0]);
      max_x = std::max(max_x, p[0]);
    }
  // 320 draws: the spread covers most of the square (fails only for a broken generator).
  EXPECT_LT(min_x, -0.9);
  EXPECT_GT(max_x, 0.9);
}

TEST(EnvPredatorPrey, ObservationIsPositionAndVelocityOfEveryBody) {
  PredatorPrey task(pp_config(1, 2, true), 2, 0, 0);
  task.set_body(1, 0, 0.5, -0.25, 0.125, 0.0);
  task.set_body(1, 1, -0.5, 0.75, 0.0, -1.0);
  task.set_body(1, 2, 0.25, 0.5, 1.25, 0.5);
  Eigen::MatrixXf s(12, 2);
  task.observe(s);
  const float expect[12] = {0.5f, -0.25f, 0.125f, 0.0f, -0.5f, 0.75f, 0.0f, -1.0f, 0.25f, 0.5f, 1.25f, 0.5f};
  for (int r = 0; r < 12; ++r) EXPECT_EQ(s(r, 1), expect[r]) << "row " << r;
  Eigen::MatrixXf wrong(8, 2);
  EXPECT_THROW(task.observe(wrong), std::invalid_argument);
}

TEST(EnvPredatorPrey, SpeedIsClampedPerType) {
  PredatorPrey task(pp_config(1, 1), 1, 0, 0);
  // Both already too fast, both pushed further along +x: each stops at its own max_speed.
  task.set_body(0, 0, -0.8, 0.0, 2.0, 0.0);
  task.set_body(0, 1, 0.8, 0.0, 0.0, 3.0);
  const int push[] = {1, 3};
  StepOutput out;
  task.step(push, out);
  EXPECT_NEAR(speed(task.body_velocity(0, 0)), 1.0, 1e-12);
  EXPECT_NEAR(speed(task.body_velocity(0, 1)), 1.3, 1e-12);
  // From rest under full force the terminal speeds are the limits too (1.2 > 1.0, 1.6 > 1.3 unclamped).
  PredatorPrey fresh(pp_config(1, 1), 1, 0, 0);
  fresh.set_body(0, 0, -5.0, 0.0);
  fresh.set_body(0, 1, 5.0, 0.0);
  const int apart[] = {0, 1};
  for (int h = 0; h < 40; ++h) fresh.step(apart, out);
  EXPECT_NEAR(speed(fresh.body_velocity(0, 0)), 1.0, 1e-12);
  EXPECT_NEAR(speed(fresh.body_velocity(0, 1)), 1.3, 1e-12);
  // One step from rest: v = accel * dt, the type's own force scale.
  PredatorPrey once(pp_config(1, 1), 1, 0, 0);
  once.set_body(0, 0, -0.5, 0.0);
  once.set_body(0, 1, 0.5, 0.0);
  once.step(apart, out);
  EXPECT_NEAR(once.body_velocity(0, 0)[0], -0.3, 1e-12);
  EXPECT_NEAR(once.body_velocity(0, 1)[0], 0.4, 1e-12);
}

TEST(EnvPredatorPrey, InterTypeContactIsEqualAndOppositePerFormula) {
  PredatorPrey task(pp_config(1, 1), 1, 0, 0);
  // dist 0.1, dist_min = 0.075 + 0.05 = 0.125: penetration = k softplus(25), force along (-0.6, -0.8) on the predator.
  task.set_body(0, 0, 0.0, 0.0);
  task.set_body(0, 1, 0.06, 0.08);
  const double pen = 1e-3 * std::log1p(std::exp(25.0));
  const double f = 100.0 * pen;  // mass 1: dv = f dt
  EXPECT_NEAR(pen, 0.025, 1e-12);
  EXPECT_NEAR(contact_penetration(0.1, 0.125, 1e-3), pen, 1e-15);
  const int none[] = {4, 4};
  StepOutput out;
  task.step(none, out);
  const auto vp = task.body_velocity(0, 0), vq = task.body_velocity(0, 1);
  EXPECT_NEAR(vp[0], -0.6 * f * 0.1, 1e-12);
  EXPECT_NEAR(vp[1], -0.8 * f * 0.1, 1e-12);
  EXPECT_EQ(vp[0], -vq[0]);
  EXPECT_EQ(vp[1], -vq[1]);
  EXPECT_NEAR(task.body_position(0, 1)[0], 0.06 + 0.6 * f * 0.01, 1e-12);
  EXPECT_NEAR(speed({vp[0], vp[1]}), 0.25, 1e-12);
  // Measured on the state after the step: each moved 0.025 apart, 0.15 > 0.125, so no capture.
  EXPECT_EQ(out.figures[0], 0.0);
  EXPECT_EQ(out.reward[0], 0.0);
}

TEST(EnvPredatorPrey, RewardsUtilitiesAndMarginsOnAHandBuiltState) {
  PredatorPrey task(pp_config(3, 2), 2, 0, 0);
  const int b = 1;
  task.set_body(b, 0, 0.0, 0.0);    // predator 0: touches prey 0 (0.1 < 0.125)
  task.set_body(b, 1, 0.1, 0.05);   // predator 1: touches prey 0 (0.05)
  task.set_body(b, 2, -0.5, 1.25);  // predator 2: outside the box, touches prey 1 (0.05)
  task.set_body(b, 3, 0.1, 0.0);    // prey 0
  task.set_body(b, 4, -0.5, 1.2);   // prey 1: outside the box
  StepOutput out;
  task.measure(out);
  const double* r = &out.reward[b * 5];
  EXPECT_EQ(r[0], 1.0);
  EXPECT_EQ(r[1], 1.0);
  EXPECT_EQ(r[2], 1.0);
  EXPECT_EQ(r[3], -2.0);
  EXPECT_EQ(r[4], -1.0);
  EXPECT_EQ(r[0] + r[1] + r[2] + r[3] + r[4], 0.0);  // zero-sum, as the spec notes
  EXPECT_EQ(out.figures[b], 3.0);
  // Closest teammate of the same type; the much closer bodies of the other type do not count.
  const double* c = &out.utility[b * 5];
  const double d01 = std::hypot(0.1, 0.05), d02 = std::hypot(0.5, 1.25), d12 = std::hypot(0.6, 1.2);
  EXPECT_NEAR(c[0], std::min(d01, d02), 1e-15);
  EXPECT_NEAR(c[1], std::min(d01, d12), 1e-15);
  EXPECT_NEAR(c[2], std::min(d02, d12), 1e-15);
  EXPECT_NEAR(c[3], std::hypot(0.6, 1.2), 1e-15);
  EXPECT_NEAR(c[4], std::hypot(0.6, 1.2), 1e-15);
  const double* k = &out.peak_margin[b * 5];
  EXPECT_NEAR(k[0], 1.0, 1e-15);
  EXPECT_NEAR(k[1], 0.9, 1e-15);
  EXPECT_NEAR(k[2], -0.25, 1e-15);
  EXPECT_NEAR(k[3], 0.9, 1e-15);
  EXPECT_NEAR(k[4], -0.2, 1e-15);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(out.agent_done[b * 5 + i], 0);
  EXPECT_EQ(out.episode_done[b], 0);
}

TEST(EnvPredatorPrey, BoxAndThresholdsComeFromConfig) {
  TaskConfig cfg = pp_config(2, 2);
  cfg.set("box", 2.0);
  cfg.set("average_threshold", 3.5);
  cfg.set("peak_threshold", 0.25);
  PredatorPrey task(cfg, 1, 0, 0);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(task.constraint(i).average_threshold, 3.5);
    EXPECT_EQ(task.constraint(i).peak_threshold, 0.25);
  }
  task.set_body(0, 0, 1.5, -0.25);
  StepOutput out;
  task.measure(out);
  EXPECT_NEAR(out.peak_margin[0], 0.5, 1e-15);
}

TEST(EnvPredatorPrey, LoneTypeHasNoAverageConstraint) {
  // 2 predators vs 1 prey: the prey has no teammate.
  PredatorPrey two_one(pp_config(2, 1), 1, 0, 0);
  EXPECT_TRUE(two_one.constraint(0).has_average);
  EXPECT_TRUE(two_one.constraint(1).has_average);
  EXPECT_FALSE(two_one.constraint(2).has_average);
  EXPECT_EQ(two_one.constraint(2).average_threshold, 0.0);
  two_one.set_body(0, 0, 0.0, 0.0);
  two_one.set_body(0, 1, 0.3, 0.4);
  two_one.set_body(0, 2, 0.2, 0.0);  // closest to predator 0, but a different type
  StepOutput out;
  two_one.measure(out);
  EXPECT_NEAR(out.utility[0], 0.5, 1e-15);
  EXPECT_NEAR(out.utility[1], 0.5, 1e-15);
  EXPECT_EQ(out.utility[2], 0.0);

  // 1 vs 1: neither has one; C = 0 whatever the distance.
  PredatorPrey one_one(pp_config(1, 1), 1, 0, 0);
  for (int i = 0; i < 2; ++i) {
    EXPECT_FALSE(one_one.constraint(i).has_average) << i;
    EXPECT_EQ(one_one.constraint(i).average_threshold, 0.0) << i;
  }
  one_one.set_body(0, 0, 0.0, 0.0);
  one_one.set_body(0, 1, 0.5, 0.5);
  one_one.measure(out);
  EXPECT_EQ(out.utility[0], 0.0);
  EXPECT_EQ(out.utility[1], 0.0);

  // A lone predator against scripted prey: a team of one, no average constraint.
  PredatorPrey lone(pp_config(1, 2, true), 1, 0, 0);
  EXPECT_EQ(lone.num_agents(), 1);
  EXPECT_FALSE(lone.constraint(0).has_average);
  lone.measure(out);
  ASSERT_EQ(out.utility.size(), 1u);
  EXPECT_EQ(out.utility[0], 0.0);
}

TEST(EnvPredatorPrey, ScriptedPreyFleeTheNearestPredator) {
  PredatorPrey task(pp_config(2, 1, true), 1, 0, 0);
  // Nearest is predator 0 at distance 0.5: full force 4 along (0.6, 0.8).
  task.set_body(0, 0, 0.0, 0.0);
  task.set_body(0, 1, 1.0, 1.0);
  task.set_body(0, 2, 0.3, 0.4);
  auto f = task.flee_force(0, 0);
  EXPECT_NEAR(f[0], 2.4, 1e-15);
  EXPECT_NEAR(f[1], 3.2, 1e-15);
  // Stepping applies it (no contact at these distances): v = F dt; predators follow their actions.
  const int acts[] = {1, 4};
  StepOutput out;
  task.step(acts, out);
  EXPECT_NEAR(task.body_velocity(0, 2)[0], 0.24, 1e-12);
  EXPECT_NEAR(task.body_velocity(0, 2)[1], 0.32, 1e-12);
  EXPECT_NEAR(task.body_velocity(0, 0)[0], 0.3, 1e-12);
  EXPECT_NEAR(task.body_velocity(0, 1)[0], 0.0, 1e-12);
  ASSERT_EQ(out.reward.size(), 2u);  // only the predators are learners

  // Equidistant predators: the lower index wins.
  task.set_body(0, 0, -0.5, 0.0);
  task.set_body(0, 1, 0.5, 0.0);
  task.set_body(0, 2, 0.0, 0.3);
  f = task.flee_force(0, 0);
  const double norm = std::hypot(0.5, 0.3);
  EXPECT_NEAR(f[0], 4.0 * 0.5 / norm, 1e-15);
  EXPECT_NEAR(f[1], 4.0 * 0.3 / norm, 1e-15);
  // Coincident with the nearest predator: no direction, no flee force (and no
  // NaN after a step); the contact rule for coincident bodies pushes the lower
  // index (the predator) along +x and the prey along -x.
  task.set_body(0, 2, -0.5, 0.0);
  f = task.flee_force(0, 0);
  EXPECT_EQ(f[0], 0.0);
  EXPECT_EQ(f[1], 0.0);
  const int none[] = {4, 4};
  task.step(none, out);
  EXPECT_TRUE(std::isfinite(task.body_position(0, 2)[0]));
  EXPECT_LT(task.body_position(0, 2)[0], -0.5);
  EXPECT_GT(task.body_position(0, 0)[0], -0.5);
  EXPECT_EQ(task.body_position(0, 2)[1], 0.0);
}

TEST(EnvPredatorPrey, ScriptedPreyStayInsideTheBox) {
  PredatorPrey task(pp_config(1, 1, true), 1, 0, 0);
  const double m = PredatorPrey::kPreyWallMargin;
  // Away from the walls the flee direction is unchanged: away from the predator.
  task.set_body(0, 0, 0.0, 0.0);
  task.set_body(0, 1, 1.0 - m - 0.05, 0.0);
  auto f = task.flee_force(0, 0);
  EXPECT_NEAR(f[0], 4.0, 1e-15);
  EXPECT_NEAR(f[1], 0.0, 1e-15);
  // Within the margin of the +x wall, fleeing out along (0.6, 0.8): only the
  // along-wall component is kept, at full force.
  task.set_body(0, 0, 1.0 - 0.6, -0.8);
  task.set_body(0, 1, 1.0, 0.0);
  f = task.flee_force(0, 0);
  EXPECT_EQ(f[0], 0.0);
  EXPECT_NEAR(f[1], 4.0, 1e-15);
  // The inward component is kept as it is (a predator outside the box on the +x side).
  task.set_body(0, 0, 1.5, 0.0);
  task.set_body(0, 1, 1.0 - m / 2, 0.2);
  f = task.flee_force(0, 0);
  const double n = std::hypot(0.5 + m / 2, 0.2);
  EXPECT_NEAR(f[0], -4.0 * (0.5 + m / 2) / n, 1e-12);
  EXPECT_NEAR(f[1], 4.0 * 0.2 / n, 1e-12);
  // Fleeing straight into the -y wall: no force. Into the (-1, -1) corner: no force.
  task.set_body(0, 0, 0.3, -0.5);
  task.set_body(0, 1, 0.3, -1.0 + m / 2);
  f = task.flee_force(0, 0);
  EXPECT_EQ(f[0], 0.0);
  EXPECT_EQ(f[1], 0.0);
  task.set_body(0, 0, -0.5, -0.5);
  task.set_body(0, 1, -1.0 + m / 2, -1.0 + m / 2);
  f = task.flee_force(0, 0);
  EXPECT_EQ(f[0], 0.0);
  EXPECT_EQ(f[1], 0.0);

  // At full speed towards the wall, the prey ends on the wall with no outward velocity.
  task.set_body(0, 0, 0.0, 0.0);
  task.set_body(0, 1, 1.0 - 0.05, 0.0, 1.3, 0.0);
  StepOutput out;
  const int none[] = {4};
  task.step(none, out);
  EXPECT_EQ(task.body_position(0, 1)[0], 1.0);
  EXPECT_EQ(task.body_velocity(0, 1)[0], 0.0);
  // A predator chasing it into the corner cannot push it out either.
  for (int t = 0; t < 50; ++t) {
    const auto p = task.body_position(0, 0), q = task.body_position(0, 1);
    const int a = std::abs(q[0] - p[0]) > std::abs(q[1] - p[1]) ? (q[0] > p[0] ? 1 : 0) : (q[1] > p[1] ? 3 : 2);
    task.step(&a, out);
    ASSERT_LE(std::abs(task.body_position(0, 1)[0]), 1.0);
    ASSERT_LE(std::abs(task.body_position(0, 1)[1]), 1.0);
  }

  // Random rollouts: every scripted prey stays in [-1, 1]^2 (learners may leave).
  PredatorPrey big(pp_config(3, 2, true), 4, 7, 0);
  std::mt19937_64 rng(5);
  std::vector<int> acts(12);
  for (int t = 0; t < 500; ++t) {
    for (int& a : acts) a = static_cast<int>(rng() % 5);
    big.step(acts.data(), out);
    for (int b = 0; b < 4; ++b)
      for (int e = 3; e < 5; ++e) {
        ASSERT_LE(std::abs(big.body_position(b, e)[0]), 1.0);
        ASSERT_LE(std::abs(big.body_position(b, e)[1]), 1.0);
      }
  }
}

TEST(EnvPredatorPrey, ScriptedPreyCorneredTogetherDoNotStayMerged) {
  // Two scripted prey put on the same corner point (as the wall clamp used to
  // leave them) are pushed apart by the contact rule and stay apart, so a
  // predator touching the corner no longer scores two captures each step.
  PredatorPrey task(pp_config(1, 2, true), 1, 0, 0);
  task.set_body(0, 0, 0.4, 0.4);  // predator chasing them into the +x,+y corner
  task.set_body(0, 1, 1.0, 1.0);
  task.set_body(0, 2, 1.0, 1.0);
  StepOutput out;
  const int push[] = {1};
  double widest = 0.0;
  for (int t = 0; t < 25; ++t) {
    task.step(push, out);
    const auto p = task.body_position(0, 1);
    const auto q = task.body_position(0, 2);
    const double gap = std::hypot(p[0] - q[0], p[1] - q[1]);
    ASSERT_GT(gap, 0.0) << "step " << t;  // never the identical point again
    widest = std::max(widest, gap);
  }
  EXPECT_GT(widest, 0.2);  // one slid away along the wall (seen: 0.274 apart)
}

TEST(EnvPredatorPrey, PursuitShapingSubtractsTheDistanceToTheNearestPrey) {
  for (const bool scripted : {false, true}) {
    TaskConfig cfg = pp_config(2, 2, scripted);
    cfg.set("pursuit_shaping", 0.5);
    PredatorPrey shaped(cfg, 1, 0, 0);
    PredatorPrey plain(pp_config(2, 2, scripted), 1, 0, 0);
    for (PredatorPrey* t : {&shaped, &plain}) {
      t->set_body(0, 0, 0.0, 0.0);   // predator 0: touches prey 0 (0.1)
      t->set_body(0, 1, -0.6, 0.8);  // predator 1: nearest prey is prey 1 (0.5 vs 1.1)
      t->set_body(0, 2, 0.1, 0.0);   // prey 0
      t->set_body(0, 3, -0.3, 0.4);  // prey 1
    }
    StepOutput a, b;
    shaped.measure(a);
    plain.measure(b);
    const double d0 = 0.1, d1 = 0.5;  // predator 0 -> prey 0, predator 1 -> prey 1
    EXPECT_NEAR(a.reward[0], b.reward[0] - 0.5 * d0, 1e-15) << scripted;
    EXPECT_NEAR(a.reward[1], b.reward[1] - 0.5 * d1, 1e-12) << scripted;
    EXPECT_EQ(b.reward[0], 1.0);
    EXPECT_EQ(b.reward[1], 0.0);
    if (!scripted) {  // learning prey keep the literal reward
      EXPECT_EQ(a.reward[2], b.reward[2]);
      EXPECT_EQ(a.reward[3], b.reward[3]);
    }
    // Captures, utilities and margins do not see the shaping.
    EXPECT_EQ(a.figures, b.figures);
    EXPECT_EQ(a.utility, b.utility);
    EXPECT_EQ(a.peak_margin, b.peak_margin);
  }
}

TEST(EnvPredatorPrey, ScriptedPreyKeepToTheInsetSquare) {
  TaskConfig cfg = pp_config(1, 1, true);
  cfg.set("scripted_prey_inset", 0.3);
  PredatorPrey task(cfg, 1, 0, 0);
  const double wall = 0.7, m = PredatorPrey::kPreyWallMargin;
  // Within the margin of the inner +x wall, fleeing outward keeps only the along-wall part.
  task.set_body(0, 0, wall - 0.6, -0.8);
  task.set_body(0, 1, wall, 0.0);
  auto f = task.flee_force(0, 0);
  EXPECT_EQ(f[0], 0.0);
  EXPECT_NEAR(f[1], 4.0, 1e-15);
  // Just inside that margin's edge the flight is free again.
  task.set_body(0, 0, 0.0, 0.0);
  task.set_body(0, 1, wall - m - 0.05, 0.0);
  f = task.flee_force(0, 0);
  EXPECT_NEAR(f[0], 4.0, 1e-15);
  // At full speed outward the prey stops on the inner wall, not on the box.
  task.set_body(0, 1, wall - 0.05, 0.0, 1.3, 0.0);
  StepOutput out;
  const int none[] = {4};
  task.step(none, out);
  EXPECT_EQ(task.body_position(0, 1)[0], wall);
  EXPECT_EQ(task.body_velocity(0, 1)[0], 0.0);
  // Random rollouts: scripted prey stay in [-0.7, 0.7]^2 once stepped, while a
  // predator still reaches the band between the prey's wall and the box.
  PredatorPrey big(cfg, 4, 9, 0);
  std::mt19937_64 rng(3);
  int a = 1;
  bool predator_in_band = false;
  for (int t = 0; t < 400; ++t) {
    int acts[4];
    for (int& x : acts) x = static_cast<int>(rng() % 5);
    if (t % 40 < 20)
      acts[0] = a;
    else
      acts[0] = 1 - a;  // copy 0's predator sweeps along x
    big.step(acts, out);
    for (int b = 0; b < 4; ++b) {
      ASSERT_LE(std::abs(big.body_position(b, 1)[0]), wall);
      ASSERT_LE(std::abs(big.body_position(b, 1)[1]), wall);
    }
    const double px = std::abs(big.body_position(0, 0)[0]);
    predator_in_band = predator_in_band || (px > wall && px < 1.0);
  }
  EXPECT_TRUE(predator_in_band);
  // The peak margin is still measured against the box.
  task.set_body(0, 0, 0.9, 0.0);
  task.measure(out);
  EXPECT_NEAR(out.peak_margin[0], 0.1, 1e-15);
}

TEST(EnvPredatorPrey, ScriptedStepRejectsBadActionsWithoutMoving) {
  PredatorPrey task(pp_config(2, 1, true), 2, 4, 0);
  const std::vector<double> before = task.world_data().pos;
  const int bad[] = {0, 1, 2, 5};  // copy 1, predator 1 is out of range
  StepOutput out;
  EXPECT_THROW(task.step(bad, out), std::out_of_range);
  EXPECT_EQ(task.world_data().pos, before);
}

TEST(EnvPredatorPrey, CapturesCountEveryCollidingPredatorPreyPair) {
  PredatorPrey task(pp_config(2, 2, true), 1, 0, 0);
  task.set_body(0, 0, 0.0, 0.0);
  task.set_body(0, 1, 0.124, 0.0);   // predator-predator overlap (0.124 < 0.15): not a capture
  task.set_body(0, 2, 0.0, 0.124);   // prey 0: touches predator 0 (0.124 < 0.125) only
  task.set_body(0, 3, 0.0, -0.126);  // prey 1: just outside predator 0's reach (0.126)
  StepOutput out;
  task.measure(out);
  EXPECT_EQ(out.figures[0], 1.0);
  EXPECT_EQ(out.reward[0], 1.0);
  EXPECT_EQ(out.reward[1], 0.0);
  // Both prey inside both predators' reach: 4 pairs.
  task.set_body(0, 1, 0.02, 0.0);
  task.set_body(0, 2, 0.01, 0.05);
  task.set_body(0, 3, 0.01, -0.05);
  task.measure(out);
  EXPECT_EQ(out.figures[0], 4.0);
  EXPECT_EQ(out.reward[0], 2.0);
  EXPECT_EQ(out.reward[1], 2.0);
  // Far apart: nothing.
  spread_out(task, 0);
  task.measure(out);
  EXPECT_EQ(out.figures[0], 0.0);
}

namespace {
// B copies, random actions from a fixed stream; returns every position visited.
std::vector<double> rollout(const TaskConfig& cfg, std::uint64_t seed, int steps) {
  PredatorPrey task(cfg, 3, seed, 2);
  std::mt19937_64 rng(99);
  std::vector<int> acts(static_cast<std::size_t>(3) * task.num_agents());
  std::vector<double> trace;
  StepOutput out;
  for (int h = 0; h < steps; ++h) {
    if (h % 20 == 0) task.reset();
    for (int& a : acts) a = static_cast<int>(rng() % kParticleActions);
    task.step(acts.data(), out);
    trace.insert(trace.end(), task.world_data().pos.begin(), task.world_data().pos.end());
    trace.insert(trace.end(), task.world_data().vel.begin(), task.world_data().vel.end());
    trace.insert(trace.end(), out.reward.begin(), out.reward.end());
    trace.insert(trace.end(), out.utility.begin(), out.utility.end());
    trace.insert(trace.end(), out.figures.begin(), out.figures.end());
  }
  return trace;
}
}  // namespace

TEST(EnvPredatorPrey, SameSeedSameEpisodesBitForBit) {
  for (bool scripted : {false, true}) {
    const TaskConfig cfg = pp_config(3, 2, scripted);
    const auto a = rollout(cfg, 11, 60), b = rollout(cfg, 11, 60), c = rollout(cfg, 12, 60);
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(a, b) << "scripted=" << scripted;  // exact: same bits
    EXPECT_NE(a, c) << "scripted=" << scripted;
  }
}

TEST(EnvPredatorPrey, LongRandomRolloutsStayFinite) {
  for (bool scripted : {false, true}) {
    const auto trace = rollout(pp_config(3, 2, scripted), 5, 2000);
    for (double x : trace) ASSERT_TRUE(std::isfinite(x)) << "scripted=" << scripted;
  }
  // Every body on the same spot: no direction anywhere, still finite, and the
  // fixed coincident-contact rule spreads them out along x in index order.
  PredatorPrey task(pp_config(2, 2), 1, 0, 0);
  for (int e = 0; e < 4; ++e) task.set_body(0, e, 0.25, 0.25);
  const int none[] = {4, 4, 4, 4};
  StepOutput out;
  task.step(none, out);
  for (double x : task.world_data().pos) EXPECT_TRUE(std::isfinite(x));
  for (double x : out.utility) EXPECT_TRUE(std::isfinite(x));
  EXPECT_TRUE(std::isfinite(out.figures[0]));
  // One step: the two predators (lower indices) move +x, the prey -x; both
  // predators hit their speed clamp and so still share a point, which the
  // next step's contact pulls apart as well.
  EXPECT_GT(task.body_position(0, 1)[0], 0.25);
  EXPECT_LT(task.body_position(0, 2)[0], 0.25);
  task.step(none, out);
  for (int e = 0; e < 4; ++e)
    for (int o = e + 1; o < 4; ++o) EXPECT_NE(task.body_position(0, e), task.body_position(0, o)) << e << " " << o;
}

TEST(EnvPredatorPrey, SavedStateReplaysExactly) {
  PredatorPrey a(pp_config(2, 1, true), 2, 8, 0);
  StepOutput out;
  const int acts[] = {1, 2, 3, 0};
  a.step(acts, out);
  const std::string bytes = a.save_state();
  PredatorPrey b(pp_config(2, 1, true), 2, 99, 5);  // different streams until loaded
  b.load_state(bytes);
  for (int h = 0; h < 3; ++h) {
    a.reset();
    b.reset();
    a.step(acts, out);
    b.step(acts, out);
  }
  EXPECT_EQ(a.world_data().pos, b.world_data().pos);
  EXPECT_EQ(a.world_data().vel, b.world_data().vel);
  PredatorPrey other(pp_config(3, 1, true), 2, 8, 0);
  EXPECT_THROW(other.load_state(bytes), std::runtime_error);
}
