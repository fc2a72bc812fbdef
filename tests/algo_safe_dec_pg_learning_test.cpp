// Safe Dec-PG learns: 3 agents on a ring of cooperative navigation, DePAint's shared
// hyper-parameters (B = 10, H = 20, eta1 3e-4, eta2 1e-3), a small budget, seed 0. The
// trained team and the untrained one (theta^0) are evaluated on the same 200 episodes
// (sampled actions). Measured after 400 iterations (untrained -> trained), seeds 0, 1, 2:
//   objective return   -72.07 -> -65.09,  -72.04 -> -63.14,  -72.89 -> -63.18
//   constraint viol.    75.08 ->  40.98,   75.05 ->  30.36,   78.48 ->  34.29
//   peak viol. rate     0.232 ->  0.129,   0.233 ->  0.098,   0.242 ->  0.110
// (600 iterations reach -60.9 / 20.4 / 0.067 on seed 0.) The test asks, on seed 0, for half
// the objective gain and for the violations to fall by a quarter (measured: by 45% and 44%).
#include <gtest/gtest.h>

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

TEST(SafeDecPgLearning, BeatsTheUntrainedTeamOnCooperativeNavigation) {
  LearnerSettings s = default_settings("safe_dec_pg");
  s.problem.seed = 0;
  s.problem.threads = 1;
  const int iterations = 400;
  s.task.set("agents", 3);
  auto topology = graph::make_topology("ring", 3);
  comm::InProcessCommunicator comm(topology.graph, topology.weights, 1);
  auto learner = find_learner("safe_dec_pg").make(s, &comm);
  learner->initialise();
  for (int t = 1; t <= iterations; ++t) learner->iterate();
  std::vector<std::vector<float>> trained;
  for (int k = 0; k < 3; ++k) trained.push_back(learner->policy_copy(k));
  const auto untrained = find_learner("safe_dec_pg").initial_team(s);
  const EvaluationResult before = evaluate_saved_team(s, untrained, 200, 77);
  const EvaluationResult after = evaluate_saved_team(s, trained, 200, 77);
  RecordProperty("objective",
                 std::to_string(before.objective_return) + " -> " + std::to_string(after.objective_return));
  EXPECT_GT(after.objective_return, before.objective_return + 3.5)
      << before.objective_return << " -> " << after.objective_return;
  EXPECT_LT(after.constraint_violation, 0.75 * before.constraint_violation)
      << before.constraint_violation << " -> " << after.constraint_violation;
  EXPECT_LT(after.peak_violation_rate, 0.75 * before.peak_violation_rate)
      << before.peak_violation_rate << " -> " << after.peak_violation_rate;
}

}  // namespace
}  // namespace depaint::algo
