// DePAint over unreliable links (comm/link_model.hpp, docs/mpi.md): the
// tracking invariant mean_i x_i = mean_i uhat_i survives lost and late messages
// and stragglers with the running-sum rule, and is broken for good by the
// naive rule; the parameter round keeps rows stochastic; a straggler keeps its
// state; the events are a function of the seed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "algo/depaint.hpp"
#include "comm/in_process.hpp"
#include "comm/link_model.hpp"
#include "graph/mixing.hpp"
#include "support/depaint_team.hpp"

namespace depaint::algo {
namespace {

using testing::small_options;
using testing::TeamRun;

TeamRun start(const comm::LinkOptions& link, int agents = 4, const std::string& topology = "ring") {
  env::TaskConfig task;
  task.set("agents", agents);
  return testing::start_team(small_options(), task, topology, link);
}

// max_e |sum_i x_i[e] (+ in flight[e]) - sum_i uhat_i[e]| relative to max_e |sum_i uhat_i[e]|.
double invariant_error(const Depaint& learner, int agents, const std::vector<double>& in_flight = {}) {
  const std::size_t d = learner.tracking(0).size();
  double worst = 0, scale = 0;
  for (std::size_t e = 0; e < d; ++e) {
    double sx = in_flight.empty() ? 0.0 : in_flight[e], su = 0;
    for (int k = 0; k < agents; ++k) {
      sx += learner.tracking(k)[e];
      su += learner.momentum_estimate(k)[e];
    }
    worst = std::max(worst, std::abs(sx - su));
    scale = std::max(scale, std::abs(su));
  }
  return worst / scale;
}

comm::LinkOptions lossy(int delay, bool naive) {
  comm::LinkOptions link;
  link.drop_rate = 0.3;
  link.edge_down_rate = 0.1;
  link.straggler_rate = 0.15;
  link.delay = delay;
  link.naive_tracking = naive;
  link.seed = 11;
  link.events_until = 6;  // losses at iterations 0..5, reliable (but still late) links after
  return link;
}

// Losses for 6 iterations, then reliable links: once the last message lost in
// them has been made up by a later one, the running sums have delivered every
// lost contribution and the invariant holds again to float rounding. The naive
// rule's error never goes away.
TEST(LossyLinks, RunningSumTrackingRecoversAfterLossesWhereTheNaiveRuleDrifts) {
  const int n = 4;
  TeamRun good = start(lossy(0, false), n), naive = start(lossy(0, true), n);
  double good_during = 0, naive_after = 1e300, good_after = 0;
  for (int t = 1; t <= 10; ++t) {
    good.learner->iterate();
    naive.learner->iterate();
    if (t <= 5) good_during = std::max(good_during, invariant_error(*good.learner, n));
    if (t > 6) {  // every link has delivered at least once since the losses stopped
      good_after = std::max(good_after, invariant_error(*good.learner, n));
      naive_after = std::min(naive_after, invariant_error(*naive.learner, n));
    }
  }
  // While messages are lost, mass is in flight: the invariant is off, so the check below can fail.
  EXPECT_GT(good_during, 1e-2);
  EXPECT_LT(good_after, 1e-4) << "running sums should make up every lost message";
  EXPECT_GT(naive_after, 1e-2) << "the naive rule should stay off for good";
}

// Late messages: some mass is always in flight (the last `delay` iterations'),
// so the invariant reads sum x + in flight = sum uhat. It holds at every
// iteration, through losses and stragglers, for the running-sum rule.
TEST(LossyLinks, RunningSumTrackingConservesTheTeamsGradientWithLateMessages) {
  const int n = 4;
  comm::LinkOptions link = lossy(3, false);
  link.events_until = 1000;
  TeamRun r = start(link, n);
  double worst = 0, without_in_flight = 0;
  for (int t = 1; t <= 10; ++t) {
    r.learner->iterate();
    const std::vector<double> in_flight = r.comm->tracking_in_flight();
    ASSERT_EQ(in_flight.size(), r.learner->tracking(0).size() + 1);  // + the dual entry
    worst = std::max(worst, invariant_error(*r.learner, n, in_flight));
    without_in_flight = std::max(without_in_flight, invariant_error(*r.learner, n));
  }
  EXPECT_LT(worst, 1e-4);
  EXPECT_GT(without_in_flight, 1e-2);  // the mass in flight is not negligible
}

TEST(LossyLinks, ParameterRoundGivesTheMissingWeightToTheReceiver) {
  // Equal messages in, the same messages out: the parameter round's rows stay
  // stochastic whatever is lost.
  const graph::Graph g = graph::named_topology("dense", 5);
  comm::LinkOptions link;
  link.drop_rate = 0.5;
  link.edge_down_rate = 0.3;
  link.delay = 1;
  link.seed = 3;
  comm::InProcessCommunicator c(g, graph::metropolis_hastings(g), 1, link);
  const std::size_t len = 17;
  std::vector<std::vector<float>> in(5, std::vector<float>(len)), out(5, std::vector<float>(len));
  std::vector<const float*> cin;
  std::vector<float*> pout;
  for (int k = 0; k < 5; ++k) cin.push_back(in[k].data()), pout.push_back(out[k].data());
  for (int t = 0; t < 8; ++t) {
    for (int k = 0; k < 5; ++k) std::fill(in[k].begin(), in[k].end(), 1.5f);
    c.mix(comm::Round::kTracking, cin, pout, len);
    for (int k = 0; k < 5; ++k) std::fill(in[k].begin(), in[k].end(), 0.75f);
    c.mix(comm::Round::kParameters, cin, pout, len);
    for (int k = 0; k < 5; ++k)
      for (float v : out[k]) ASSERT_FLOAT_EQ(v, 0.75f) << "agent " << k << " iteration " << t;
  }
  EXPECT_THROW(c.mix(comm::Round::kParameters, cin, pout, len), std::logic_error);  // rounds alternate
}

TEST(LossyLinks, AStragglerKeepsItsStateForTheIteration) {
  comm::LinkOptions link;
  link.straggler_rate = 0.3;
  link.seed = 5;
  const int n = 4;
  TeamRun r = start(link, n);
  const comm::LinkModel model(link);
  int skipped = 0, moved = 0;
  for (int t = 1; t <= 8; ++t) {
    std::vector<std::vector<float>> before;
    for (int k = 0; k < n; ++k) before.emplace_back(r.learner->theta(k).begin(), r.learner->theta(k).end());
    std::vector<bool> skips;
    for (int k = 0; k < n; ++k) skips.push_back(r.comm->skips_iteration(k));
    for (int k = 0; k < n; ++k) EXPECT_EQ(skips[k], model.straggles(t, k));
    r.learner->iterate();
    for (int k = 0; k < n; ++k) {
      const bool same =
          std::memcmp(before[k].data(), r.learner->theta(k).data(), before[k].size() * sizeof(float)) == 0;
      EXPECT_EQ(same, static_cast<bool>(skips[k])) << "agent " << k << " iteration " << t;
      (skips[k] ? skipped : moved)++;
    }
  }
  EXPECT_GT(skipped, 0);
  EXPECT_GT(moved, 0);
}

TEST(LossyLinks, EventsAreAFunctionOfTheSeedAtTheStatedRates) {
  comm::LinkOptions o;
  o.drop_rate = 0.3;
  o.edge_down_rate = 0.2;
  o.straggler_rate = 0.1;
  o.seed = 9;
  const comm::LinkModel a(o), b(o);
  comm::LinkOptions other = o;
  other.seed = 10;
  const comm::LinkModel c(other);
  int drops = 0, downs = 0, straggles = 0, differ = 0, trials = 20000;
  for (int t = 0; t < trials; ++t) {
    EXPECT_EQ(a.edge_down(t, 1, 2), a.edge_down(t, 2, 1));  // an edge is down both ways
    EXPECT_EQ(a.lost(t, comm::Round::kTracking, 0, 1), b.lost(t, comm::Round::kTracking, 0, 1));
    downs += a.edge_down(t, 1, 2);
    straggles += a.straggles(t, 3);
    drops += a.lost(t, comm::Round::kParameters, 0, 1);
    differ += a.lost(t, comm::Round::kParameters, 0, 1) != c.lost(t, comm::Round::kParameters, 0, 1);
  }
  EXPECT_NEAR(downs / double(trials), 0.2, 0.015);
  EXPECT_NEAR(straggles / double(trials), 0.1, 0.015);
  // Lost if the sender or the receiver (agents 0, 1) straggles, the edge is down or the message is dropped.
  EXPECT_NEAR(drops / double(trials), 1 - 0.9 * 0.9 * 0.8 * 0.7, 0.015);
  EXPECT_GT(differ, trials / 10);
  EXPECT_FALSE(a.straggles(0, 3));  // the initialisation never straggles
}

TEST(LossyLinks, NoLinkModelLeavesTheBitsOfTheReliableRun) {
  TeamRun plain = start(comm::LinkOptions{}), zero = start(comm::LinkOptions{.seed = 99}, 4);
  for (int t = 0; t < 3; ++t) plain.learner->iterate(), zero.learner->iterate();
  for (int k = 0; k < 4; ++k)
    EXPECT_EQ(0, std::memcmp(plain.learner->theta(k).data(), zero.learner->theta(k).data(),
                             plain.learner->theta(k).size() * sizeof(float)));
}

}  // namespace
}  // namespace depaint::algo
