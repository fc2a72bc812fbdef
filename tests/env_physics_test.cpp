// Particle-world physics against hand-computed values (dt 0.1, damping 0.25,
// contact force 100, margin 0.001, sensitivity 5).
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "env/particle_world.hpp"
#include "env/task.hpp"

using namespace depaint::env;

namespace {

// A world of `bodies` bodies of size 0.15, the first `agents` of them action-driven.
WorldModel make_model(int bodies, int agents, double max_speed = -1.0) {
  WorldModel m;
  m.num_entities = bodies;
  m.num_agents = agents;
  m.size.assign(bodies, 0.15);
  m.mass.assign(bodies, 1.0);
  m.sensitivity.assign(agents, 5.0);
  m.max_speed.assign(bodies, max_speed);
  m.movable.assign(bodies, 1);
  m.collide.assign(bodies, 1);
  return m;
}

constexpr double kTol = 1e-12;

}  // namespace

TEST(EnvPhysics, SingleAgentPushIntegratesPerFormula) {
  WorldModel m = make_model(1, 1);
  WorldData d;
  d.resize(m, 1);
  const int push_right = 1;
  // v = v*0.75 + 5*0.1; p += v*0.1
  const double v_expect[] = {0.5, 0.875, 1.15625};
  const double p_expect[] = {0.05, 0.1375, 0.253125};
  for (int t = 0; t < 3; ++t) {
    step_world(m, d, &push_right);
    EXPECT_NEAR(d.vel[0], v_expect[t], kTol) << "step " << t;
    EXPECT_NEAR(d.pos[0], p_expect[t], kTol) << "step " << t;
    EXPECT_EQ(d.vel[1], 0.0);
    EXPECT_EQ(d.pos[1], 0.0);
  }
  // Coasting: only damping acts.
  const int none = 4;
  step_world(m, d, &none);
  EXPECT_NEAR(d.vel[0], 1.15625 * 0.75, kTol);
  EXPECT_NEAR(d.pos[0], 0.253125 + 0.1 * 1.15625 * 0.75, kTol);
}

TEST(EnvPhysics, ActionDirections) {
  WorldModel m = make_model(5, 5);
  m.collide.assign(5, 0);  // independent bodies
  WorldData d;
  d.resize(m, 1);
  const int actions[] = {0, 1, 2, 3, 4};
  step_world(m, d, actions);
  const double expect_v[5][2] = {{-0.5, 0}, {0.5, 0}, {0, -0.5}, {0, 0.5}, {0, 0}};
  for (int e = 0; e < 5; ++e) {
    EXPECT_NEAR(d.vel[2 * e], expect_v[e][0], kTol) << "action " << e;
    EXPECT_NEAR(d.vel[2 * e + 1], expect_v[e][1], kTol) << "action " << e;
    EXPECT_NEAR(d.pos[2 * e], expect_v[e][0] * 0.1, kTol);
    EXPECT_NEAR(d.pos[2 * e + 1], expect_v[e][1] * 0.1, kTol);
  }
}

TEST(EnvPhysics, SensitivityScalesForce) {
  WorldModel m = make_model(1, 1);
  m.sensitivity[0] = 3.0;
  WorldData d;
  d.resize(m, 1);
  const int up = 3;
  step_world(m, d, &up);
  EXPECT_NEAR(d.vel[1], 0.3, kTol);
  EXPECT_NEAR(d.pos[1], 0.03, kTol);
}

TEST(EnvPhysics, MaxSpeedClamp) {
  WorldModel m = make_model(1, 1, 0.3);
  WorldData d;
  d.resize(m, 1);
  const int push_right = 1;
  step_world(m, d, &push_right);  // 0.5 -> clamped to 0.3
  EXPECT_NEAR(d.vel[0], 0.3, kTol);
  EXPECT_NEAR(d.pos[0], 0.03, kTol);
  step_world(m, d, &push_right);  // 0.3*0.75 + 0.5 = 0.725 -> 0.3
  EXPECT_NEAR(d.vel[0], 0.3, kTol);
  EXPECT_NEAR(d.pos[0], 0.06, kTol);

  // Diagonal: the direction is kept, only the length is clamped.
  WorldModel m1 = make_model(1, 1, 1.0);
  WorldData d1;
  d1.resize(m1, 1);
  d1.vel = {3.0, 4.0};
  const int none = 4;
  step_world(m1, d1, &none);  // (2.25, 3), speed 3.75 -> (0.6, 0.8)
  EXPECT_NEAR(d1.vel[0], 0.6, kTol);
  EXPECT_NEAR(d1.vel[1], 0.8, kTol);
  EXPECT_NEAR(d1.pos[0], 0.06, kTol);
  EXPECT_NEAR(d1.pos[1], 0.08, kTol);

  // Below the limit nothing changes.
  WorldModel m2 = make_model(1, 1, 1.0);
  WorldData d2;
  d2.resize(m2, 1);
  step_world(m2, d2, &push_right);
  EXPECT_NEAR(d2.vel[0], 0.5, kTol);
}

