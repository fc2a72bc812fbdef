// Learning happens: 3 agents on a ring with the paper's hyper-parameters (and
// this project's defaults where the paper gives none), 300 iterations, seed 0.
// Measured with seeds 0, 1, 2 (first 50 -> last 50 iterations):
//   objective return   -69.8 -> -58.6,  -71.2 -> -58.5,  -70.9 -> -59.4
//   constraint viol.    77.5 ->  19.6,   73.7 ->  17.6,   77.5 ->  17.5
//   peak viol. rate     0.24 ->  0.06,   0.23 ->  0.06,   0.24 ->  0.06
// The test asks for about half of those gains, on seed 0.
#include <gtest/gtest.h>

#include <memory>
#include <numeric>
#include <vector>

#include "algo/depaint.hpp"
#include "comm/in_process.hpp"
#include "graph/mixing.hpp"
#include "support/depaint_team.hpp"

namespace depaint::algo {
namespace {

TEST(DepaintLearning, ThreeAgentsOnARingImproveTheObjectiveAndStopViolating) {
  testing::DepaintSetup options;  // paper defaults: B = 10, H = 20, eta1 3e-4, eta2 1e-3, beta 0.2
  options.seed = 0;
  env::TaskConfig task;
  task.set("agents", 3);
  auto topology = graph::make_topology("ring", 3);
  comm::InProcessCommunicator comm(topology.graph, topology.weights, 0);
  Depaint learner(options, options, task, comm);
  std::vector<IterationStats> stats{learner.initialise()};
  for (int t = 1; t <= 300; ++t) stats.push_back(learner.iterate());

  auto mean = [&](std::size_t first, std::size_t count, double IterationStats::*field) {
    return testing::window_mean(stats, first, count, field);
  };
  const std::size_t window = 50, last = stats.size() - window;
  const double objective_start = mean(0, window, &IterationStats::objective_return);
  const double objective_end = mean(last, window, &IterationStats::objective_return);
  const double violation_start = mean(0, window, &IterationStats::constraint_violation);
  const double violation_end = mean(last, window, &IterationStats::constraint_violation);
  const double peak_start = mean(0, window, &IterationStats::peak_violation_rate);
  const double peak_end = mean(last, window, &IterationStats::peak_violation_rate);
  RecordProperty("objective", std::to_string(objective_start) + " -> " + std::to_string(objective_end));

  EXPECT_GT(objective_end, objective_start + 6.0) << objective_start << " -> " << objective_end;
  EXPECT_LT(violation_end, 0.5 * violation_start) << violation_start << " -> " << violation_end;
  EXPECT_LT(peak_end, 0.5 * peak_start) << peak_start << " -> " << peak_end;
}

}  // namespace
}  // namespace depaint::algo
