// CMIX: the loss gradient (agent Q networks through the mixer, TD and gap terms)
// against central finite differences in double, the TD weighting, the gap loss,
// epsilon schedule, reward vector, max-min action choice, replay wrap-around,
// determinism, and a small learning run on cooperative navigation.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>

#include "algo/cmix.hpp"
#include "env/registry.hpp"

namespace {

using depaint::algo::Cmix;
using depaint::algo::CmixBatch;
using depaint::algo::CmixModel;
using depaint::algo::CmixOptions;
using depaint::algo::CmixScratch;
using depaint::nn::Matrix;
using depaint::nn::Vector;

constexpr int kA = depaint::env::kParticleActions;

// n agents of a particle-world layout: agent i observes rows 4i..4i+3 of a 4n-number state.
depaint::env::TaskShape particle_shape(int n) {
  depaint::env::TaskShape s;
  s.num_agents = n;
  s.state_dim = 4 * n;
  s.agent_types.assign(static_cast<std::size_t>(n), "agent");
  s.num_actions = kA;
  s.local_observation = depaint::env::consecutive_slices(n, 4);
  return s;
}

struct LossCase {
  int n = 3;
  Eigen::Index N = 5;
  CmixOptions options;
  CmixModel<double> model;
  Vector<double> params;
  CmixBatch<double> batch;
  explicit LossCase(std::uint64_t seed, CmixOptions o = small_options()) : options(o), model(particle_shape(3), o) {
    std::mt19937_64 rng(seed);
    params.resize(model.num_params());
    model.init(params.data(), rng);
    std::normal_distribution<double> nd(0.0, 1.0);
    batch.states.resize(12, N);
    for (Eigen::Index c = 0; c < N; ++c)
      for (int r = 0; r < 12; ++r) batch.states(r, c) = nd(rng);
    for (int j = 0; j < N * n; ++j) {
      batch.actions.push_back(static_cast<int>(rng() % kA));
      batch.random_actions.push_back(static_cast<int>(rng() % kA));
    }
    batch.targets.resize(model.num_components(), N);
    for (Eigen::Index c = 0; c < N; ++c)
      for (int k = 0; k < model.num_components(); ++k) batch.targets(k, c) = nd(rng);
  }
  static CmixOptions small_options() {
    CmixOptions o;
    o.hidden = 6;
    o.mixer_embed = 4;
    o.hyper_hidden = 5;
    return o;
  }
  depaint::algo::CmixLoss loss(const Vector<double>& p, double alpha, double beta, Vector<double>* grad) const {
    CmixScratch<double> s;
    model.prepare(s, N);
    Vector<double> g = Vector<double>::Zero(p.size());
    const auto l = model.loss_and_grad(p.data(), batch, alpha, beta, s, g.data());
    if (grad) *grad = g;
    return l;
  }
  // Qtot_k(s, a) of the taken actions.
  Matrix<double> qtot_taken() const {
    CmixScratch<double> s;
    model.prepare(s, N);
    Vector<double> g = Vector<double>::Zero(params.size());
    model.loss_and_grad(params.data(), batch, 1.0, 0.0, s, g.data());
    return s.eval_taken.qtot.leftCols(N);
  }
};

double worst_fd_error(const LossCase& lc, double alpha, double beta, const Vector<double>& grad) {
  const double h = 1e-6;
  double worst = 0;
  for (Eigen::Index j = 0; j < lc.params.size(); ++j) {
    Vector<double> p = lc.params, m = lc.params;
    p[j] += h;
    m[j] -= h;
    const double fd = (lc.loss(p, alpha, beta, nullptr).total - lc.loss(m, alpha, beta, nullptr).total) / (2 * h);
    worst = std::max(worst, std::abs(fd - grad[j]) / std::max(1.0, std::abs(fd)));
  }
  return worst;
}

TEST(CmixLoss, GradientMatchesFiniteDifferences) {
  for (auto constraints : {depaint::algo::CmixConstraints::kPerAgent, depaint::algo::CmixConstraints::kTeam}) {
    CmixOptions o = LossCase::small_options();
    o.constraints = constraints;
    LossCase lc(11, o);
    Vector<double> grad;
    // A large beta so the gap term matters as much as the TD term in the check.
    const auto l = lc.loss(lc.params, 0.1, 0.5, &grad);
    EXPECT_GT(l.td, 0.0);
    EXPECT_GT(l.gap, 0.0);
    EXPECT_GT(grad.head(lc.model.mixer_offset()).cwiseAbs().maxCoeff(), 1e-4) << "agent networks get gradient";
    EXPECT_GT(grad.tail(lc.model.mixer().num_params()).cwiseAbs().maxCoeff(), 1e-4) << "mixer gets gradient";
    EXPECT_LT(worst_fd_error(lc, 0.1, 0.5, grad), 1e-6);
  }
}

TEST(CmixLoss, TdErrorWeightIsOneWhereNegativeAlphaElsewhere) {
  LossCase lc(3);
  const Matrix<double> q = lc.qtot_taken();
  const double d = 0.5, alpha = 0.1;
  const int K = lc.model.num_components();
  Vector<double> g_under, g_over;
  lc.batch.targets = q.array() + d;  // Qtot - y = -d < 0: weight 1
  const auto under = lc.loss(lc.params, alpha, 0.0, &g_under);
  lc.batch.targets = q.array() - d;  // Qtot - y = +d >= 0: weight alpha
  const auto over = lc.loss(lc.params, alpha, 0.0, &g_over);
  EXPECT_NEAR(under.td, K * d * d, 1e-12);  // mean over samples, sum over components
  EXPECT_NEAR(over.td, alpha * K * d * d, 1e-12);
  // The gradients are the same direction flipped, scaled by alpha.
  EXPECT_LT((g_over + alpha * g_under).norm(), 1e-12 * g_under.norm() + 1e-15);
  EXPECT_GT(g_under.norm(), 1e-6);
}

TEST(CmixLoss, GapLossIsNonNegativeAndItsGradientIsExact) {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    LossCase lc(seed);
    lc.batch.targets = lc.qtot_taken();  // TD error 0: only the gap term remains
    Vector<double> grad;
    const auto l = lc.loss(lc.params, 0.1, 1.0, &grad);
    EXPECT_NEAR(l.td, 0.0, 1e-20);
    // q_min <= q component-wise and the mixer is monotone, so the gap is >= 0; it is
    // 0 only if no agent's components differ at a~.
    EXPECT_GT(l.gap, 0.0);
    EXPECT_LT(worst_fd_error(lc, 0.1, 1.0, grad), 1e-6);
  }
}