TEST(EnvPhysics, ContactForceOverlappingPairMatchesFormula) {
  WorldModel m = make_model(2, 2);
  WorldData d;
  d.resize(m, 1);
  // dist 0.2, dist_min 0.3: penetration = 0.001 * softplus(100) = 0.1 (to 1e-46),
  // |f| = 100 * 0.1 = 10 along (p_a - p_b)/dist = (-0.6, -0.8) for a.
  d.pos = {0.0, 0.0, 0.12, 0.16};
  const int none[] = {4, 4};
  step_world(m, d, none);
  EXPECT_NEAR(d.vel[0], -0.6, 1e-12);
  EXPECT_NEAR(d.vel[1], -0.8, 1e-12);
  EXPECT_NEAR(d.vel[2], 0.6, 1e-12);
  EXPECT_NEAR(d.vel[3], 0.8, 1e-12);
  // Equal and opposite, bit for bit.
  EXPECT_EQ(d.vel[0], -d.vel[2]);
  EXPECT_EQ(d.vel[1], -d.vel[3]);
  EXPECT_NEAR(d.pos[0], -0.06, 1e-12);
  EXPECT_NEAR(d.pos[3], 0.16 + 0.08, 1e-12);
}

TEST(EnvPhysics, ContactForceAtTouchingDistanceIsKLog2) {
  WorldModel m = make_model(2, 2);
  WorldData d;
  d.resize(m, 1);
  d.pos = {0.0, 0.0, 0.25, 0.0};
  m.size = {0.125, 0.125};  // dist == dist_min exactly (0.25 is exact in binary)
  const int none[] = {4, 4};
  step_world(m, d, none);
  const double f = 100.0 * 0.001 * std::log(2.0);
  EXPECT_NEAR(d.vel[0], -f * 0.1, 1e-15);
  EXPECT_NEAR(d.vel[2], f * 0.1, 1e-15);
  EXPECT_EQ(d.vel[1], 0.0);
}

TEST(EnvPhysics, ContactForceVanishesFarApart) {
  WorldModel m = make_model(2, 2);
  WorldData d;
  d.resize(m, 1);
  d.pos = {0.0, 0.0, 0.5, 0.0};  // gap 0.2 = 200 margins: penetration ~ 1e-90
  const int none[] = {4, 4};
  step_world(m, d, none);
  EXPECT_LT(std::abs(d.vel[0]), 1e-80);
  EXPECT_LT(std::abs(d.vel[2]), 1e-80);
  d.pos = {0.0, 0.0, 2.0, 0.0};  // exp underflows: exactly zero
  d.vel.assign(4, 0.0);
  step_world(m, d, none);
  EXPECT_EQ(d.vel[0], 0.0);
  EXPECT_EQ(d.pos[2], 2.0);
}

TEST(EnvPhysics, NonCollidingAndStaticBodies) {
  // Body 1 overlaps body 0 but does not collide: no force at all.
  WorldModel m = make_model(2, 1);
  m.collide[1] = 0;
  m.movable[1] = 0;
  WorldData d;
  d.resize(m, 1);
  d.pos = {0.0, 0.0, 0.1, 0.0};
  const int none = 4;
  step_world(m, d, &none);
  EXPECT_EQ(d.vel[0], 0.0);
  EXPECT_EQ(d.pos[2], 0.1);

  // A static body that collides pushes the movable one and does not move.
  m.collide[1] = 1;
  d.resize(m, 1);
  d.pos = {0.0, 0.0, 0.2, 0.0};
  step_world(m, d, &none);
  EXPECT_NEAR(d.vel[0], -1.0, 1e-12);  // |f| = 10, dt 0.1
  EXPECT_EQ(d.vel[2], 0.0);
  EXPECT_EQ(d.pos[2], 0.2);
}

TEST(EnvPhysics, CoincidentBodiesArePushedApartAlongX) {
  WorldModel m = make_model(2, 2);
  WorldData d;
  d.resize(m, 1);
  d.pos = {0.3, -0.2, 0.3, -0.2};
  const int none[] = {4, 4};
  step_world(m, d, none);
  for (double x : d.pos) EXPECT_TRUE(std::isfinite(x));
  for (double x : d.vel) EXPECT_TRUE(std::isfinite(x));
  // No direction between coincident centres: the fixed rule pushes the lower
  // index along +x and the other along -x with the full-overlap force.
  const double f = 100.0 * contact_penetration(0.0, 0.3, 0.001);
  EXPECT_NEAR(d.vel[0], f * 0.1, kTol);
  EXPECT_NEAR(d.vel[2], -f * 0.1, kTol);
  EXPECT_EQ(d.vel[1], 0.0);
  EXPECT_EQ(d.vel[3], 0.0);
  EXPECT_GT(d.pos[0], d.pos[2]);  // apart after one step
  EXPECT_EQ(d.pos[1], d.pos[3]);
}

