// DePAint's algebra and bookkeeping on short runs: determinism, the
// gradient-tracking invariant, the consensus-preserving parameter update, the
// message sizes of the spec, and the non-finite guard.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <numeric>
#include <vector>

#include "algo/depaint.hpp"
#include "algo/figures.hpp"
#include "algo/rollout.hpp"
#include "comm/in_process.hpp"
#include "graph/mixing.hpp"
#include "support/depaint_team.hpp"

namespace depaint::algo {
namespace {

using testing::small_options;
using testing::TeamRun;

TeamRun start(const testing::DepaintSetup& o, int agents = 3, const std::string& topology = "ring",
              double average_threshold = 10.0) {
  env::TaskConfig task;
  task.set("agents", agents);
  task.set("average_threshold", average_threshold);
  return testing::start_team(o, task, topology);
}

std::vector<float> copy(std::span<const float> s) { return {s.begin(), s.end()}; }

TEST(Depaint, SameSeedSameBitsWhateverTheThreadCount) {
  testing::DepaintSetup a = small_options(), b = small_options();
  b.threads = 2;
  TeamRun r1 = start(a), r2 = start(b);
  for (int t = 0; t < 4; ++t) {
    r1.stats.push_back(r1.learner->iterate());
    r2.stats.push_back(r2.learner->iterate());
  }
  for (int k = 0; k < 3; ++k) {
    const auto t1 = r1.learner->theta(k), t2 = r2.learner->theta(k);
    ASSERT_EQ(t1.size(), t2.size());
    EXPECT_EQ(0, std::memcmp(t1.data(), t2.data(), t1.size() * sizeof(float))) << "agent " << k;
    EXPECT_EQ(r1.learner->lambda(k), r2.learner->lambda(k));
  }
  for (std::size_t t = 0; t < r1.stats.size(); ++t) {
    EXPECT_EQ(r1.stats[t].objective_return, r2.stats[t].objective_return);
    EXPECT_EQ(r1.stats[t].consensus_error, r2.stats[t].consensus_error);
  }
}

// Six agents: more agents than threads and fewer, members of one agent spread
// over threads, and the consensus error's four-pair blocks with a remainder.
TEST(Depaint, SixAgentsGiveTheSameBitsOnOneTwoAndThreeThreads) {
  testing::DepaintSetup o = small_options();
  o.beta = 0.2;  // momentum: the members' passes at theta^(t-1) too
  std::vector<TeamRun> runs;
  for (int threads : {1, 2, 3}) {
    o.threads = threads;
    runs.push_back(start(o, 6));
    for (int t = 0; t < 2; ++t) runs.back().stats.push_back(runs.back().learner->iterate());
  }
  for (std::size_t r = 1; r < runs.size(); ++r) {
    for (int k = 0; k < 6; ++k) {
      const auto t1 = runs[0].learner->theta(k), t2 = runs[r].learner->theta(k);
      ASSERT_EQ(t1.size(), t2.size());
      EXPECT_EQ(0, std::memcmp(t1.data(), t2.data(), t1.size() * sizeof(float))) << "run " << r << " agent " << k;
    }
    for (std::size_t t = 0; t < runs[0].stats.size(); ++t) {
      EXPECT_EQ(runs[0].stats[t].objective_return, runs[r].stats[t].objective_return);
      EXPECT_EQ(runs[0].stats[t].consensus_error, runs[r].stats[t].consensus_error);
    }
  }
  // The consensus error is (1/n^2) sum_ij ||theta_i - theta_j||_2 of the copies, computed here directly.
  double total = 0;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) {
      const auto ti = runs[0].learner->theta(i), tj = runs[0].learner->theta(j);
      double sq = 0;
      for (std::size_t e = 0; e < ti.size(); ++e) sq += std::pow(double(ti[e]) - double(tj[e]), 2);
      total += std::sqrt(sq);
    }
  const double expected = total / 36.0;
  EXPECT_GT(expected, 0.0);
  EXPECT_NEAR(runs[0].stats.back().consensus_error, expected, 1e-9 * expected);
}

// consensus_error_every = 3 with T = 7: the figure at iterations 0, 3, 6 and 7 (the last), NaN in
// between; the learning (parameters, returns) is the same as with the figure at every iteration.
TEST(Depaint, ConsensusErrorOnItsScheduleLeavesTheRunUnchanged) {
  testing::DepaintSetup each = small_options(), every = small_options();
  each.iterations = every.iterations = 7;
  every.consensus_error_every = 3;
  each.batch = every.batch = 5;  // not a multiple of 4: the recorded pass at theta^t is completed too
  TeamRun a = start(each, 5), b = start(every, 5);  // a ring of 5: copies that differ
  for (int t = 1; t <= 7; ++t) {
    a.stats.push_back(a.learner->iterate());
    b.stats.push_back(b.learner->iterate());
  }
  for (int t = 0; t <= 7; ++t) {
    EXPECT_EQ(a.stats[t].objective_return, b.stats[t].objective_return) << t;
    EXPECT_FALSE(std::isnan(a.stats[t].consensus_error)) << t;
    if (t % 3 == 0 || t == 7)
      EXPECT_EQ(a.stats[t].consensus_error, b.stats[t].consensus_error) << t;
    else
      EXPECT_TRUE(std::isnan(b.stats[t].consensus_error)) << t;
  }
  EXPECT_GT(a.stats[7].consensus_error, 0.0);
  for (int k = 0; k < 5; ++k)
    EXPECT_EQ(0, std::memcmp(a.learner->theta(k).data(), b.learner->theta(k).data(),
                             a.learner->theta(k).size() * sizeof(float)))
        << "agent " << k;
}

TEST(Depaint, DifferentSeedsDiffer) {
  testing::DepaintSetup a = small_options(), b = small_options();
  b.seed = 8;
  TeamRun r1 = start(a), r2 = start(b);
  EXPECT_NE(r1.stats[0].objective_return, r2.stats[0].objective_return);
}

TEST(Depaint, AllAgentsStartFromTheSameTheta) {
  testing::DepaintSetup o = small_options();
  o.eta1_init = 0.0;  // the first update then only mixes identical copies
  TeamRun r = start(o);
  EXPECT_EQ(r.stats[0].consensus_error, 0.0);
  const auto t0 = copy(r.learner->theta(0));
  for (int k = 1; k < 3; ++k) EXPECT_EQ(copy(r.learner->theta(k)), t0);
}

// Sum_i x_i^(t+1) = Sum_i uhat_i^t for a doubly stochastic W (eq. theta_tracking,
// by induction from x^1 = W uhat^0): the tracking variables follow the team's
// average gradient. Holds with and without momentum.
void expect_tracking_invariant(double beta, const std::string& topology) {
  testing::DepaintSetup o = small_options();
  o.beta = beta;
  TeamRun r = start(o, 4, topology);
  for (int t = 0; t < 5; ++t) {
    r.learner->iterate();
    const std::size_t d = r.learner->tracking(0).size();
    double worst = 0, scale = 0;
    for (std::size_t e = 0; e < d; ++e) {
      double sx = 0, su = 0;
      for (int k = 0; k < 4; ++k) {
        sx += r.learner->tracking(k)[e];
        su += r.learner->momentum_estimate(k)[e];
      }
      worst = std::max(worst, std::abs(sx - su));
      scale = std::max(scale, std::abs(su));
    }
    ASSERT_GT(scale, 0.0);
    EXPECT_LT(worst, 1e-4 * scale + 1e-6) << "iteration " << t + 1;
  }
}
TEST(Depaint, TrackingFollowsTheAverageGradientWithMomentum) { expect_tracking_invariant(0.2, "ring"); }
TEST(Depaint, TrackingFollowsTheAverageGradientWithoutMomentum) { expect_tracking_invariant(1.0, "bipartite"); }

// Mean_i theta_i^(t+1) = mean_i theta_i^t + eta1 * mean_i x_i^(t+1) (eq. theta_update, no clip).
TEST(Depaint, ParameterUpdateMovesTheTeamAverageAlongTheTrackedGradient) {
  testing::DepaintSetup o = small_options();
  o.primal_clip = 0.0;
  o.eta1 = 1e-2;
  TeamRun r = start(o, 3, "dense");
  std::vector<std::vector<float>> before;
  for (int k = 0; k < 3; ++k) before.push_back(copy(r.learner->theta(k)));
  r.learner->iterate();
  const std::size_t d = before[0].size();
  double worst = 0, moved = 0;
  for (std::size_t e = 0; e < d; ++e) {
    double mean_before = 0, mean_after = 0, mean_x = 0;
    for (int k = 0; k < 3; ++k) {
      mean_before += before[k][e] / 3.0;
      mean_after += r.learner->theta(k)[e] / 3.0;
      mean_x += r.learner->tracking(k)[e] / 3.0;
    }
    worst = std::max(worst, std::abs(mean_after - (mean_before + o.eta1 * mean_x)));
    moved = std::max(moved, std::abs(mean_after - mean_before));
  }
  EXPECT_GT(moved, 1e-5);
  EXPECT_LT(worst, 1e-5);
}

TEST(Depaint, LambdaGrowsWhileTheConstraintIsViolatedAndStaysAtZeroWhenSatisfied) {
  testing::DepaintSetup o = small_options();
  o.peak_penalty = 0.0;                              // only the average constraint decides
  TeamRun violated = start(o, 3, "ring", 1000.0);    // J^C can never reach 1000
  TeamRun satisfied = start(o, 3, "ring", -1000.0);  // always satisfied
  std::vector<double> last(3, 0.0);
  for (int t = 0; t < 4; ++t) {
    violated.learner->iterate();
    satisfied.learner->iterate();
    for (int k = 0; k < 3; ++k) {
      EXPECT_GT(violated.learner->lambda(k), last[k]) << "agent " << k << " iteration " << t + 1;
      last[k] = violated.learner->lambda(k);
      EXPECT_EQ(satisfied.learner->lambda(k), 0.0);  // projection onto lambda >= 0
    }
  }
}

// peak_penalty_factor scales the M of what the agents learn from, not of what they report: M = 20
// with factor 2 learns exactly what M = 40 learns, and logs what M = 20 logs.
TEST(Depaint, PeakPenaltyFactorScalesTheLearnedPenaltyNotTheReportedOne) {
  testing::DepaintSetup forty = small_options(), twice = small_options(), twenty = small_options();
  forty.peak_penalty = 40.0;
  twice.peak_penalty = twenty.peak_penalty = 20.0;
  twice.peak_penalty_factor = 2.0;
  // 5 agents in the box, threshold 0.5 of J^C: peak violations and a violated average constraint.
  TeamRun a = start(forty, 5, "ring", 0.5), b = start(twice, 5, "ring", 0.5), c = start(twenty, 5, "ring", 0.5);
  ASSERT_GT(a.stats[0].peak_violation_rate, 0.0);  // else M would not matter
  for (int t = 0; t < 3; ++t) {
    a.stats.push_back(a.learner->iterate());
    b.stats.push_back(b.learner->iterate());
    c.stats.push_back(c.learner->iterate());
  }
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(0, std::memcmp(a.learner->theta(k).data(), b.learner->theta(k).data(),
                             a.learner->theta(k).size() * sizeof(float)))
        << "agent " << k;
    EXPECT_EQ(a.learner->lambda(k), b.learner->lambda(k)) << "agent " << k;
  }
  EXPECT_NE(0, std::memcmp(b.learner->theta(0).data(), c.learner->theta(0).data(),
                           b.learner->theta(0).size() * sizeof(float)));
  // The initialisation's batch is the same for all three: b logs c's violation, not a's.
  EXPECT_EQ(b.stats[0].constraint_violation, c.stats[0].constraint_violation);
  EXPECT_LT(b.stats[0].constraint_violation, a.stats[0].constraint_violation);
}