TEST(CmixPieces, EpsilonDecaysExponentiallyOverNinetyPercent) {
  CmixOptions o;  // 1.0 -> 0.01 over 90%
  EXPECT_DOUBLE_EQ(depaint::algo::cmix_epsilon(o, 0, 1000), 1.0);
  EXPECT_NEAR(depaint::algo::cmix_epsilon(o, 450, 1000), 0.1, 1e-12);  // halfway in log space
  EXPECT_NEAR(depaint::algo::cmix_epsilon(o, 900, 1000), 0.01, 1e-15);
  EXPECT_NEAR(depaint::algo::cmix_epsilon(o, 1000, 1000), 0.01, 1e-15);
  double prev = 2;
  for (int t = 0; t <= 1000; t += 50) {
    const double e = depaint::algo::cmix_epsilon(o, t, 1000);
    EXPECT_LE(e, prev);
    prev = e;
  }
}

TEST(CmixPieces, RewardVector) {
  CmixOptions o;
  o.peak_weight = 2.0;
  const double utility[3] = {0.9, 0.4, 0.6}, thr[3] = {0.5, 0.5, 0.0};
  float r[4];
  depaint::algo::cmix_reward_vector(o, 3, -3.0, utility, thr, 1, -1.0, r);
  EXPECT_FLOAT_EQ(r[0], -3.0f + 1.0f - 2.0f);  // r - delta - P v
  EXPECT_FLOAT_EQ(r[1], 0.4f - 2.0f);
  EXPECT_FLOAT_EQ(r[2], -0.1f - 2.0f);
  EXPECT_FLOAT_EQ(r[3], 0.6f - 2.0f);
  o.constraints = depaint::algo::CmixConstraints::kTeam;
  depaint::algo::cmix_reward_vector(o, 3, -3.0, utility, thr, 0, -1.0, r);
  EXPECT_FLOAT_EQ(r[0], -2.0f);
  EXPECT_FLOAT_EQ(r[1], 0.9f);  // sum of (C_i - c_i / S)
}

