// Advantage estimators against values worked out by hand.
#include <gtest/gtest.h>

#include <vector>

#include "algo/advantages.hpp"

namespace depaint::algo {
namespace {

// H = 3, B = 2, time-major index h * 2 + b.
constexpr BatchShape kShape{3, 2};

TEST(Advantages, ReinforceIsRewardToGoMinusBaseline) {
  const double g = 0.5;
  // trajectory 0: x = 1, 2, 3 (all alive); trajectory 1: x = 4, 5, (ended after step 1)
  const std::vector<double> x = {1, 4, 2, 5, 3, 0};
  const std::vector<std::uint8_t> alive = {1, 1, 1, 1, 1, 0};
  const std::vector<double> values = {0.5, 1, 0.25, 0, 0, 0, 100, 100};  // (H+1)*B
  std::vector<double> adv(6, -1);
  reinforce_advantages(kShape, g, x, values, alive, adv);
  // traj 0: G2 = 3, G1 = 2 + 0.5*3 = 3.5, G0 = 1 + 0.5*3.5 = 2.75
  EXPECT_DOUBLE_EQ(adv[4], 3.0 - 0.0);
  EXPECT_DOUBLE_EQ(adv[2], 3.5 - 0.25);
  EXPECT_DOUBLE_EQ(adv[0], 2.75 - 0.5);
  // traj 1: G1 = 5, G0 = 4 + 2.5 = 6.5; the dead step has zero advantage
  EXPECT_DOUBLE_EQ(adv[3], 5.0 - 0.0);
  EXPECT_DOUBLE_EQ(adv[1], 6.5 - 1.0);
  EXPECT_DOUBLE_EQ(adv[5], 0.0);
}

TEST(Advantages, GaeBootstrapsTruncationButNotTermination) {
  const double g = 0.5, lam = 0.5;
  const std::vector<double> x = {1, 4, 2, 5, 3, 0};
  const std::vector<std::uint8_t> alive = {1, 1, 1, 1, 1, 0};
  const std::vector<std::uint8_t> terminal = {0, 0, 0, 1, 0, 0};
  const std::vector<double> values = {0.5, 1, 0.25, 2, 1, 7, 8, 9};
  std::vector<double> adv(6);
  gae_advantages(kShape, g, lam, x, values, alive, terminal, adv);
  // traj 0 (truncated at H): d2 = 3 + 0.5*8 - 1 = 6; d1 = 2 + 0.5*1 - 0.25 = 2.25;
  // d0 = 1 + 0.5*0.25 - 0.5 = 0.625. A2 = 6, A1 = 2.25 + 0.25*6 = 3.75, A0 = 0.625 + 0.25*3.75
  EXPECT_DOUBLE_EQ(adv[4], 6.0);
  EXPECT_DOUBLE_EQ(adv[2], 3.75);
  EXPECT_DOUBLE_EQ(adv[0], 0.625 + 0.25 * 3.75);
  // traj 1 terminates at step 1: d1 = 5 - 2 = 3 (no bootstrap), d0 = 4 + 0.5*2 - 1 = 4
  EXPECT_DOUBLE_EQ(adv[3], 3.0);
  EXPECT_DOUBLE_EQ(adv[1], 4.0 + 0.25 * 3.0);
  EXPECT_DOUBLE_EQ(adv[5], 0.0);
}

TEST(Advantages, GaeWithLambdaOneAndZeroValuesEqualsRewardToGoOnTerminatedEpisodes) {
  const BatchShape shape{3, 1};
  const std::vector<double> x = {1, 2, 3};
  const std::vector<std::uint8_t> alive = {1, 1, 1}, terminal = {0, 0, 1};
  const std::vector<double> values(4, 0.0);
  std::vector<double> gae(3), rtg(3);
  gae_advantages(shape, 0.9, 1.0, x, values, alive, terminal, gae);
  reinforce_advantages(shape, 0.9, x, values, alive, rtg);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(gae[k], rtg[k], 1e-12);
}

TEST(Advantages, Td0TargetsAndDiscountedReturns) {
  const double g = 0.5;
  const std::vector<double> x = {1, 4, 2, 5, 3, 0};
  const std::vector<std::uint8_t> alive = {1, 1, 1, 1, 1, 0};
  const std::vector<std::uint8_t> terminal = {0, 0, 0, 1, 0, 0};
  const std::vector<double> values = {0.5, 1, 0.25, 2, 1, 7, 8, 9};
  std::vector<double> targets(6);
  td0_targets(kShape, g, x, values, terminal, true, targets);
  EXPECT_DOUBLE_EQ(targets[0], 1 + 0.5 * 0.25);
  EXPECT_DOUBLE_EQ(targets[3], 5.0);  // terminal: no bootstrap
  EXPECT_DOUBLE_EQ(targets[4], 3 + 0.5 * 8);
  td0_targets(kShape, g, x, values, terminal, false, targets);
  EXPECT_DOUBLE_EQ(targets[0], 1 + 0.5 * 0.25);  // inside the horizon: unchanged
  EXPECT_DOUBLE_EQ(targets[4], 3.0);             // the horizon is an end
  std::vector<double> returns(2);
  discounted_returns(kShape, g, x, alive, returns);
  EXPECT_DOUBLE_EQ(returns[0], 1 + 0.5 * 2 + 0.25 * 3);
  EXPECT_DOUBLE_EQ(returns[1], 4 + 0.5 * 5);
}

}  // namespace
}  // namespace depaint::algo
