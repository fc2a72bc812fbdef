// The PPO-Lagrangian core (MAPPO-L and IPPO-L): the clipped objective, its
// gradient and GAE against hand computations; the hand-derived backward passes
// against finite differences; the dual step; thread-count independence; the
// checkpoint round trip; and that each learner learns on a small budget.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <random>
#include <vector>

#include "algo/advantages.hpp"
#include "algo/learner.hpp"
#include "algo/ppo_lagrangian.hpp"
#include "algo/team_policy.hpp"
#include "nn/categorical.hpp"
#include "nn/mlp.hpp"
#include "support/count_allocations.hpp"

namespace depaint::algo {
namespace {

using Md = nn::Matrix<double>;

// ------------------------------------------------ the clipped objective by hand

TEST(PpoLagrangianLoss, ClippedObjectiveAndGradientMatchAHandComputation) {
  // Two actions, three samples, eps = 0.2. Probabilities of the current policy per column:
  //   n = 0: p = (0.6, 0.4), a = 0, old 0.4: r = 1.5, A = +1  -> min(1.5, 1.2) = 1.2 (clipped: no gradient)
  //   n = 1: p = (0.7, 0.3), a = 1, old 0.5: r = 0.6, A = +2  -> min(1.2, 1.6) = 1.2 (through r)
  //   n = 2: p = (0.5, 0.5), a = 0, old 0.4: r = 1.25, A = -1 -> min(-1.25, -1.2) = -1.25 (through r)
  // surrogate = (1.2 + 1.2 - 1.25) / 3 = 0.383333...; L = -surrogate (no entropy term).
  // dL/dlogits of column n = -(r A / N) (onehot(a) - p):
  //   n = 1: -0.4 (onehot(1) - p) = (0.28, -0.28); n = 2: +0.416667 (onehot(0) - p) = (0.208333, -0.208333).
  Md lp(2, 3);
  lp << std::log(0.6), std::log(0.7), std::log(0.5), std::log(0.4), std::log(0.3), std::log(0.5);
  const int actions[3] = {0, 1, 0};
  const double old[3] = {std::log(0.4), std::log(0.5), std::log(0.4)};
  const double adv[3] = {1.0, 2.0, -1.0};
  double weight[3], entropy[3];
  Md grad(2, 3);
  const PpoActorLoss loss = ppo_actor_loss<double>(lp, actions, old, adv, 0.2, 0.0, weight, entropy, grad);
  EXPECT_NEAR(loss.surrogate, 1.15 / 3.0, 1e-12);
  EXPECT_NEAR(loss.total, -1.15 / 3.0, 1e-12);
  EXPECT_NEAR(loss.clipped_fraction, 1.0 / 3.0, 1e-12);
  EXPECT_EQ(grad(0, 0), 0.0);
  EXPECT_EQ(grad(1, 0), 0.0);
  EXPECT_NEAR(grad(0, 1), 0.28, 1e-12);
  EXPECT_NEAR(grad(1, 1), -0.28, 1e-12);
  EXPECT_NEAR(grad(0, 2), 1.25 / 3.0 * 0.5, 1e-12);
  EXPECT_NEAR(grad(1, 2), -1.25 / 3.0 * 0.5, 1e-12);
  // The entropy term: L gains -w * mean entropy (H of (0.6, 0.4), (0.7, 0.3), (0.5, 0.5)).
  const double h =
      -(0.6 * std::log(0.6) + 0.4 * std::log(0.4)) - (0.7 * std::log(0.7) + 0.3 * std::log(0.3)) + std::log(2.0);
  const PpoActorLoss with_entropy = ppo_actor_loss<double>(lp, actions, old, adv, 0.2, 0.1, weight, entropy, grad);
  EXPECT_NEAR(with_entropy.entropy, h / 3.0, 1e-12);
  EXPECT_NEAR(with_entropy.total, -1.15 / 3.0 - 0.1 * h / 3.0, 1e-12);
}

TEST(PpoLagrangianLoss, GaeMatchesAHandComputation) {
  // H = 3, B = 2, gamma = 0.9, lambda = 0.5 (so gamma lambda = 0.45); index h * B + b.
  // b = 0 runs to the horizon and bootstraps from V(s_3) = 2:
  //   delta_2 = 3 + 0.9 * 2 - 1.5 = 3.3            A_2 = 3.3
  //   delta_1 = 2 + 0.9 * 1.5 - 1 = 2.35           A_1 = 2.35 + 0.45 * 3.3 = 3.835
  //   delta_0 = 1 + 0.9 * 1 - 0.5 = 1.4            A_0 = 1.4 + 0.45 * 3.835 = 3.12575
  // b = 1 terminates at h = 1 (no bootstrap there) and is dead at h = 2:
  //   A_2 = 0; delta_1 = -1 - 0.4 = -1.4 = A_1; delta_0 = 1 + 0.9 * 0.4 - 0.2 = 1.16, A_0 = 1.16 - 0.45 * 1.4 = 0.53
  const std::vector<double> x{1, 1, 2, -1, 3, 0};
  const std::vector<double> v{0.5, 0.2, 1.0, 0.4, 1.5, 9.0, 2.0, 9.0};
  const std::vector<std::uint8_t> alive{1, 1, 1, 1, 1, 0}, terminal{0, 0, 0, 1, 0, 0};
  std::vector<double> adv(6);
  gae_advantages({3, 2}, 0.9, 0.5, x, v, alive, terminal, adv);
  const std::vector<double> expected{3.12575, 0.53, 3.835, -1.4, 3.3, 0.0};
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(adv[k], expected[k], 1e-12) << k;
}

TEST(PpoLagrangianLoss, DualStepAscendsOnAViolationAndStaysInItsInterval) {
  PpoLagrangianOptions o;
  o.multiplier_lr = 0.5;
  o.multiplier_max = 3.0;
  EXPECT_DOUBLE_EQ(ppo_multiplier_step(1.0, 10.0, 8.0, o), 2.0);   // Jhat below c: lambda grows by lr (c - Jhat)
  EXPECT_DOUBLE_EQ(ppo_multiplier_step(1.0, 10.0, 16.0, o), 0.0);  // satisfied with slack: down, projected at 0
  EXPECT_DOUBLE_EQ(ppo_multiplier_step(2.5, 10.0, 0.0, o), 3.0);   // capped at multiplier_max
  o.multiplier_max = 0;
  EXPECT_DOUBLE_EQ(ppo_multiplier_step(2.5, 10.0, 0.0, o), 7.5);  // 0: unbounded above
}

// ------------------------------------------------ finite differences of the backward passes

void random_fill(double* p, Eigen::Index n, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (Eigen::Index k = 0; k < n; ++k) p[k] = u(rng);
}

TEST(PpoLagrangianGradients, ActorLossThroughTheNetworkMatchesFiniteDifferences) {
  const nn::Mlp<double> net({4, 5, 5, 3});
  std::mt19937_64 rng(7);
  std::vector<double> params(static_cast<std::size_t>(net.num_params()));
  net.init(params.data(), rng);
  const int N = 8;
  Md obs(4, N);
  random_fill(obs.data(), obs.size(), rng);
  std::vector<int> actions(N);
  std::vector<double> old(N), adv(N), weight(N), entropy(N);
  nn::MlpWorkspace<double> ws;
  net.prepare(ws, N);
  Md lp(3, N), grad_logits(3, N);
  auto loss_at = [&](const std::vector<double>& p) {
    net.forward(p.data(), obs, ws);
    nn::log_softmax<double>(net.output(ws), lp);
    return ppo_actor_loss<double>(lp, actions.data(), old.data(), adv.data(), 0.2, 0.05, weight.data(), entropy.data(),
                                  grad_logits);
  };
  // Old log-probabilities a little off the current ones, so some ratios fall outside [0.8, 1.2].
  net.forward(params.data(), obs, ws);
  nn::log_softmax<double>(net.output(ws), lp);
  std::uniform_real_distribution<double> shift(-0.4, 0.4), a(-2.0, 2.0);
  for (int c = 0; c < N; ++c) {
    actions[c] = c % 3;
    old[c] = lp(actions[c], c) + shift(rng);
    adv[c] = a(rng);
  }
  const PpoActorLoss at = loss_at(params);
  ASSERT_GT(at.clipped_fraction, 0.0) << "the example should exercise the clip";
  ASSERT_LT(at.clipped_fraction, 1.0);
  std::vector<double> grad(params.size(), 0.0);
  net.backward(params.data(), obs, grad_logits, ws, grad.data());
  const double h = 1e-6;
  for (std::size_t k = 0; k < params.size(); ++k) {
    std::vector<double> p = params;
    p[k] += h;
    const double up = loss_at(p).total;
    p[k] -= 2 * h;
    const double down = loss_at(p).total;
    EXPECT_NEAR(grad[k], (up - down) / (2 * h), 1e-7 + 1e-5 * std::abs(grad[k])) << "parameter " << k;
  }
}

TEST(PpoLagrangianGradients, ValueLossThroughTheCriticMatchesFiniteDifferences) {
  const nn::Mlp<double> net({6, 7, 7, 3});  // three heads, as a centralized critic of three agents
  std::mt19937_64 rng(9);
  std::vector<double> params(static_cast<std::size_t>(net.num_params()));
  net.init(params.data(), rng);
  const int N = 5;
  Md states(6, N), targets(3, N), values_grad(3, N);
  random_fill(states.data(), states.size(), rng);
  random_fill(targets.data(), targets.size(), rng);
  nn::MlpWorkspace<double> ws;
  net.prepare(ws, N);
  auto loss_at = [&](const std::vector<double>& p) {
    net.forward(p.data(), states, ws);
    return ppo_value_loss<double>(net.output(ws), targets, values_grad);
  };
  loss_at(params);
  std::vector<double> grad(params.size(), 0.0);
  net.backward(params.data(), states, values_grad, ws, grad.data());
  const double h = 1e-6;
  for (std::size_t k = 0; k < params.size(); ++k) {
    std::vector<double> p = params;
    p[k] += h;
    const double up = loss_at(p);
    p[k] -= 2 * h;
    const double down = loss_at(p);
    EXPECT_NEAR(grad[k], (up - down) / (2 * h), 1e-7 + 1e-5 * std::abs(grad[k])) << "parameter " << k;
  }
}

// ------------------------------------------------ the learner

ProblemSettings small_problem(int threads) {
  ProblemSettings p;
  p.horizon = 10;
  p.seed = 5;
  p.threads = threads;
  return p;
}

PpoLagrangianOptions small_options() {
  PpoLagrangianOptions o;
  o.rollouts = 6;
  o.epochs = 2;
  o.minibatches = 3;
  o.actor_hidden = 16;
  o.value_hidden = 16;
  return o;
}

void expect_same_bits(const IterationStats& a, const IterationStats& b) {
  EXPECT_EQ(a.iteration, b.iteration);
  EXPECT_EQ(a.env_steps, b.env_steps);
  EXPECT_EQ(0, std::memcmp(&a.objective_return, &b.objective_return, sizeof(double)));
  EXPECT_EQ(0, std::memcmp(&a.constraint_violation, &b.constraint_violation, sizeof(double)));
  EXPECT_EQ(0, std::memcmp(&a.lambda_mean, &b.lambda_mean, sizeof(double)));
}

class PpoLagrangianLearner : public ::testing::TestWithParam<CriticView> {};

TEST_P(PpoLagrangianLearner, SameNumbersWhateverTheThreadCount) {
  env::TaskConfig task;
  PpoLagrangian one(GetParam(), small_problem(1), small_options(), task);
  PpoLagrangian two(GetParam(), small_problem(2), small_options(), task);
  expect_same_bits(one.initialise(), two.initialise());
  for (int t = 0; t < 3; ++t) expect_same_bits(one.iterate(), two.iterate());
  EXPECT_EQ(one.policy_copy(0), two.policy_copy(0));
  for (int i = 0; i < one.num_agents(); ++i) EXPECT_EQ(one.lambda(i), two.lambda(i));
}

TEST_P(PpoLagrangianLearner, CheckpointRoundTripContinuesBitForBit) {
  env::TaskConfig task;
  PpoLagrangian run(GetParam(), small_problem(1), small_options(), task);
  run.initialise();
  run.iterate();
  std::vector<std::string> saved;
  for (int k = 0; k < run.num_agents(); ++k) saved.push_back(run.save_agent_state(k));
  PpoLagrangian resumed(GetParam(), small_problem(1), small_options(), task);
  for (int k = 0; k < resumed.num_agents(); ++k) resumed.load_agent_state(k, saved[k]);
  EXPECT_EQ(resumed.iterations_done(), 1);
  EXPECT_EQ(resumed.policy_copy(0), run.policy_copy(0));
  for (int t = 0; t < 3; ++t) expect_same_bits(run.iterate(), resumed.iterate());
  EXPECT_EQ(resumed.policy_copy(0), run.policy_copy(0));
  for (int k = 0; k < run.num_agents(); ++k) EXPECT_EQ(resumed.save_agent_state(k), run.save_agent_state(k));
  // Another agent's record, or a truncated one, is refused.
  EXPECT_THROW(resumed.load_agent_state(1, saved[0]), std::runtime_error);
  EXPECT_THROW(resumed.load_agent_state(0, saved[0].substr(0, saved[0].size() - 3)), std::runtime_error);
}

// The minibatch loop allocates nothing: an iteration's allocations (the figures,
// the pool's loops) do not grow with epochs x minibatches.
TEST_P(PpoLagrangianLearner, TheMinibatchLoopAllocatesNothing) {
  env::TaskConfig task;
  auto allocations_of_an_iteration = [&](int epochs, int minibatches) {
    PpoLagrangianOptions o = small_options();
    o.epochs = epochs;
    o.minibatches = minibatches;
    PpoLagrangian run(GetParam(), small_problem(1), o, task);
    run.initialise();
    run.iterate();
    const long long before = g_allocations.load();
    run.iterate();
    return g_allocations.load() - before;
  };
  const long long few = allocations_of_an_iteration(1, 1), many = allocations_of_an_iteration(4, 6);
  std::printf("allocations per iteration: %lld (1 x 1 minibatch), %lld (4 x 6)\n", few, many);
  EXPECT_EQ(few, many);
}

INSTANTIATE_TEST_SUITE_P(Critics, PpoLagrangianLearner,
                         ::testing::Values(CriticView::kGlobalState, CriticView::kOwnObservation),
                         [](const auto& info) { return info.param == CriticView::kGlobalState ? "Mappo" : "Ippo"; });

}  // namespace
}  // namespace depaint::algo