// The ramp against the indicator on hand-set margins (k = 0, M = 10, ramp 0.1, C = 2): the full
// penalty outside the box and on its edge's inner side only up to the ramp.
TEST(Depaint, PeakRampIsTheIndicatorOutsideTheBoxAndFallsToZeroAcrossItsWidth) {
  RolloutBuffer batch;
  batch.resize(5, 1, 1, 1);
  const std::vector<double> margins{-0.3, 0.0, 0.025, 0.1, 0.5};
  for (std::size_t k = 0; k < margins.size(); ++k) {
    batch.peak_margin[k] = margins[k];
    batch.utility[k] = 2.0;
    batch.alive[k] = 1;
  }
  batch.alive[4] = 0;  // not alive: 0 whatever the margin
  env::AgentConstraint constraint;
  constraint.has_average = true;
  constraint.peak_threshold = 0.0;
  std::vector<double> indicator(5), ramp(5);
  penalised_utility(batch, 0, constraint, 10.0, indicator);
  penalised_utility(batch, 0, constraint, 10.0, ramp, 0.1);
  const std::vector<double> expected_indicator{-8.0, 2.0, 2.0, 2.0, 0.0}, expected_ramp{-8.0, -8.0, -5.5, 2.0, 0.0};
  for (std::size_t k = 0; k < 5; ++k) {
    EXPECT_DOUBLE_EQ(indicator[k], expected_indicator[k]) << k;
    EXPECT_DOUBLE_EQ(ramp[k], expected_ramp[k]) << k;
    EXPECT_LE(ramp[k], indicator[k]) << k;  // never milder than the indicator
  }
}

