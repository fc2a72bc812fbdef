// Mixer: backward against central finite differences (double), accumulation over
// several mixes of one hyper_forward, monotonicity in every agent's q; RMSprop's update.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "nn/mixer.hpp"
#include "nn/rmsprop.hpp"
#include "support/nn_support.hpp"

namespace {

using depaint::nn::Matrix;
using depaint::nn::Mixer;
using depaint::nn::MixerWorkspace;
using depaint::nn::MixEval;
using depaint::nn::Vector;

using depaint::testing::random_matrix;

// L = sum_e <G_e, Qtot(q_e)> over two evaluations on the same states.
struct MixCase {
  int n = 3, S = 12, K = 4, E = 5, H = 7;
  Eigen::Index N = 6;
  Mixer<double> mixer{3, 12, 4, 5, 7};
  Vector<double> params;
  Matrix<double> state, q1, q2, g1, g2;
  explicit MixCase(std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    params.resize(mixer.num_params());
    mixer.init(params.data(), rng);
    state = random_matrix(S, N, rng);
    q1 = random_matrix(K * n, N, rng);
    q2 = random_matrix(K * n, N, rng);
    g1 = random_matrix(K, N, rng);
    g2 = random_matrix(K, N, rng);
  }
  double loss(const Vector<double>& p, const Matrix<double>& qa, const Matrix<double>& qb) const {
    MixerWorkspace<double> ws;
    MixEval<double> ev;
    mixer.prepare(ws, N);
    mixer.prepare(ev, N);
    mixer.hyper_forward(p.data(), state, ws);
    mixer.mix(ws, qa, ev);
    double l = (g1.array() * ev.qtot.leftCols(N).array()).sum();
    mixer.mix(ws, qb, ev);
    return l + (g2.array() * ev.qtot.leftCols(N).array()).sum();
  }
};

TEST(Mixer, BackwardMatchesFiniteDifferences) {
  MixCase s(7);
  MixerWorkspace<double> ws;
  MixEval<double> ev1, ev2;
  s.mixer.prepare(ws, s.N);
  s.mixer.prepare(ev1, s.N);
  s.mixer.prepare(ev2, s.N);
  s.mixer.hyper_forward(s.params.data(), s.state, ws);
  s.mixer.mix(ws, s.q1, ev1);
  s.mixer.mix(ws, s.q2, ev2);
  Matrix<double> dq1(s.K * s.n, s.N), dq2(s.K * s.n, s.N);
  s.mixer.mix_backward(ws, ev1, s.g1, dq1);
  s.mixer.mix_backward(ws, ev2, s.g2, dq2);
  Vector<double> grad = Vector<double>::Zero(s.params.size());
  s.mixer.hyper_backward(s.params.data(), s.state, ws, grad.data());

  const double h = 1e-6;
  double worst = 0;
  for (Eigen::Index j = 0; j < s.params.size(); ++j) {
    Vector<double> p = s.params, m = s.params;
    p[j] += h;
    m[j] -= h;
    const double fd = (s.loss(p, s.q1, s.q2) - s.loss(m, s.q1, s.q2)) / (2 * h);
    worst = std::max(worst, std::abs(fd - grad[j]) / std::max(1.0, std::abs(fd)));
  }
  EXPECT_LT(worst, 1e-6) << "parameter gradient";
  worst = 0;
  for (Eigen::Index r = 0; r < dq1.rows(); ++r)
    for (Eigen::Index c = 0; c < s.N; ++c) {
      Matrix<double> p = s.q1, m = s.q1;
      p(r, c) += h;
      m(r, c) -= h;
      const double fd = (s.loss(s.params, p, s.q2) - s.loss(s.params, m, s.q2)) / (2 * h);
      worst = std::max(worst, std::abs(fd - dq1(r, c)) / std::max(1.0, std::abs(fd)));
    }
  EXPECT_LT(worst, 1e-6) << "input gradient";
  EXPECT_GT(grad.cwiseAbs().maxCoeff(), 1e-3);  // the check compared something non-trivial
}

TEST(Mixer, MonotoneInEveryAgentUtility) {
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    MixCase s(seed);
    std::mt19937_64 rng(seed + 100);
    s.params += random_matrix(s.params.size(), 1, rng, 0.5);  // not only the init's scale
    MixerWorkspace<double> ws;
    MixEval<double> ev, ev_up;
    s.mixer.prepare(ws, s.N);
    s.mixer.prepare(ev, s.N);
    s.mixer.prepare(ev_up, s.N);
    s.mixer.hyper_forward(s.params.data(), s.state, ws);
    const Matrix<double> q = random_matrix(s.K * s.n, s.N, rng, 3.0);
    s.mixer.mix(ws, q, ev);
    for (int k = 0; k < s.K; ++k) {
      Matrix<double> unit = Matrix<double>::Zero(s.K, s.N);
      unit.row(k).setOnes();
      Matrix<double> dq(s.K * s.n, s.N);
      s.mixer.mix_backward(ws, ev, unit, dq);
      for (int kk = 0; kk < s.K; ++kk)
        for (int i = 0; i < s.n; ++i)
          for (Eigen::Index c = 0; c < s.N; ++c) {
            if (kk == k)
              EXPECT_GE(dq(kk * s.n + i, c), 0.0) << "dQtot_k/dq_{i,k}";
            else
              EXPECT_EQ(dq(kk * s.n + i, c), 0.0) << "component k sees only q_k";
          }
    }
    // And directly: raising any q_{i,k} never lowers Qtot_k.
    for (Eigen::Index r = 0; r < q.rows(); ++r) {
      Matrix<double> up = q;
      up.row(r).array() += 0.7;
      s.mixer.mix(ws, up, ev_up);
      const int k = static_cast<int>(r / s.n);
      for (Eigen::Index c = 0; c < s.N; ++c) EXPECT_GE(ev_up.qtot(k, c), ev.qtot(k, c));
    }
  }
}

TEST(RmsProp, MatchesTheFormula) {
  depaint::nn::RmsProp<double> opt(2, {0.1, 0.9, 1e-5});
  double p[2] = {1.0, -2.0};
  const double g1[2] = {0.5, -1.0}, g2[2] = {-0.2, 0.3};
  opt.step(p, g1);
  double v0 = 0.1 * 0.25, v1 = 0.1 * 1.0;
  EXPECT_NEAR(p[0], 1.0 - 0.1 * 0.5 / (std::sqrt(v0) + 1e-5), 1e-15);
  EXPECT_NEAR(p[1], -2.0 + 0.1 * 1.0 / (std::sqrt(v1) + 1e-5), 1e-15);
  const double q0 = p[0], q1 = p[1];
  opt.step(p, g2);
  v0 = 0.9 * v0 + 0.1 * 0.04;
  v1 = 0.9 * v1 + 0.1 * 0.09;
  EXPECT_NEAR(p[0], q0 + 0.1 * 0.2 / (std::sqrt(v0) + 1e-5), 1e-15);
  EXPECT_NEAR(p[1], q1 - 0.1 * 0.3 / (std::sqrt(v1) + 1e-5), 1e-15);
  EXPECT_EQ(opt.steps_taken(), 2);
}

}  // namespace