TEST(CmixPieces, GreedyActionIsMaxMin) {
  // K = 2 components x 5 actions; action 2 has the best minimum.
  const float q[10] = {5, -1, 1.0f, 0, 3, /**/ -4, 9, 0.5f, 0.2f, -3};
  EXPECT_EQ(depaint::algo::cmix_greedy_action(q, 2, kA), 2);
  EXPECT_EQ(depaint::algo::cmix_greedy_action(q, 1, kA), 0);  // one component: plain argmax
  const double ties[5] = {1, 1, 1, 1, 1};
  EXPECT_EQ(depaint::algo::cmix_greedy_action(ties, 1, kA), 0);
}

TEST(CmixPieces, AgentNetworksReadTheDeclaredSlice) {
  // The agent network's input is the task's declared slice; its output K x the task's actions.
  depaint::env::TaskShape s = particle_shape(3);
  s.num_actions = 3;
  for (auto& o : s.local_observation) o.size = 2;
  const auto sizes = depaint::algo::cmix_agent_layer_sizes(LossCase::small_options(), s);
  EXPECT_EQ(sizes.front(), 2);
  EXPECT_EQ(sizes.back(), depaint::algo::cmix_num_components(LossCase::small_options(), 3) * 3);
  // Slices of different sizes cannot share one layer layout: refused, naming the agent and the sizes.
  s.local_observation[2].size = 3;
  try {
    (void)depaint::algo::cmix_agent_layer_sizes(LossCase::small_options(), s);
    ADD_FAILURE() << "slices of different sizes were accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("agent 2 observes 3 numbers but agent 0 observes 2"), std::string::npos)
        << e.what();
  }
  s.local_observation.clear();  // a task that declares no local observations
  EXPECT_THROW((void)depaint::algo::cmix_agent_layer_sizes(LossCase::small_options(), s), std::invalid_argument);
}

TEST(CmixPieces, ReplayBufferWrapsAround) {
  depaint::algo::ReplayBuffer rb(3, 2, 2, 1);
  for (int t = 0; t < 5; ++t) {
    const float s[2] = {static_cast<float>(t), 0}, s2[2] = {static_cast<float>(t + 1), 0};
    const int a[2] = {t % kA, (t + 1) % kA};
    const float r[1] = {static_cast<float>(10 * t)};
    rb.push(s, s2, a, r, t % 2 == 0);
    EXPECT_EQ(rb.size(), std::min(t + 1, 3));
  }
  EXPECT_EQ(rb.pushed(), 5);
  // Transitions 3 and 4 overwrote slots 0 and 1; slot 2 still holds transition 2.
  const int expect[3] = {3, 4, 2};
  for (int slot = 0; slot < 3; ++slot) {
    const int t = expect[slot];
    EXPECT_EQ(rb.states(0, slot), t);
    EXPECT_EQ(rb.next_states(0, slot), t + 1);
    EXPECT_EQ(rb.rewards(0, slot), 10 * t);
    EXPECT_EQ(rb.actions[slot * 2], t % kA);
    EXPECT_EQ(rb.actions[slot * 2 + 1], (t + 1) % kA);
    EXPECT_EQ(rb.not_done[slot], t % 2 == 0);
  }
}

depaint::algo::ProblemSettings common(int iterations, std::uint64_t seed) {
  depaint::algo::ProblemSettings c;
  c.iterations = iterations;
  c.seed = seed;
  return c;
}

TEST(CmixTrainer, SameSeedSameBits) {
  CmixOptions o;
  o.minibatch = 16;
  o.target_interval = 3;  // exercise the target copy
  depaint::env::TaskConfig task;
  std::vector<std::vector<float>> params;
  std::vector<std::vector<double>> rows;
  for (int run = 0; run < 2; ++run) {
    Cmix cmix(common(6, 5), o, task);
    std::vector<double> r;
    auto keep = [&](const depaint::algo::IterationStats& s) {
      r.insert(r.end(), {s.objective_return, s.utility_return, s.constraint_violation, s.peak_violation_rate,
                         static_cast<double>(s.env_steps)});
    };
    keep(cmix.initialise());
    for (int t = 1; t <= 6; ++t) keep(cmix.iterate());
    EXPECT_GT(cmix.updates_done(), 3);
    params.emplace_back(cmix.params().begin(), cmix.params().end());
    rows.push_back(r);
  }
  ASSERT_EQ(params[0].size(), params[1].size());
  EXPECT_EQ(std::memcmp(params[0].data(), params[1].data(), params[0].size() * sizeof(float)), 0);
  EXPECT_EQ(rows[0], rows[1]);
  // A different seed gives a different run.
  Cmix other(common(6, 6), o, task);
  other.initialise();
  EXPECT_NE(std::memcmp(other.params().data(), params[0].data(), params[0].size() * sizeof(float)), 0);
}

