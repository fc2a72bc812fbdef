// Safe Dec-PG (algo/safe_dec_pg.hpp) on short runs: it is DePAint's engine without
// momentum and with the dual perturbation; the gradient-tracking invariant; checkpoints
// continue bit for bit; the peak fold and the perturbation act; and it learns.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "algo/learner.hpp"
#include "algo/safe_dec_pg.hpp"
#include "algo/team_policy.hpp"
#include "comm/in_process.hpp"
#include "graph/mixing.hpp"
#include "graph/topology.hpp"

namespace depaint::algo {
namespace {

struct Team {
  std::unique_ptr<comm::InProcessCommunicator> comm;
  std::unique_ptr<SafeDecPg> learner;
};

ProblemSettings small_problem() {
  ProblemSettings p;
  p.horizon = 6;
  p.seed = 11;
  p.threads = 1;
  return p;
}

SafeDecPgOptions small_options() {
  SafeDecPgOptions o;
  o.trajectories = 3;
  return o;
}

Team make_team(const ProblemSettings& p, const SafeDecPgOptions& o, int agents, const std::string& topology,
               double average_threshold = 10.0) {
  env::TaskConfig task;
  task.set("agents", agents);
  task.set("average_threshold", average_threshold);
  auto topo = graph::make_topology(topology, agents);
  Team t;
  t.comm = std::make_unique<comm::InProcessCommunicator>(topo.graph, topo.weights, p.threads);
  t.learner = std::make_unique<SafeDecPg>(p, o, task, *t.comm);
  return t;
}

bool same_floats(std::span<const float> a, std::span<const float> b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// Sum_i x_i^(t+1) = Sum_i u_i^t for a doubly stochastic W, by induction from x^1 = W u^0:
// the tracking variables follow the team's average of the agents' current gradient estimates.
TEST(SafeDecPg, TrackingFollowsTheAverageGradient) {
  for (const std::string topology : {"ring", "bipartite"}) {
    Team r = make_team(small_problem(), small_options(), 4, topology);
    r.learner->initialise();
    for (int t = 0; t < 5; ++t) {
      r.learner->iterate();
      const std::size_t d = r.learner->tracking(0).size();
      double worst = 0, scale = 0;
      for (std::size_t e = 0; e < d; ++e) {
        double sx = 0, su = 0;
        for (int k = 0; k < 4; ++k) {
          sx += r.learner->tracking(k)[e];
          su += r.learner->gradient_estimate(k)[e];
        }
        worst = std::max(worst, std::abs(sx - su));
        scale = std::max(scale, std::abs(su));
      }
      ASSERT_GT(scale, 0.0);
      EXPECT_LT(worst, 1e-4 * scale + 1e-6) << topology << ", iteration " << t + 1;
    }
  }
}

// Without momentum the tracked direction sums the agents' own estimates, not a mix of the
// last one and an importance-weighted correction: x_i changes by what u_i changed, mixed.
TEST(SafeDecPg, IsDepaintsEngineWithoutMomentumAndWithOneStepSize) {
  SafeDecPgOptions o = small_options();
  o.primal_rate = 2e-3;
  o.dual_perturbation = 0.0;
  const DepaintOptions e = safe_dec_pg_engine_options(o);
  EXPECT_EQ(e.beta, 1.0);
  EXPECT_EQ(e.eta1_init, o.primal_rate);
  EXPECT_FALSE(e.private_dual);
  EXPECT_EQ(e.batch, o.trajectories);
  // The same run through Depaint with those options (and no variant) gives the same bits.
  const ProblemSettings p = small_problem();
  Team a = make_team(p, o, 3, "ring");
  env::TaskConfig task;
  task.set("agents", 3);
  task.set("average_threshold", 10.0);
  auto topo = graph::make_topology("ring", 3);
  comm::InProcessCommunicator comm(topo.graph, topo.weights, 1);
  Depaint b(p, e, task, comm);
  a.learner->initialise();
  b.initialise();
  for (int t = 0; t < 2; ++t) a.learner->iterate(), b.iterate();
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(same_floats(a.learner->theta(k), b.theta(k))) << k;
}

TEST(SafeDecPg, CheckpointsContinueBitForBit) {
  const int n = 4;  // a ring of 4: the copies differ per agent
  Team full = make_team(small_problem(), small_options(), n, "ring");
  full.learner->initialise();
  for (int t = 1; t <= 3; ++t) full.learner->iterate();
  std::vector<std::string> saved;
  for (int k = 0; k < n; ++k) saved.push_back(full.learner->save_agent_state(k));
  std::vector<IterationStats> tail;
  for (int t = 4; t <= 6; ++t) tail.push_back(full.learner->iterate());

  Team resumed = make_team(small_problem(), small_options(), n, "ring");
  for (int k = 0; k < n; ++k) resumed.learner->load_agent_state(k, saved[k]);
  EXPECT_EQ(resumed.learner->iterations_done(), 3);
  for (int t = 4; t <= 6; ++t) {
    const IterationStats s = resumed.learner->iterate();
    EXPECT_EQ(0, std::memcmp(&s.objective_return, &tail[t - 4].objective_return, sizeof(double))) << t;
    EXPECT_EQ(0, std::memcmp(&s.lambda_mean, &tail[t - 4].lambda_mean, sizeof(double))) << t;
    EXPECT_EQ(s.env_steps, tail[t - 4].env_steps);
  }
  for (int k = 0; k < n; ++k) {
    EXPECT_TRUE(same_floats(full.learner->theta(k), resumed.learner->theta(k))) << "agent " << k;
    EXPECT_TRUE(same_floats(full.learner->tracking(k), resumed.learner->tracking(k))) << "agent " << k;
    EXPECT_EQ(full.learner->lambda(k), resumed.learner->lambda(k));
  }
}

// The perturbation pulls lambda toward 0: with a violated constraint lambda grows by less,
// by eta2 * delta * lambda per step on average (the dual gradient is v + delta lambda).
TEST(SafeDecPg, ThePerturbationHoldsTheMultiplierBack) {
  SafeDecPgOptions plain = small_options(), perturbed = small_options();
  plain.dual_perturbation = 0.0;
  plain.multiplier_init = perturbed.multiplier_init = 5.0;
  perturbed.dual_perturbation = 10.0;
  Team a = make_team(small_problem(), plain, 3, "dense"), b = make_team(small_problem(), perturbed, 3, "dense");
  a.learner->initialise();
  b.learner->initialise();
  // Iteration 0 samples at the same theta^0 with the same streams, so only delta * lambda^0
  // separates the two dual steps: lambda^1 differs by eta2 * delta * lambda^0 (dense W: exact mean).
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(a.learner->lambda(k) - b.learner->lambda(k), 1e-3 * 10.0 * 5.0, 1e-6) << k;
}

// fold_peak = false learns from C alone: where peaks are broken, the first step differs;
// the logged figures keep the peak penalty either way.
TEST(SafeDecPg, WithoutTheFoldThePeakPenaltyIsNotLearnedFrom) {
  SafeDecPgOptions folded = small_options(), paper = small_options();
  paper.fold_peak = false;
  folded.multiplier_init = paper.multiplier_init = 1.0;  // so the utility's advantage weighs in the first step
  ProblemSettings p = small_problem();
  p.horizon = 20;  // long enough for agents to leave the box
  Team a = make_team(p, folded, 3, "ring"), b = make_team(p, paper, 3, "ring");
  const IterationStats sa = a.learner->initialise(), sb = b.learner->initialise();
  ASSERT_GT(sa.peak_violation_rate, 0.0) << "no peak broken: the test would not see the fold";
  EXPECT_EQ(sa.constraint_violation, sb.constraint_violation);  // figures: same batch, same M
  EXPECT_EQ(sa.peak_violation_rate, sb.peak_violation_rate);
  EXPECT_FALSE(same_floats(a.learner->theta(0), b.learner->theta(0)));
  // The penalty lowers Jhat^C, so the folded multiplier's descent is the smaller.
  EXPECT_GT(a.learner->lambda(0), b.learner->lambda(0));
}

}  // namespace
}  // namespace depaint::algo