TEST(EnvPhysics, PenetrationIsOverflowSafe) {
  const double k = 1e-3;
  // x = -(dist - dist_min)/k = 1e6: naive exp(1e6) overflows; softplus(x) = x.
  const double deep = contact_penetration(0.0, 1000.0, k);
  EXPECT_TRUE(std::isfinite(deep));
  EXPECT_NEAR(deep, 1000.0, 1e-9);
  EXPECT_EQ(contact_penetration(0.0, 1e300, 1.0), 1e300);
  // x = -1e9: zero, not NaN.
  EXPECT_EQ(contact_penetration(1e6, 0.3, k), 0.0);
  EXPECT_EQ(contact_penetration(1e300, 0.3, k), 0.0);
  // Moderate arguments: the plain formula.
  EXPECT_NEAR(contact_penetration(0.3, 0.3, k), k * std::log(2.0), 1e-18);
  EXPECT_NEAR(contact_penetration(0.299, 0.3, k), k * std::log(1.0 + std::exp(1.0)), 1e-15);
  EXPECT_NEAR(contact_penetration(0.302, 0.3, k), k * std::log(1.0 + std::exp(-2.0)), 1e-15);
  // Either side of the branch point agrees with log(1+e^x).
  EXPECT_NEAR(contact_penetration(0.3 - 1e-9, 0.3, k), k * std::log(1.0 + std::exp(1e-6)), 1e-15);
  EXPECT_NEAR(contact_penetration(0.3 + 1e-9, 0.3, k), k * std::log(1.0 + std::exp(-1e-6)), 1e-15);
}

TEST(EnvPhysics, ExplicitForcesMatchDiscreteActions) {
  WorldModel m = make_model(3, 3);
  WorldData a, b;
  a.resize(m, 2);
  b.resize(m, 2);
  a.pos = {0.0, 0.0, 0.2, 0.1, -0.5, 0.5, 0.1, 0.1, 0.15, 0.1, 0.9, -0.9};
  b.pos = a.pos;
  const int actions[] = {1, 2, 4, 3, 0, 1};
  const double dirs[5][2] = {{-5, 0}, {5, 0}, {0, -5}, {0, 5}, {0, 0}};
  std::vector<double> forces;
  for (int act : actions) {
    forces.push_back(dirs[act][0]);
    forces.push_back(dirs[act][1]);
  }
  for (int t = 0; t < 5; ++t) {
    step_world(m, a, actions);
    step_world_forces(m, b, forces.data());
  }
  EXPECT_EQ(a.pos, b.pos);
  EXPECT_EQ(a.vel, b.vel);
}

TEST(EnvPhysics, CopiesAreIndependent) {
  WorldModel m = make_model(2, 2);
  WorldData d;
  d.resize(m, 2);
  // Copy 0 overlaps, copy 1 is far apart: copy 1 must see only its own actions.
  d.pos = {0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 2.0, 0.0};  // gap 1.7: exp underflows
  const int actions[] = {4, 4, 1, 4};
  step_world(m, d, actions);
  EXPECT_NE(d.vel[0], 0.0);
  EXPECT_NEAR(d.vel[4], 0.5, kTol);
  EXPECT_EQ(d.vel[5], 0.0);
  EXPECT_EQ(d.vel[6], 0.0);
}

TEST(EnvPhysics, RejectsBadActionsWithoutMoving) {
  WorldModel m = make_model(1, 1);
  WorldData d;
  d.resize(m, 2);
  const int bad[] = {1, 5};
  EXPECT_THROW(step_world(m, d, bad), std::out_of_range);
  EXPECT_EQ(d.pos[0], 0.0);  // copy 0 was valid but nothing moved
  const int neg[] = {-1, 1};
  EXPECT_THROW(step_world(m, d, neg), std::out_of_range);
}

TEST(EnvPhysics, RejectsInconsistentModel) {
  WorldModel m = make_model(2, 2);
  m.size.pop_back();
  WorldData d;
  EXPECT_THROW(d.resize(m, 1), std::invalid_argument);
}

TEST(EnvPhysics, PenetrationMatchesPlainFormulaAcrossRange) {
  // Wherever the plain formula does not overflow it must agree (the fast paths are exact).
  const double k = 1e-3;
  for (double gap = -0.5; gap < 1.0; gap += 0.00037) {
    const double dist = 0.3 + gap;
    const double x = -(dist - 0.3) / k;
    if (x > 700) continue;  // plain exp would overflow
    const double plain = k * std::log1p(std::exp(x));
    EXPECT_NEAR(contact_penetration(dist, 0.3, k), plain, 1e-15 * std::max(plain, 1e-300)) << "gap " << gap;
  }
}
