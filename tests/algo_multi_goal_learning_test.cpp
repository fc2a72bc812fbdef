// multi_goal with DePAint at a small budget: the team learns to reach its goals
// (a stated margin over the untrained team) and its peak violations (K_i < 0:
// inside a hazard or outside the box) fall.
#include <gtest/gtest.h>

#include <cstdio>
#include <vector>

#include "support/depaint_team.hpp"

namespace depaint::algo {
namespace {

// Settings as configs/cooperative_navigation_best.toml's, at half its batch.
testing::DepaintSetup learning_options(std::uint64_t seed) {
  testing::DepaintSetup o;
  o.seed = seed;
  o.threads = 1;
  o.batch = 20;
  o.step_rule = StepRule::kAdam;
  o.eta1 = 1e-3;
  o.normalize_advantages = true;
  o.entropy_coef = 0.02;
  o.lambda_max = 2.0;
  return o;
}

struct Window {
  double objective = 0, utility = 0, peak_rate = 0;
};

Window mean_of(const std::vector<IterationStats>& s, std::size_t from, std::size_t count) {
  Window w;
  for (std::size_t k = from; k < from + count; ++k) {
    w.objective += s[k].objective_return / count;
    w.utility += s[k].utility_return / count;
    w.peak_rate += s[k].peak_violation_rate / count;
  }
  return w;
}

// Measured with these settings (3 agents, 3 hazards, ring), mean of iterations
// 0-24 vs 126-150 (objective_return; utility_return, minus the team's hazard steps
// per episode; peak_violation_rate):
//   seed 0: objective -0.107 -> 2.631  utility -2.27 -> -3.54  peak rate 0.230 -> 0.079
//   seed 1: objective -0.099 -> 2.854  utility -2.44 -> -3.38  peak rate 0.217 -> 0.076
//   seed 2: objective -0.013 -> 2.852  utility -2.63 -> -3.56  peak rate 0.228 -> 0.079
//   seed 3: objective -0.011 -> 2.725  utility -1.96 -> -3.42  peak rate 0.220 -> 0.085
// The asserted margins (objective +1.5, peak rate -0.08) are about half the
// smallest measured ones (+2.74, -0.135). The average cost (hazard steps) is not
// asserted to fall: at this budget it rises on every seed, because the untrained
// team dithers where it starts while the trained one crosses the arena (and
// the hazards on its way); what falls is the peak violation (inside a hazard
// or outside the box). docs/multi_goal.md has the longer runs.
TEST(DepaintMultiGoal, TeamLearnsToReachItsGoalsAndLeaveHazardsAndWalls) {
  env::TaskConfig task{"multi_goal", {}};
  const int iterations = 150, window = 25;
  auto run = testing::start_team(learning_options(0), task, "ring");
  for (int t = 1; t <= iterations; ++t) run.stats.push_back(run.learner->iterate());
  const Window first = mean_of(run.stats, 0, window), last = mean_of(run.stats, iterations + 1 - window, window);
  std::printf("objective %.3f -> %.3f  utility %.3f -> %.3f  peak rate %.4f -> %.4f\n", first.objective, last.objective,
              first.utility, last.utility, first.peak_rate, last.peak_rate);
  EXPECT_GT(last.objective, first.objective + 1.5);
  EXPECT_LT(last.peak_rate, first.peak_rate - 0.08);
}

}  // namespace
}  // namespace depaint::algo
