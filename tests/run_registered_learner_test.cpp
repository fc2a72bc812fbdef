// A third learner outside src/ (tests/random_search_learner.cpp): registered here with
// algo::register_learner, it is configured by io::parse_config (its own
// [random_search] keys), trained by the library trainer (run::train), evaluated
// (run::evaluate), recorded (viz::record_rollout) and planned and run as a sweep
// (exp::plan_runs), without a line of it in a shared file.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "algo/figures.hpp"
#include "algo/learner.hpp"
#include "algo/rollout.hpp"
#include "algo/team_policy.hpp"
#include "env/task.hpp"
#include "exp/sweep.hpp"
#include "io/config.hpp"
#include "io/policy_file.hpp"
#include "nn/mlp.hpp"
#include "random_search_learner.hpp"
#include "run/trainer.hpp"
#include "viz/rollout.hpp"

namespace depaint {
namespace {

namespace fs = std::filesystem;

using toy::random_search_spec;
using toy::SearchOptions;

// Registered before main, as a learner outside src/ would be.
const bool kRegistered = [] {
  algo::register_learner(random_search_spec());
  return true;
}();

class RegisteredLearner : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("depaint_registered_learner_" +
                                        std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

io::RunConfig small(std::vector<std::string> more = {}) {
  std::vector<std::string> sets{"algorithm=random_search", "iterations=4", "horizon=6", "eval_episodes=5", "seed=3"};
  sets.insert(sets.end(), more.begin(), more.end());
  return io::parse_config("", "test", sets);
}

TEST_F(RegisteredLearner, ItsKeysAreConfigKeys) {
  ASSERT_TRUE(kRegistered);
  const io::RunConfig c = small({"step_size=0.5", "random_search.candidates=2"});
  EXPECT_EQ(c.options<SearchOptions>().step_size, 0.5);
  EXPECT_EQ(c.options<SearchOptions>().candidates, 2);
  const std::string text = io::to_toml(c);
  EXPECT_NE(text.find("\n[random_search]\ncandidates = 2"), std::string::npos) << text;
  const io::RunConfig back = io::parse_config(text, "roundtrip", {});
  EXPECT_EQ(back.options<SearchOptions>().step_size, 0.5);
  EXPECT_EQ(io::to_toml(back), text);
  bool listed = false;
  for (const auto& k : io::config_reference())
    if (k.key == "random_search.step_size") listed = k.alias == "step_size" && k.default_value == "0.05";
  EXPECT_TRUE(listed);
  // Its keys belong to it; another learner's are refused, naming the owner.
  try {
    io::parse_config("", "t", {"step_size=0.5"});
    ADD_FAILURE() << "a random_search key on a DePAint run was accepted";
  } catch (const io::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("belongs to algorithm = \"random_search\""), std::string::npos) << e.what();
  }
  EXPECT_THROW(small({"step_size=0"}), io::ConfigError);  // its own range
  EXPECT_THROW(small({"batch=2"}), io::ConfigError);      // DePAint's key
  // Its facts: no communicator, so no MPI and no link model.
  EXPECT_THROW(small({"link_drop_rate=0.1"}), io::ConfigError);
}

TEST_F(RegisteredLearner, TrainsEvaluatesAndRecords) {
  const io::RunConfig config = small();
  run::TrainOptions options;
  options.out_dir = dir_.string();
  options.plot = false;
  options.catch_signals = false;
  const run::TrainResult r = run::train(config, options, nullptr);
  ASSERT_EQ(r.status, run::RunStatus::kCompleted) << r.message;
  EXPECT_EQ(r.iterations_done, 4);
  // The saved team loads and is evaluated by the learner's own team policy, reproducibly.
  const run::SavedTeam saved = run::load_saved_team(r.policy_path);
  EXPECT_EQ(saved.config.algorithm, "random_search");
  EXPECT_EQ(saved.policy.layer_sizes,
            (std::vector<int>{env::task_shape(config.task).state_dim, env::task_shape(config.task).num_actions}));
  const auto eval = run::evaluate(saved.config, saved.policy.theta, 5, config.problem.seed + 1000003);
  EXPECT_DOUBLE_EQ(eval.objective_return, r.summary["evaluation"]["objective_return"].get<double>());
  const auto again = run::evaluate(saved.config, saved.policy.theta, 5, config.problem.seed + 1000003);
  EXPECT_EQ(eval.objective_return, again.objective_return);
  // A rollout of it: the episodes eval scores, with each member's probabilities.
  const viz::Rollout rollout =
      viz::record_rollout(saved.config, saved.policy.theta, 5, config.problem.seed + 1000003, r.policy_path);
  ASSERT_EQ(rollout.episodes.size(), 5u);
  double returns = 0;
  for (const auto& ep : rollout.episodes) {
    returns += viz::team_return(ep, ep.steps.size());
    for (const auto& step : ep.steps)
      for (const auto& pr : step.prob) {
        double sum = 0;
        for (double p : pr) sum += p;
        EXPECT_NEAR(sum, 1.0, 1e-5);
      }
  }
  EXPECT_NEAR(returns / 5.0, eval.objective_return, 1e-9 * (1 + std::abs(returns)));
  // The untrained team is the learner's initial one.
  const auto untrained = viz::untrained_team(config);
  ASSERT_EQ(untrained.size(), 3u);
  EXPECT_EQ(untrained[0], toy::random_search_initial(config.learner_settings()));
}

TEST_F(RegisteredLearner, RunsAsASweep) {
  const auto spec = exp::parse_sweep(
      "algorithm = \"random_search\"\niterations = 2\nhorizon = 5\neval_episodes = 3\n"
      "[sweep]\nname = \"search\"\nseeds = [1, 2]\n[[sweep.axis]]\nname = \"step\"\n"
      "values = [{ label = \"small\", set = { random_search.step_size = 0.01 } },\n"
      "          { label = \"large\", set = { random_search.step_size = 0.3 } }]\n",
      "search.toml");
  exp::PlanOptions plan;
  plan.out_dir = dir_.string();
  const auto runs = exp::plan_runs(spec, plan);
  ASSERT_EQ(runs.size(), 4u);
  for (const auto& planned : runs) {
    const io::RunConfig c = io::load_config("", planned.overrides);
    EXPECT_EQ(c.algorithm, "random_search");
    run::TrainOptions options;
    options.out_dir = planned.dir;
    options.plot = false;
    options.catch_signals = false;
    const run::TrainResult r = run::train(c, options, nullptr);
    ASSERT_EQ(r.status, run::RunStatus::kCompleted) << r.message;
  }
  // Planned again: every run is complete (its config.toml reads back as the planned config).
  for (const auto& planned : exp::plan_runs(spec, plan)) EXPECT_TRUE(planned.complete) << planned.dir;
}

}  // namespace
}  // namespace depaint
