// log_softmax and the weighted log-probability gradient: agreement with the
// textbook formulas, stability for huge logits, and finite differences.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "nn/categorical.hpp"

namespace {

template <typename T>
using M = Eigen::Matrix<T, -1, -1>;
using depaint::nn::log_softmax;
using depaint::nn::weighted_log_prob_grad;

TEST(LogSoftmax, MatchesNaiveFormulaAndNormalises) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> nd(0.0, 3.0);
  M<double> z(5, 7);
  for (Eigen::Index i = 0; i < z.size(); ++i) z.data()[i] = nd(rng);
  M<double> lp(5, 7);
  log_softmax<double>(z, lp);
  for (Eigen::Index n = 0; n < z.cols(); ++n) {
    const double s = z.col(n).array().exp().sum();
    for (Eigen::Index a = 0; a < z.rows(); ++a) EXPECT_NEAR(lp(a, n), z(a, n) - std::log(s), 1e-12);
    EXPECT_NEAR(lp.col(n).array().exp().sum(), 1.0, 1e-12);
  }
}

template <typename T>
void check_huge_logits() {
  // Columns: one dominant +1e4; mixed +-1e4 ties; all -1e4 (uniform).
  M<T> z(3, 3);
  z << T(1e4), T(1e4), T(-1e4), T(0), T(-1e4), T(-1e4), T(-1e4), T(1e4), T(-1e4);
  M<T> lp(3, 3);
  log_softmax<T>(z, lp);
  EXPECT_TRUE(lp.allFinite());
  for (Eigen::Index n = 0; n < 3; ++n) {
    EXPECT_NEAR(double(lp.col(n).array().exp().sum()), 1.0, 1e-6) << "column " << n;
  }
  EXPECT_NEAR(double(lp(0, 0)), 0.0, 1e-6);
  EXPECT_NEAR(double(lp(1, 0)), -1e4, 1e-2);
  EXPECT_NEAR(double(lp(2, 0)), -2e4, 1e-2);
  EXPECT_NEAR(double(lp(0, 1)), -std::log(2.0), 1e-6);
  EXPECT_NEAR(double(lp(2, 1)), -std::log(2.0), 1e-6);
  for (Eigen::Index a = 0; a < 3; ++a) EXPECT_NEAR(double(lp(a, 2)), -std::log(3.0), 1e-6);
  // The gradient built from these log-probs must be finite too.
  const int actions[3] = {2, 0, 1};
  const T w[3] = {T(1), T(-2), T(0.5)};
  M<T> g(3, 3);
  weighted_log_prob_grad<T>(lp, actions, 1, w, g);
  EXPECT_TRUE(g.allFinite());
}

TEST(LogSoftmax, StableForHugeLogitsFloat) { check_huge_logits<float>(); }
TEST(LogSoftmax, StableForHugeLogitsDouble) { check_huge_logits<double>(); }

TEST(LogSoftmax, InPlaceAndBlocks) {
  M<float> z(4, 6);
  z.setRandom();
  z *= 10.0f;
  M<float> ref(4, 6);
  log_softmax<float>(z, ref);
  M<float> inplace = z;
  log_softmax<float>(inplace, inplace);  // aliasing is allowed
  EXPECT_EQ(inplace, ref);
  // Column blocks (e.g. the leading block of a workspace) work without copies.
  M<float> out = M<float>::Zero(4, 10);
  log_softmax<float>(z.leftCols(3), out.leftCols(3));
  EXPECT_EQ(M<float>(out.leftCols(3)), M<float>(ref.leftCols(3)));
  EXPECT_TRUE((out.rightCols(7).array() == 0.0f).all());
  EXPECT_THROW(log_softmax<float>(z, out), std::invalid_argument);
}

TEST(WeightedLogProbGrad, MatchesFormulaWithStride) {
  // Joint actions of 3 agents for 4 samples, row-major (sample n, agent j).
  const int joint[4 * 3] = {0, 4, 1, 2, 3, 3, 1, 0, 0, 4, 2, 2};
  const int j = 1;
  const double w[4] = {0.5, -1.0, 2.0, 0.0};
  M<double> z(5, 4);
  z.setRandom();
  M<double> lp(5, 4), g(5, 4);
  log_softmax<double>(z, lp);
  weighted_log_prob_grad<double>(lp, joint + j, 3, w, g);
  for (int n = 0; n < 4; ++n) {
    for (int a = 0; a < 5; ++a) {
      const double onehot = (a == joint[n * 3 + j]) ? 1.0 : 0.0;
      EXPECT_NEAR(g(a, n), w[n] * (onehot - std::exp(lp(a, n))), 1e-15);
    }
    EXPECT_NEAR(g.col(n).sum(), 0.0, 1e-14);  // softmax gradient sums to zero
  }
  EXPECT_TRUE((g.col(3).array() == 0.0).all());  // zero weight, zero gradient
}

