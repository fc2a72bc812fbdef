// Predator-prey with DePAint end to end: a team of one trains (single-node
// graph), and against scripted prey the predators learn to capture more.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <numeric>
#include <string>
#include <vector>

#include "algo/depaint.hpp"
#include "comm/in_process.hpp"
#include "graph/mixing.hpp"

namespace depaint::algo {
namespace {

env::TaskConfig scripted_task(int predators, int prey) {
  env::TaskConfig t;
  t.name = "predator_prey";
  t.predators = predators;
  t.prey = prey;
  t.scripted_prey = true;
  return t;
}

double column(const IterationStats& s, const std::string& name) {
  for (const auto& [k, v] : s.per_type)
    if (k == name) return v;
  ADD_FAILURE() << "no column " << name;
  return NAN;
}

TEST(DepaintPredatorPrey, TeamOfOneTrainsOnASingleNodeGraph) {
  DepaintOptions o;
  o.batch = 4;
  o.horizon = 8;
  o.seed = 3;
  o.threads = 1;
  const auto topo = graph::make_topology("ring", 1);
  comm::InProcessCommunicator comm(topo.graph, topo.weights, o.threads);
  Depaint learner(o, scripted_task(1, 1), comm);
  ASSERT_EQ(learner.num_agents(), 1);
  std::vector<IterationStats> stats{learner.initialise()};
  const std::vector<float> before(learner.theta(0).begin(), learner.theta(0).end());
  for (int t = 0; t < 5; ++t) stats.push_back(learner.iterate());
  const std::vector<float> after(learner.theta(0).begin(), learner.theta(0).end());
  EXPECT_NE(before, after);  // the lone agent's own gradient moves it
  for (const auto& s : stats) {
    EXPECT_EQ(s.consensus_error, 0.0);
    EXPECT_EQ(s.constraint_violation, 0.0);  // no teammate: no average constraint
    EXPECT_TRUE(std::isfinite(column(s, "capture_rate")));
    EXPECT_EQ(s.per_type.size(), 1u);  // one type: no per-type returns, only capture_rate
  }
  EXPECT_EQ(stats.back().env_steps, 6LL * o.batch * o.horizon);
}

// Measured (this file's settings, seeds 1-3): capture_rate, mean of the first
// vs the last 50 of 300 iterations. The margin asserted is well below every
// measured gain, and the direction held for all three seeds.
TEST(DepaintPredatorPrey, ScriptedPreyCaptureRateImproves) {
  DepaintOptions o;
  o.seed = 1;
  o.threads = 1;
  o.eta1 = 3e-3;  // 10x the paper's rate so a few hundred iterations show the trend
  const int iterations = 300, window = 50;
  const auto topo = graph::make_topology("ring", 2);
  comm::InProcessCommunicator comm(topo.graph, topo.weights, o.threads);
  Depaint learner(o, scripted_task(2, 1), comm);
  std::vector<double> rate{column(learner.initialise(), "capture_rate")};
  for (int t = 1; t <= iterations; ++t) rate.push_back(column(learner.iterate(), "capture_rate"));
  const double first = std::accumulate(rate.begin(), rate.begin() + window, 0.0) / window;
  const double last = std::accumulate(rate.end() - window, rate.end(), 0.0) / window;
  RecordProperty("first", std::to_string(first));
  RecordProperty("last", std::to_string(last));
  EXPECT_GT(last, first + kMargin) << "first " << first << " last " << last;
}

}  // namespace
}  // namespace depaint::algo