TEST(CmixTrainer, CountsJointStepsAndReportsNoConsensusOrMultiplier) {
  CmixOptions o;
  depaint::env::TaskConfig task;
  Cmix cmix(common(3, 1), o, task);
  const auto s0 = cmix.initialise();
  const auto s1 = cmix.iterate();
  EXPECT_GT(s0.env_steps, 0);
  EXPECT_LE(s0.env_steps, 10 * 20);  // one per joint step: at most B * H per iteration
  EXPECT_LE(s1.env_steps - s0.env_steps, 10 * 20);
  EXPECT_EQ(cmix.replay().size(), s1.env_steps);  // every joint step that happened is stored
  EXPECT_EQ(s1.consensus_error, 0.0);
  EXPECT_EQ(s1.lambda_mean, 0.0);
}

TEST(CmixTrainer, GreedyEvaluationRunsTheSavedAgents) {
  CmixOptions o;
  depaint::env::TaskConfig task;
  Cmix cmix(common(2, 3), o, task);
  cmix.initialise();
  const std::vector<std::vector<float>> copies(3, cmix.agent_params());
  const auto a = depaint::algo::evaluate_cmix(task, common(2, 3), o, copies, 20, 77);
  const auto b = depaint::algo::evaluate_cmix(task, common(2, 3), o, copies, 20, 77);
  EXPECT_EQ(a.episodes, 20);
  EXPECT_LT(a.objective_return, 0.0);  // rewards are negative distances
  EXPECT_EQ(a.objective_return, b.objective_return);
  std::vector<std::vector<float>> wrong(3, std::vector<float>(5));
  EXPECT_THROW(depaint::algo::evaluate_cmix(task, common(2, 3), o, wrong, 20, 77), std::invalid_argument);
}

// 300 iterations (60k joint steps, ~3 s). Measured, first 30 vs last 30 iterations,
// seeds 1-4: objective -67.1 -> -53.5, -70.5 -> -56.3, -70.3 -> -51.7, -71.0 -> -52.6
// (+13.6 to +19.3); violation 60.1 -> 3.8, 71.7 -> 5.1, 71.3 -> 2.4, 73.3 -> 4.1
// (to 3-7% of the start; 10-iteration blocks). Its own windows on seed 1: -67.12 -> -53.97,
// 60.09 -> 3.56; it asserts about half that improvement.
TEST(CmixTrainer, LearnsCooperativeNavigation) {
  CmixOptions o;
  depaint::env::TaskConfig task;  // cooperative navigation, 3 agents
  const int T = 300, window = 30;
  Cmix cmix(common(T, 1), o, task);
  std::vector<depaint::algo::IterationStats> rows{cmix.initialise()};
  for (int t = 1; t <= T; ++t) rows.push_back(cmix.iterate());
  auto mean = [&](std::size_t first, auto field) {
    double sum = 0;
    for (std::size_t k = first; k < first + window; ++k) sum += field(rows[k]);
    return sum / window;
  };
  auto objective = [](const depaint::algo::IterationStats& r) { return r.objective_return; };
  auto violation = [](const depaint::algo::IterationStats& r) { return r.constraint_violation; };
  const double obj0 = mean(0, objective), obj1 = mean(rows.size() - window, objective);
  const double viol0 = mean(0, violation), viol1 = mean(rows.size() - window, violation);
  std::printf("CMIX coop-nav 3 agents, seed 1: objective %.2f -> %.2f, violation %.3f -> %.3f\n", obj0, obj1, viol0,
              viol1);
  EXPECT_GT(obj1, obj0 + 6.0);
  EXPECT_LT(viol1, 0.3 * viol0);
  EXPECT_EQ(rows.back().env_steps, cmix.replay().pushed());
}

}  // namespace