// credit = own: agent k's estimate carries its advantages in member k's block only; the paper's
// team credit fills every block. Read on the momentum estimate (what the tracking mixes), at the
// initialisation and at a step with momentum.
TEST(Depaint, OwnCreditFillsOnlyTheAgentsOwnMemberBlock) {
  for (Credit credit : {Credit::kTeam, Credit::kOwn}) {
    testing::DepaintSetup o = small_options();
    o.credit = credit;
    TeamRun r = start(o, 3, "ring");
    const std::size_t p = r.learner->theta(0).size() / 3;
    for (int t = 0; t < 2; ++t) {
      r.learner->iterate();
      for (int k = 0; k < 3; ++k)
        for (int j = 0; j < 3; ++j) {
          const auto u = r.learner->momentum_estimate(k).subspan(j * p, p);
          const bool zero = std::all_of(u.begin(), u.end(), [](float v) { return v == 0.0f; });
          EXPECT_EQ(zero, credit == Credit::kOwn && j != k) << "iteration " << t << ", agent " << k << ", member " << j;
        }
    }
  }
}

// peak_ramp changes what the agents learn from, not what they log.
TEST(Depaint, PeakRampChangesTheLearnedPenaltyNotTheReportedOne) {
  testing::DepaintSetup indicator = small_options(), ramp = small_options();
  ramp.peak_ramp = 0.1;
  TeamRun a = start(indicator, 5, "ring", 0.5), b = start(ramp, 5, "ring", 0.5);
  a.stats.push_back(a.learner->iterate());
  b.stats.push_back(b.learner->iterate());
  EXPECT_EQ(a.stats[0].constraint_violation, b.stats[0].constraint_violation);  // the same first batch
  EXPECT_NE(0, std::memcmp(a.learner->theta(0).data(), b.learner->theta(0).data(),
                           a.learner->theta(0).size() * sizeof(float)));
}

