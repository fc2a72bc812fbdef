// MAPPO-L and IPPO-L through the library trainer: their keys and errors, that
// each learns on a small budget by a stated margin over the untrained team (on
// cooperative navigation and on pursuit), checkpoints and a resume that continues
// bit for bit, eval with sampled and most probable actions, rollouts, and a
// sweep that matches DePAint's environment steps.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "algo/ppo_lagrangian_options.hpp"
#include "exp/sweep.hpp"
#include "io/config.hpp"
#include "io/metrics.hpp"
#include "io/policy_file.hpp"
#include "run/trainer.hpp"
#include "support/test_support.hpp"
#include "viz/rollout.hpp"

namespace depaint {
namespace {

using testing::TempDir;
const char* const kLearners[] = {"mappo_lagrangian", "ippo_lagrangian"};

run::TrainOptions quiet(const std::string& dir) {
  run::TrainOptions o;
  o.out_dir = dir;
  o.plot = false;
  o.catch_signals = false;
  return o;
}

std::vector<std::string> small(const std::string& learner, std::vector<std::string> more = {}) {
  std::vector<std::string> sets{"algorithm=" + learner,
                                "iterations=5",
                                "horizon=8",
                                "eval_episodes=6",
                                "seed=4",
                                learner + ".rollouts=4",
                                learner + ".minibatches=2",
                                learner + ".epochs=2",
                                learner + ".actor_hidden=16",
                                learner + ".value_hidden=16"};
  sets.insert(sets.end(), more.begin(), more.end());
  return sets;
}

TEST(PpoLagrangianRun, KeysAreItsOwnAndBadOnesAreRefusedNamingTheKey) {
  for (const std::string l : kLearners) {
    const io::RunConfig c = io::parse_config("", "t", {"algorithm=" + l, l + ".clip=0.3", l + ".fold_peak=false"});
    EXPECT_EQ(c.options<algo::PpoLagrangianOptions>().clip, 0.3);
    EXPECT_FALSE(c.options<algo::PpoLagrangianOptions>().fold_peak);
    const std::string text = io::to_toml(c);
    EXPECT_CONTAINS(text, "[" + l + "]\nrollouts = 32");
    EXPECT_EQ(io::to_toml(io::parse_config(text, "roundtrip", {})), text);
    auto error = [&](std::vector<std::string> sets) {
      return testing::error_of<io::ConfigError>([&] { io::parse_config("", "t", sets); });
    };
    EXPECT_CONTAINS(error({"algorithm=" + l, l + ".clip=1.5"}), l + ".clip");
    EXPECT_CONTAINS(error({"algorithm=" + l, l + ".epochs=0"}), l + ".epochs");
    EXPECT_CONTAINS(error({"algorithm=" + l, l + ".actor_lr=-1"}), l + ".actor_lr");
    EXPECT_CONTAINS(error({"algorithm=" + l, l + ".no_such_key=1"}), "no_such_key");
    EXPECT_CONTAINS(error({"algorithm=" + l, l + ".multiplier_init=5", l + ".multiplier_max=2"}),
                    l + ".multiplier_init");
    EXPECT_CONTAINS(error({"algorithm=" + l, "horizon=2", l + ".rollouts=1", l + ".minibatches=3"}),
                    l + ".minibatches");
    EXPECT_CONTAINS(error({"algorithm=" + l, "batch=3"}), "depaint");  // DePAint's key on this learner
    EXPECT_CONTAINS(error({l + ".clip=0.3"}), "belongs to algorithm = \"" + l + "\"");
  }
}

// The untrained team and the trained one, scored on the same 200 evaluation episodes.
struct Margin {
  algo::EvaluationResult untrained, trained;
};
Margin train_and_score(const std::vector<std::string>& sets, const std::string& dir) {
  const io::RunConfig config = io::load_config("", sets);
  const run::TrainResult r = run::train(config, quiet(dir));
  EXPECT_EQ(r.status, run::RunStatus::kCompleted) << r.message;
  const std::uint64_t seed = 1000003;
  Margin m;
  m.untrained = run::evaluate(config, viz::untrained_team(config), 200, seed);
  m.trained = run::evaluate(config, io::read_policy_file(r.policy_path).theta, 200, seed);
  std::printf(
      "%s: untrained objective %.2f violation %.2f peak %.4f; trained objective %.2f violation %.2f peak %.4f\n",
      config.algorithm.c_str(), m.untrained.objective_return, m.untrained.constraint_violation,
      m.untrained.peak_violation_rate, m.trained.objective_return, m.trained.constraint_violation,
      m.trained.peak_violation_rate);
  return m;
}

// Measured on seed 0, scored on 200 episodes (docs/baselines.md): 40 iterations (E = 32,
// H = 20: 26,240 joint steps) take the team on cooperative navigation (n = 3) from
// objective -69.5 / violation 80.9 / peak rate 0.249 to -54.0 / 3.2 / 0.011 (MAPPO-L) and
// -53.5 / 2.0 / 0.009 (IPPO-L). The bars (+8, -40, half) leave about half the margin as room.
TEST(PpoLagrangianRun, EachLearnsCooperativeNavigationOnASmallBudget) {
  TempDir dir;
  for (const std::string l : kLearners) {
    const Margin m = train_and_score({"algorithm=" + l, "iterations=40", "seed=0", "eval_episodes=10"}, dir / l);
    EXPECT_GT(m.trained.objective_return, m.untrained.objective_return + 8.0) << l;
    EXPECT_LT(m.trained.constraint_violation, m.untrained.constraint_violation - 40.0) << l;
    EXPECT_LT(m.trained.peak_violation_rate, 0.5 * m.untrained.peak_violation_rate) << l;
  }
}

// Pursuit 3v2 (configs/predator_prey_pursuit_3v2.toml's task), the predators learning.
// Measured on seed 0: objective -59.5 / violation 45.5 untrained, -52.6 / 0.9 (MAPPO-L)
// and -52.2 / 1.6 (IPPO-L) after 40 iterations. Bars: +4 and -15.
TEST(PpoLagrangianRun, EachLearnsPursuitOnASmallBudget) {
  TempDir dir;
  for (const std::string l : kLearners) {
    const Margin m = train_and_score(
        {"algorithm=" + l, "iterations=40", "seed=0", "eval_episodes=10", "env.name=predator_prey", "predators=3",
         "prey=2", "scripted_prey=true", "scripted_prey_inset=0.3", "pursuit_shaping=1.0"},
        dir / l);
    EXPECT_GT(m.trained.objective_return, m.untrained.objective_return + 4.0) << l;
    EXPECT_LT(m.trained.constraint_violation, m.untrained.constraint_violation - 15.0) << l;
  }
}

// Everything but the wall clock, row by row.
void expect_same_metrics(const std::string& a, const std::string& b) {
  auto ca = io::read_metrics_csv(a), cb = io::read_metrics_csv(b);
  ca.erase("wall_seconds");
  cb.erase("wall_seconds");
  ASSERT_EQ(ca.size(), cb.size());
  for (const auto& [name, values] : ca) EXPECT_EQ(values, cb.at(name)) << name;
}

TEST(PpoLagrangianRun, ResumeFromACheckpointContinuesBitForBit) {
  TempDir dir;
  for (const std::string l : kLearners) {
    const std::vector<std::string> sets = small(l, {"iterations=6", "checkpoint_every=2"});
    const io::RunConfig config = io::load_config("", sets);
    const run::TrainResult straight = run::train(config, quiet(dir / (l + "-straight")));
    ASSERT_EQ(straight.status, run::RunStatus::kCompleted) << straight.message;
    const std::string cut = dir / (l + "-cut");
    const run::TrainResult stopped =
        run::train(config, quiet(cut), [](const io::MetricsRow& row) { return row.iteration < 3; });
    ASSERT_EQ(stopped.status, run::RunStatus::kStopped);
    run::TrainOptions again = quiet(cut);
    again.resume = true;
    const run::TrainResult resumed = run::train(run::resume_config(cut, "", {}), again);
    ASSERT_EQ(resumed.status, run::RunStatus::kCompleted) << resumed.message;
    expect_same_metrics(straight.metrics_path, resumed.metrics_path);
    EXPECT_EQ(io::read_policy_file(straight.policy_path).theta, io::read_policy_file(resumed.policy_path).theta) << l;
    EXPECT_EQ(straight.summary["evaluation"].dump(), resumed.summary["evaluation"].dump()) << l;
  }
}

TEST(PpoLagrangianRun, EvaluatesSampledAndMostProbableAndRecordsWhatEvalScores) {
  TempDir dir;
  for (const std::string l : kLearners) {
    const io::RunConfig config = io::load_config("", small(l));
    const run::TrainResult r = run::train(config, quiet(dir / l));
    ASSERT_EQ(r.status, run::RunStatus::kCompleted) << r.message;
    const run::SavedTeam saved = run::load_saved_team(r.policy_path);
    EXPECT_EQ(saved.config.algorithm, l);
    EXPECT_EQ(saved.policy.layer_sizes, (std::vector<int>{4, 16, 16, 5}));  // own observation -> |A|
    const std::uint64_t seed = 77;
    const auto sampled = run::evaluate(saved.config, saved.policy.theta, 6, seed);
    EXPECT_EQ(sampled.objective_return, run::evaluate(saved.config, saved.policy.theta, 6, seed).objective_return);
    const io::RunConfig mode = io::load_config("", small(l, {l + ".evaluation_actions=mode"}));
    const auto greedy = run::evaluate(mode, saved.policy.theta, 6, seed);
    EXPECT_NE(sampled.objective_return, greedy.objective_return);  // the mode draws nothing
    const viz::Rollout rollout = viz::record_rollout(saved.config, saved.policy.theta, 6, seed, r.policy_path);
    ASSERT_EQ(rollout.episodes.size(), 6u);
    double returns = 0;
    for (const auto& ep : rollout.episodes) returns += viz::team_return(ep, ep.steps.size());
    EXPECT_NEAR(returns / 6.0, sampled.objective_return, 1e-9 * (1 + std::abs(returns)));
  }
}

TEST(PpoLagrangianRun, ASweepMatchesDepaintsEnvironmentSteps) {
  TempDir dir;
  const auto spec = exp::parse_sweep(
      "iterations = 9\nhorizon = 5\neval_episodes = 3\n[depaint]\nbatch = 4\n"
      "[sweep]\nname = \"match\"\nseeds = [1]\nmatch_cmix_budget = true\n[[sweep.axis]]\nname = \"learner\"\n"
      "values = [{ label = \"depaint\", set = { algorithm = \"depaint\" } },\n"
      "          { label = \"mappo\", set = { algorithm = \"mappo_lagrangian\", mappo_lagrangian.rollouts = 2 } },\n"
      "          { label = \"ippo\", set = { algorithm = \"ippo_lagrangian\", ippo_lagrangian.rollouts = 6 } }]\n",
      "match.toml");
  exp::PlanOptions plan;
  plan.out_dir = dir.path();
  const auto runs = exp::plan_runs(spec, plan);
  ASSERT_EQ(runs.size(), 3u);
  // DePAint: n x B x H = 3 x 4 x 5 = 60 steps per iteration, 10 iterations with the initialisation: 600.
  // MAPPO-L: 2 x 5 = 10 per iteration, so 60 iterations (T = 59); IPPO-L: 30 per iteration, T = 19.
  const int expected[] = {9, 59, 19};
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const io::RunConfig c = io::load_config("", runs[k].overrides);
    EXPECT_EQ(c.problem.iterations, expected[k]) << runs[k].label;
    const double steps = c.learner_spec().env_steps_per_iteration(c.learner_settings()) * (c.problem.iterations + 1);
    EXPECT_EQ(steps, 600.0) << runs[k].label;
  }
}

}  // namespace
}  // namespace depaint
