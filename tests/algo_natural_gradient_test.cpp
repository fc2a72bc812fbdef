// The Fisher-vector products of algo/natural_gradient.hpp against finite differences and an
// explicitly formed Fisher on a tiny network, and the damped conjugate-gradient solve against a
// direct solve; the float version used in training against the double one; no allocation.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Cholesky>

#include "algo/natural_gradient.hpp"
#include "nn/mlp.hpp"
#include "support/count_allocations.hpp"

namespace depaint::algo {
namespace {

using MatrixXd = Eigen::MatrixXd;
using VectorXd = Eigen::VectorXd;

struct Tiny {
  nn::Mlp<double> net{{3, 5, 4, 3}};  // two ReLU layers, three actions: P = 59
  VectorXd theta, v;
  MatrixXd states;
  std::vector<std::uint8_t> alive{1, 1, 0, 1, 1, 1, 1};  // one dead column: it must not count
  Tiny() {
    std::mt19937_64 rng(5);
    theta.resize(net.num_params());
    net.init(theta.data(), rng);
    theta *= 2.0;  // larger logits: probabilities away from uniform
    std::normal_distribution<double> normal;
    v = VectorXd::NullaryExpr(net.num_params(), [&] { return normal(rng); });
    states = MatrixXd::NullaryExpr(3, static_cast<Eigen::Index>(alive.size()), [&] { return normal(rng); });
  }
  MatrixXd logits(const VectorXd& at) const {
    nn::MlpWorkspace<double> ws;
    net.prepare(ws, states.cols());
    net.forward(at.data(), states, ws);
    return net.output(ws);
  }
  MatrixXd log_softmax(const VectorXd& at) const {
    MatrixXd z = logits(at);
    for (Eigen::Index k = 0; k < z.cols(); ++k) {
      const double m = z.col(k).maxCoeff();
      const double lse = m + std::log((z.col(k).array() - m).exp().sum());
      z.col(k).array() -= lse;
    }
    return z;
  }
  // F = (1/N) sum_(k alive) sum_a pi(a|s_k) grad log pi(a|s_k) grad log pi(a|s_k)^T, the
  // definition, with every score vector from central differences.
  MatrixXd explicit_fisher() const {
    const Eigen::Index p = net.num_params(), cols = states.cols();
    const double h = 1e-6;
    std::vector<MatrixXd> dlogp(p);  // dlogp[i](a, k) = d log pi(a|s_k) / d theta_i
    for (Eigen::Index i = 0; i < p; ++i) {
      VectorXd plus = theta, minus = theta;
      plus[i] += h, minus[i] -= h;
      dlogp[i] = (log_softmax(plus) - log_softmax(minus)) / (2 * h);
    }
    const MatrixXd logp = log_softmax(theta);
    MatrixXd f = MatrixXd::Zero(p, p);
    double alive_count = 0;
    for (Eigen::Index k = 0; k < cols; ++k) {
      if (!alive[k]) continue;
      alive_count += 1;
      for (Eigen::Index a = 0; a < logp.rows(); ++a) {
        VectorXd score(p);
        for (Eigen::Index i = 0; i < p; ++i) score[i] = dlogp[i](a, k);
        f += std::exp(logp(a, k)) * score * score.transpose();
      }
    }
    return f / alive_count;
  }
};

TEST(NaturalGradient, LogitsTangentIsTheDirectionalDerivative) {
  Tiny t;
  MemberFisher<double> fisher(t.net, t.states.cols());
  fisher.linearise(t.theta.data(), t.states, t.alive.data());
  VectorXd out(t.net.num_params());
  fisher.product(t.theta.data(), t.states, t.v.data(), out.data());
  const double h = 1e-6;
  const MatrixXd fd = (t.logits(t.theta + h * t.v) - t.logits(t.theta - h * t.v)) / (2 * h);
  const MatrixXd jv = fisher.logits_tangent();
  ASSERT_EQ(jv.rows(), fd.rows());
  ASSERT_EQ(jv.cols(), fd.cols());
  EXPECT_LT((jv - fd).norm(), 1e-7 * (1 + fd.norm())) << jv << "\n\n" << fd;
  EXPECT_GT(fd.norm(), 0.1);  // not a trivially zero direction
}

TEST(NaturalGradient, FisherVectorProductMatchesTheExplicitFisher) {
  Tiny t;
  const MatrixXd f = t.explicit_fisher();
  MemberFisher<double> fisher(t.net, t.states.cols());
  fisher.linearise(t.theta.data(), t.states, t.alive.data());
  VectorXd out(t.net.num_params());
  fisher.product(t.theta.data(), t.states, t.v.data(), out.data());
  const VectorXd expected = f * t.v;
  EXPECT_LT((out - expected).norm(), 1e-6 * expected.norm()) << (out - expected).norm() << " of " << expected.norm();
  EXPECT_GT(expected.norm(), 1e-3);
  // A second product at the same point (the backward pass reuses the forward's activations).
  VectorXd w = VectorXd::LinSpaced(t.net.num_params(), -1.0, 2.0);
  fisher.product(t.theta.data(), t.states, w.data(), out.data());
  EXPECT_LT((out - f * w).norm(), 1e-6 * (f * w).norm());
  // The dead column counts for nothing: marking it alive changes the product.
  MemberFisher<double> all_alive(t.net, t.states.cols());
  all_alive.linearise(t.theta.data(), t.states, nullptr);
  all_alive.product(t.theta.data(), t.states, w.data(), out.data());
  EXPECT_GT((out - f * w).norm(), 1e-4 * (f * w).norm());
}

TEST(NaturalGradient, ConjugateGradientSolvesTheDampedSystem) {
  Tiny t;
  const Eigen::Index p = t.net.num_params();
  const double damping = 0.05;
  const MatrixXd a = t.explicit_fisher() + damping * MatrixXd::Identity(p, p);
  const VectorXd g = t.v;
  const VectorXd exact = a.ldlt().solve(g);
  MemberFisher<double> fisher(t.net, t.states.cols());
  fisher.linearise(t.theta.data(), t.states, t.alive.data());
  ConjugateGradientScratch<double> scratch(p);
  VectorXd s(p);
  // Enough iterations: the solve is exact (CG ends in at most P steps in exact arithmetic).
  const double gs =
      damped_fisher_solve<double>(fisher, t.theta.data(), t.states, g.data(), s.data(), damping, 3 * p, scratch);
  EXPECT_LT((s - exact).norm(), 1e-6 * exact.norm());
  EXPECT_NEAR(gs, g.dot(exact), 1e-6 * g.dot(exact));
  // Few iterations: the error in the A-norm never grows, and g^T s > 0 throughout.
  double last = std::sqrt(exact.dot(a * exact));  // the error of s = 0
  for (int iters = 1; iters <= 12; ++iters) {
    const double gs_i =
        damped_fisher_solve<double>(fisher, t.theta.data(), t.states, g.data(), s.data(), damping, iters, scratch);
    const VectorXd e = s - exact;
    const double err = std::sqrt(e.dot(a * e));
    EXPECT_LE(err, last * (1 + 1e-9)) << iters;
    EXPECT_GT(gs_i, 0.0);
    last = err;
  }
  EXPECT_LT(last, 0.5 * std::sqrt(exact.dot(a * exact)));
}

// The Fisher is the KL's curvature: a trust-region step alpha s, alpha = sqrt(2 delta / g^T s), moves
// the policy by KL ~ 0.5 alpha^2 s^T F s <= delta (a CG iterate has s^T (F + damping I) s = g^T s).
TEST(NaturalGradient, TrustRegionStepHasTheIntendedKl) {
  Tiny t;
  const Eigen::Index p = t.net.num_params();
  const double damping = 1e-3, delta = 1e-8;  // a small step: the quadratic model must hold
  const MatrixXd f = t.explicit_fisher();
  MemberFisher<double> fisher(t.net, t.states.cols());
  fisher.linearise(t.theta.data(), t.states, t.alive.data());
  ConjugateGradientScratch<double> scratch(p);
  VectorXd s(p);
  const double gs =
      damped_fisher_solve<double>(fisher, t.theta.data(), t.states, t.v.data(), s.data(), damping, 5, scratch);
  EXPECT_NEAR(s.dot(f * s) + damping * s.dot(s), gs, 1e-9 * gs);  // Galerkin: r is orthogonal to s
  const VectorXd step = std::sqrt(2 * delta / gs) * s;
  const double model = 0.5 * step.dot(f * step);
  EXPECT_LE(model, delta * (1 + 1e-9));  // damping only shortens the step
  EXPECT_GT(model, 0.0);
  const MatrixXd l0 = t.log_softmax(t.theta), l1 = t.log_softmax(t.theta + step);
  double kl = 0, alive = 0;
  for (Eigen::Index k = 0; k < l0.cols(); ++k) {
    if (!t.alive[k]) continue;
    alive += 1;
    kl += (l0.col(k).array().exp() * (l0.col(k) - l1.col(k)).array()).sum();
  }
  kl /= alive;
  EXPECT_NEAR(kl, model, 0.05 * model) << kl << " vs " << model;
}

TEST(NaturalGradient, FloatAgreesWithDoubleAndAllocatesNothing) {
  Tiny t;
  const Eigen::Index p = t.net.num_params();
  nn::Mlp<float> net_f(t.net.sizes());
  const Eigen::VectorXf theta = t.theta.cast<float>(), v = t.v.cast<float>();
  const Eigen::MatrixXf states = t.states.cast<float>();
  MemberFisher<double> fd(t.net, t.states.cols());
  MemberFisher<float> ff(net_f, t.states.cols());
  ConjugateGradientScratch<double> sd(p);
  ConjugateGradientScratch<float> sf(p);
  VectorXd s_d(p);
  Eigen::VectorXf s_f(p);
  fd.linearise(t.theta.data(), t.states, t.alive.data());
  damped_fisher_solve<double>(fd, t.theta.data(), t.states, t.v.data(), s_d.data(), 0.05, 10, sd);
  const long long before = g_allocations.load();
  ff.linearise(theta.data(), states, t.alive.data());
  const double gs = damped_fisher_solve<float>(ff, theta.data(), states, v.data(), s_f.data(), 0.05, 10, sf);
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_LT((s_f.cast<double>() - s_d).norm(), 1e-3 * s_d.norm());
  EXPECT_NEAR(gs, t.v.dot(s_d), 1e-3 * t.v.dot(s_d));
}

}  // namespace
}  // namespace depaint::algo