TEST(Depaint, PrivateDualKeepsEachMultiplierToItsOwnConstraint) {
  testing::DepaintSetup o = small_options();
  o.private_dual = true;
  o.peak_penalty = 0.0;
  TeamRun r = start(o, 3, "ring", 1000.0);
  r.learner->iterate();
  // lambda^1 = max(0, 0 - eta2 * clip(vhat^0)) with vhat^0 = Jhat - 1000 < -100: the clip gives eta2 * 100.
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(r.learner->lambda(k), 2 * o.eta2 * o.dual_clip, 1e-12);
}

// Exactly the spec's payload: two rounds of (d + 1) floats to each neighbour,
// or d floats when the dual stays private.
TEST(Depaint, SendsTwoRoundsOfThetaSizedMessagesPerNeighbour) {
  for (bool private_dual : {false, true}) {
    testing::DepaintSetup o = small_options();
    o.private_dual = private_dual;
    TeamRun r = start(o, 4, "ring");
    const std::size_t d = r.learner->theta(0).size();
    const std::size_t after_init = r.comm->floats_sent();
    r.learner->iterate();
    r.learner->iterate();
    const std::size_t per_iteration = (r.comm->floats_sent() - after_init) / 2;
    const std::size_t degree_sum = 4 * 2;  // ring of 4
    EXPECT_EQ(per_iteration, 2 * degree_sum * (d + (private_dual ? 0 : 1)));
    EXPECT_EQ(after_init, per_iteration);
  }
}

TEST(Depaint, NonFiniteUpdateStopsWithANamedErrorAndKeepsTheLastGoodState) {
  testing::DepaintSetup o = small_options();
  o.primal_clip = 0.0;
  o.eta1 = 1e300;  // rounds to +inf in float: theta + eta1 * x is not finite
  TeamRun r = start(o);
  const auto before = copy(r.learner->theta(0));
  try {
    r.learner->iterate();
    FAIL() << "expected a NonFiniteError";
  } catch (const NonFiniteError& e) {
    EXPECT_EQ(e.iteration, 1);
    EXPECT_NE(std::string(e.what()).find("theta"), std::string::npos) << e.what();
  }
  EXPECT_EQ(copy(r.learner->theta(0)), before);
}

// The in-process backend, plus what other processes would answer in the
// failure agreement: remote[k] is the smallest failure code elsewhere at the
// k-th agreement (none after the list ends).
class WithRemoteProcesses final : public comm::Communicator {
 public:
  WithRemoteProcesses(comm::Communicator& inner, std::vector<int> remote) : inner_(inner), remote_(std::move(remote)) {}
  int num_agents() const override { return inner_.num_agents(); }
  const std::vector<int>& local_agents() const override { return inner_.local_agents(); }
  void mix(comm::Round round, std::span<const float* const> msgs, std::span<float* const> outs,
           std::size_t len) override {
    inner_.mix(round, msgs, outs, len);
  }
  void gather_for_logging(std::span<const double* const> local, std::size_t len, double* all) override {
    inner_.gather_for_logging(local, len, all);
  }
  int min_over_processes(int value) override {
    const std::size_t k = offered.size();
    offered.push_back(value);
    return k < remote_.size() ? std::min(value, remote_[k]) : value;
  }
  std::size_t floats_sent() const override { return inner_.floats_sent(); }
  std::vector<int> offered;  // what this process's agents offered, once an iteration

