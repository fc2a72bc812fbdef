// Adam: first two steps against the written-out formula, convergence on a
// quadratic, and checkpoint/restore of its state.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "nn/adam.hpp"

namespace {

using depaint::nn::Adam;

TEST(Adam, FirstTwoStepsMatchFormula) {
  Adam<double>::Options o;
  o.lr = 0.1;
  o.beta1 = 0.8;
  o.beta2 = 0.9;
  o.eps = 1e-3;
  Adam<double> adam(3, o);
  std::vector<double> p = {1.0, -2.0, 0.5};
  const std::vector<double> p0 = p;
  const double g1[3] = {0.3, -1.5, 0.0};
  const double g2[3] = {-0.2, 0.7, 2.0};

  adam.step(p.data(), g1);
  EXPECT_EQ(adam.steps_taken(), 1);
  std::vector<double> p1(3);
  for (int i = 0; i < 3; ++i) {
    // t = 1: mhat = g, vhat = g^2, so the step is lr * g / (|g| + eps).
    p1[i] = p0[i] - 0.1 * g1[i] / (std::abs(g1[i]) + 1e-3);
    EXPECT_NEAR(p[i], p1[i], 1e-14) << i;
  }
  adam.step(p.data(), g2);
  EXPECT_EQ(adam.steps_taken(), 2);
  for (int i = 0; i < 3; ++i) {
    const double m = 0.8 * (0.2 * g1[i]) + 0.2 * g2[i];
    const double v = 0.9 * (0.1 * g1[i] * g1[i]) + 0.1 * g2[i] * g2[i];
    const double mhat = m / (1 - 0.8 * 0.8);
    const double vhat = v / (1 - 0.9 * 0.9);
    EXPECT_NEAR(adam.first_moment()[i], m, 1e-15);
    EXPECT_NEAR(adam.second_moment()[i], v, 1e-15);
    EXPECT_NEAR(p[i], p1[i] - 0.1 * mhat / (std::sqrt(vhat) + 1e-3), 1e-14) << i;
  }
}

TEST(Adam, FloatTracksDouble) {
  Adam<float> af(2, {});
  Adam<double> ad(2, {});
  std::vector<float> pf = {0.3f, -0.1f};
  std::vector<double> pd = {0.3, -0.1};
  for (int t = 0; t < 50; ++t) {
    const float gf[2] = {std::sin(float(t)), 0.01f * float(t)};
    const double gd[2] = {double(gf[0]), double(gf[1])};
    af.step(pf.data(), gf);
    ad.step(pd.data(), gd);
  }
  EXPECT_NEAR(pf[0], pd[0], 1e-5);
  EXPECT_NEAR(pf[1], pd[1], 1e-5);
  EXPECT_NE(pd[1], -0.1);  // it moved
}

TEST(Adam, MinimisesQuadratic) {
  // f(x) = 0.5 * sum a_i (x_i - c_i)^2 with badly scaled curvatures.
  const int n = 4;
  const double a[n] = {100.0, 1.0, 0.01, 5.0};
  const double c[n] = {1.0, -3.0, 0.5, 2.0};
  Adam<double>::Options o;
  o.lr = 0.05;
  Adam<double> adam(n, o);
  std::vector<double> x(n, 0.0), g(n);
  auto f = [&] {
    double s = 0;
    for (int i = 0; i < n; ++i) s += 0.5 * a[i] * (x[i] - c[i]) * (x[i] - c[i]);
    return s;
  };
  const double f0 = f();
  for (int t = 0; t < 5000; ++t) {
    for (int i = 0; i < n; ++i) g[i] = a[i] * (x[i] - c[i]);
    adam.step(x.data(), g.data());
  }
  EXPECT_LT(f(), 1e-6 * f0);
  for (int i = 0; i < n; ++i) EXPECT_NEAR(x[i], c[i], 1e-2) << i;
}

TEST(Adam, RestoredStateContinuesIdentically) {
  Adam<float> a(3, {});
  std::vector<float> p = {1.0f, 2.0f, 3.0f};
  auto grad = [](int t, int i) { return std::cos(0.3f * float(t) + float(i)); };
  float g[3];
  for (int t = 0; t < 5; ++t) {
    for (int i = 0; i < 3; ++i) g[i] = grad(t, i);
    a.step(p.data(), g);
  }
  // Checkpoint, then continue both the original and a restored copy.
  Adam<float> b(3, {});
  b.first_moment() = a.first_moment();
  b.second_moment() = a.second_moment();
  b.set_steps_taken(a.steps_taken());
  std::vector<float> q = p;
  for (int t = 5; t < 10; ++t) {
    for (int i = 0; i < 3; ++i) g[i] = grad(t, i);
    a.step(p.data(), g);
    b.step(q.data(), g);
  }
  EXPECT_EQ(p, q);
  EXPECT_EQ(b.steps_taken(), 10);
}

TEST(Adam, ZeroGradientFromFreshStateLeavesParams) {
  Adam<double> adam(2, {});
  std::vector<double> p = {0.25, -4.0};
  const double g[2] = {0.0, 0.0};
  adam.step(p.data(), g);
  EXPECT_EQ(p[0], 0.25);
  EXPECT_EQ(p[1], -4.0);
}

}  // namespace
