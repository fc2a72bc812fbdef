// The standard errors of an evaluation, checked against the recorded episodes:
// a rollout with the evaluation's seed holds the very episodes it scored, so
// the spread of their team returns, computed here from its definition, must be
// the objective's standard error, and their mean the objective.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "algo/depaint.hpp"
#include "algo/depaint_options.hpp"
#include "io/config.hpp"
#include "viz/rollout.hpp"

namespace {

TEST(EvaluationSpread, ObjectiveStandardErrorIsTheSpreadOfTheRecordedEpisodes) {
  const auto config = depaint::io::load_config("", {"agents=3", "horizon=12"});
  const auto team = depaint::viz::untrained_team(config);
  const int episodes = 40;
  const auto rollout = depaint::viz::record_rollout(config, team, episodes, 77, "untrained");
  std::vector<double> returns;
  for (const auto& e : rollout.episodes) returns.push_back(depaint::viz::team_return(e, e.steps.size()));
  double mean = 0;
  for (double r : returns) mean += r / episodes;
  double ss = 0;
  for (double r : returns) ss += (r - mean) * (r - mean);
  const double se = std::sqrt(ss / (episodes - 1) / episodes);

  const auto eval = depaint::algo::evaluate_team(config.task, config.problem,
                                                 config.options<depaint::algo::DepaintOptions>(), team, episodes, 77);
  EXPECT_NEAR(eval.objective_return, mean, 1e-9);
  EXPECT_NEAR(eval.standard_error.objective_return, se, 1e-9);
  EXPECT_GT(se, 0.1);  // untrained episodes do differ
  EXPECT_GT(eval.standard_error.utility_return, 0.0);
  EXPECT_GT(eval.standard_error.peak_violation_rate, 0.0);
  // One episode has no spread.
  const auto one = depaint::algo::evaluate_team(config.task, config.problem,
                                                config.options<depaint::algo::DepaintOptions>(), team, 1, 77);
  EXPECT_EQ(one.standard_error.objective_return, 0.0);
}

}  // namespace