 private:
  comm::Communicator& inner_;
  std::vector<int> remote_;
};

TEST(Depaint, AFailureFoundByAnotherProcessStopsThisOneBeforeItCommits) {
  constexpr int kNone = std::numeric_limits<int>::max();
  auto topo = graph::make_topology("ring", 3);
  env::TaskConfig task;
  task.set("agents", 3);
  task.set("average_threshold", 10.0);

  // What a failing process offers to the agreement (eta1 = inf: theta fails).
  testing::DepaintSetup bad = small_options();
  bad.primal_clip = 0.0;
  bad.eta1 = 1e300;
  comm::InProcessCommunicator bad_inner(topo.graph, topo.weights, 1);
  WithRemoteProcesses bad_comm(bad_inner, {});
  Depaint failing(bad, bad, task, bad_comm);
  failing.initialise();
  std::string failing_error;
  try {
    failing.iterate();
  } catch (const NonFiniteError& e) {
    failing_error = e.what();
  }
  ASSERT_EQ(bad_comm.offered.size(), 2u);  // initialise, then iteration 1
  EXPECT_EQ(bad_comm.offered[0], kNone);
  const int code = bad_comm.offered[1];
  ASSERT_NE(code, kNone);
  ASSERT_FALSE(failing_error.empty());

  // A healthy process told that code at iteration 1 stops there too, with the
  // same error, its own agents left at theta^1; its own offer was "none".
  comm::InProcessCommunicator inner(topo.graph, topo.weights, 1);
  WithRemoteProcesses told(inner, {kNone, code});
  Depaint healthy(small_options(), small_options(), task, told);
  healthy.initialise();
  const auto before = copy(healthy.theta(1));
  try {
    healthy.iterate();
    FAIL() << "a failure elsewhere must stop this process too";
  } catch (const NonFiniteError& e) {
    EXPECT_EQ(std::string(e.what()), failing_error);
    EXPECT_EQ(e.iteration, 1);
  }
  EXPECT_EQ(copy(healthy.theta(1)), before);
  EXPECT_EQ(told.offered, (std::vector<int>{kNone, kNone}));

  // Told nothing, the same process commits iteration 1.
  comm::InProcessCommunicator inner2(topo.graph, topo.weights, 1);
  WithRemoteProcesses alone(inner2, {});
  Depaint same(small_options(), small_options(), task, alone);
  same.initialise();
  same.iterate();
  EXPECT_NE(copy(same.theta(1)), before);
}

TEST(Depaint, EvaluationUsesEachAgentsOwnCopyAndRejectsAWrongTeamSize) {
  testing::DepaintSetup o = small_options();
  TeamRun r = start(o);
  std::vector<std::vector<float>> thetas;
  for (int k = 0; k < 3; ++k) thetas.push_back(copy(r.learner->theta(k)));
  env::TaskConfig task;
  task.set("agents", 3);
  const auto e1 = evaluate_team(task, o, o, thetas, 16, 5);
  const auto e2 = evaluate_team(task, o, o, thetas, 16, 5);
  EXPECT_EQ(e1.objective_return, e2.objective_return);
  EXPECT_LT(e1.objective_return, 0.0);  // distances are positive: the reward is negative
  thetas.pop_back();
  EXPECT_THROW(evaluate_team(task, o, o, thetas, 16, 5), std::invalid_argument);
}

TEST(Depaint, ModeActionIsTheMostProbableAndTheLowestAmongEquals) {
  Eigen::MatrixXf log_probs(5, 3);
  log_probs.col(0) << -3, -2, -0.5f, -4, -1;  // action 2
  log_probs.col(1) << -1, -2, -3, -4, -0.9f;  // action 4: the last index is reachable
  log_probs.col(2) << -1, -3, -1, -1, -2;     // a tie of 0, 2, 3: the lowest, 0
  EXPECT_EQ(mode_action(log_probs, 0), 2);
  EXPECT_EQ(mode_action(log_probs, 1), 4);
  EXPECT_EQ(mode_action(log_probs, 2), 0);
}

}  // namespace
}  // namespace depaint::algo