TEST(WeightedLogProbGrad, MatchesFiniteDifferences) {
  std::mt19937_64 rng(2);
  std::normal_distribution<double> nd(0.0, 2.0);
  const int A = 5, N = 6;
  M<double> z(A, N);
  for (Eigen::Index i = 0; i < z.size(); ++i) z.data()[i] = nd(rng);
  std::vector<int> actions(N);
  std::vector<double> w(N);
  for (int n = 0; n < N; ++n) {
    actions[n] = static_cast<int>(rng() % A);
    w[n] = nd(rng);
  }
  auto loss = [&](const M<double>& logits) {
    M<double> lp(A, N);
    log_softmax<double>(logits, lp);
    double L = 0;
    for (int n = 0; n < N; ++n) L += w[n] * lp(actions[n], n);
    return L;
  };
  M<double> lp(A, N), g(A, N);
  log_softmax<double>(z, lp);
  weighted_log_prob_grad<double>(lp, actions.data(), 1, w.data(), g);
  const double eps = 1e-6;
  for (Eigen::Index i = 0; i < z.size(); ++i) {
    M<double> zp = z, zm = z;
    zp.data()[i] += eps;
    zm.data()[i] -= eps;
    const double fd = (loss(zp) - loss(zm)) / (2 * eps);
    EXPECT_LT(std::abs(fd - g.data()[i]) / std::max({std::abs(fd), std::abs(g.data()[i]), 1e-2}), 1e-6);
  }
}

TEST(WeightedEntropyGrad, AddsTheFiniteDifferenceGradientOfTheWeightedEntropy) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> nd(0.0, 2.0);
  const int A = 5, N = 7;
  M<double> z(A, N);
  for (Eigen::Index i = 0; i < z.size(); ++i) z.data()[i] = nd(rng);
  std::vector<double> w(N);
  for (int n = 0; n < N; ++n) w[n] = n == 3 ? 0.0 : nd(rng);  // a zero weight is skipped
  auto loss = [&](const M<double>& logits) {
    M<double> lp(A, N);
    log_softmax<double>(logits, lp);
    double L = 0;
    for (int n = 0; n < N; ++n)
      for (int a = 0; a < A; ++a) L -= w[n] * std::exp(lp(a, n)) * lp(a, n);
    return L;
  };
  M<double> lp(A, N);
  log_softmax<double>(z, lp);
  M<double> g = M<double>::Constant(A, N, 0.25);  // it adds to what is there
  depaint::nn::add_weighted_entropy_grad<double>(lp, w.data(), g);
  const double eps = 1e-6;
  for (Eigen::Index i = 0; i < z.size(); ++i) {
    M<double> zp = z, zm = z;
    zp.data()[i] += eps;
    zm.data()[i] -= eps;
    const double fd = (loss(zp) - loss(zm)) / (2 * eps);
    const double got = g.data()[i] - 0.25;
    EXPECT_LT(std::abs(fd - got) / std::max({std::abs(fd), std::abs(got), 1e-2}), 1e-6) << i;
  }
  for (int a = 0; a < A; ++a) EXPECT_EQ(g(a, 3), 0.25);
}

TEST(WeightedLogProbGrad, RejectsOutOfRangeAction) {
  M<float> lp = M<float>::Constant(3, 2, std::log(1.0f / 3.0f));
  M<float> g(3, 2);
  const float w[2] = {1.0f, 1.0f};
  const int bad_hi[2] = {0, 3};
  const int bad_lo[2] = {-1, 0};
  EXPECT_THROW(weighted_log_prob_grad<float>(lp, bad_hi, 1, w, g), std::out_of_range);
  EXPECT_THROW(weighted_log_prob_grad<float>(lp, bad_lo, 1, w, g), std::out_of_range);
}

}  // namespace
