// End to end, the options beyond the paper (docs/algorithm.md) change nothing at their
// defaults, the diagnostics only add columns, an Adam run resumes bit for bit,
// `eval --controller` works and refuses bad input, and the shipped best config
// beats the paper's settings at a small budget by a stated margin.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "io/metrics.hpp"
#include "io/policy_file.hpp"
#include "support/test_support.hpp"

namespace {

namespace fs = std::filesystem;
using depaint::testing::run_command;

std::string train(const fs::path& out, const std::string& extra) {
  const auto r = run_command(DEPAINT_BIN, "train --quiet --no-plot --force --out " + out.string() +
                                              " --set threads=1 --set eval_episodes=10 " + extra);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return r.output;
}

// `depaint eval --json --policy POLICY ARGS`, which must succeed, parsed.
nlohmann::json eval_json(const std::string& policy, const std::string& args) {
  const auto r = run_command(DEPAINT_BIN, "eval --json --policy " + policy + " " + args);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return nlohmann::json::parse(r.output);
}

TEST(CliLearn, DiagnosticsOnlyAppendColumns) {
  depaint::testing::TempDir dir("learn-diag");
  const fs::path a = fs::path(dir.path()) / "a", b = fs::path(dir.path()) / "b";
  train(a, "--set iterations=15 --set seed=4");
  train(b, "--set iterations=15 --set seed=4 --set diagnostics=true");
  const auto ma = depaint::io::read_metrics_csv((a / "metrics.csv").string());
  const auto mb = depaint::io::read_metrics_csv((b / "metrics.csv").string());
  for (const auto& [name, values] : ma)
    if (name != "wall_seconds") EXPECT_EQ(values, mb.at(name)) << name;
  for (const char* name : {"diag_constraint_share", "diag_clip_rate", "diag_entropy", "diag_critic_c_mse",
                           "diag_peak_cost", "diag_step_rms", "diag_tracking_gap"}) {
    ASSERT_TRUE(mb.count(name)) << name;
    EXPECT_EQ(mb.at(name).size(), 16u);
  }
  EXPECT_EQ(mb.size(), ma.size() + 14);
  // A near-uniform start: the entropy is close to ln 5; shares and rates are fractions.
  EXPECT_NEAR(mb.at("diag_entropy")[0], 1.609, 0.02);
  for (double v : mb.at("diag_constraint_share")) EXPECT_TRUE(v >= 0 && v <= 1);
  for (double v : mb.at("diag_clip_rate")) EXPECT_TRUE(v >= 0 && v <= 1);
}

TEST(CliLearn, AdamEntropyAndNormalisationResumeBitForBit) {
  depaint::testing::TempDir dir("learn-resume");
  const fs::path straight = fs::path(dir.path()) / "straight", split = fs::path(dir.path()) / "split";
  const std::string opts =
      " --set seed=2 --set step_rule=adam --set eta1=0.001 --set entropy_coef=0.02"
      " --set normalize_advantages=true --set lambda_max=2 --set checkpoint_every=5";
  train(straight, "--set iterations=12" + opts);
  train(split, "--set iterations=5" + opts);
  const auto r =
      run_command(DEPAINT_BIN, "train --quiet --no-plot --resume " + split.string() + " --set iterations=12");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto ms = depaint::io::read_metrics_csv((straight / "metrics.csv").string());
  auto mr = depaint::io::read_metrics_csv((split / "metrics.csv").string());
  ms.erase("wall_seconds"), mr.erase("wall_seconds");
  EXPECT_EQ(ms, mr);
  // The options do move the numbers (so the comparison above is not of two paper runs).
  const fs::path paper = fs::path(dir.path()) / "paper";
  train(paper, "--set iterations=12 --set seed=2");
  auto mp = depaint::io::read_metrics_csv((paper / "metrics.csv").string());
  EXPECT_NE(mp.at("objective_return").back(), ms.at("objective_return").back());
}

// A linear schedule scales iteration t's rate by 1 - (t - 1)/T: the first
// iteration steps with the full rate (T = 1: the same policy as constant) and
// the second with less (T = 2: another policy).
TEST(CliLearn, LinearSchedulesStartAtTheFullRate) {
  depaint::testing::TempDir dir("learn-schedule");
  const std::string opts =
      " --set seed=3 --set step_rule=adam --set eta1=0.001"
      " --set entropy_coef=0.05 --set normalize_advantages=true";
  auto theta = [](const fs::path& run) { return depaint::io::read_policy_file((run / "policy.bin").string()).theta; };
  for (const std::string& schedule : {std::string("eta1_schedule"), std::string("entropy_schedule")})
    for (int iterations : {1, 2}) {
      const std::string tag = schedule + "-" + std::to_string(iterations);
      const fs::path constant = fs::path(dir.path()) / (tag + "-constant");
      const fs::path linear = fs::path(dir.path()) / (tag + "-linear");
      const std::string budget = " --set iterations=" + std::to_string(iterations);
      train(constant, opts + budget);
      train(linear, opts + budget + " --set " + schedule + "=linear");
      if (iterations == 1)
        EXPECT_EQ(theta(constant), theta(linear)) << tag;
      else
        EXPECT_NE(theta(constant), theta(linear)) << tag;
    }
}

// eval --actions mode takes each policy's most probable action: no draws, so the
// same episodes give other figures than sampling, and the JSON says which.
TEST(CliLearn, EvalWithModeActions) {
  depaint::testing::TempDir dir("learn-mode");
  const fs::path run = fs::path(dir.path()) / "run";
  train(run, "--set iterations=30 --set seed=5 --set step_rule=adam --set eta1=0.001");
  const std::string policy = (run / "policy.bin").string();
  auto eval = [&](const std::string& extra) { return eval_json(policy, "--episodes 200" + extra); };
  const auto sampled = eval(""), mode = eval(" --actions mode"), mode_again = eval(" --actions mode");
  EXPECT_EQ(sampled["actions"], "sample");
  EXPECT_EQ(mode["actions"], "mode");
  EXPECT_NE(sampled["objective_return"].get<double>(), mode["objective_return"].get<double>());
  EXPECT_EQ(mode["objective_return"].get<double>(), mode_again["objective_return"].get<double>());
  auto r = run_command(DEPAINT_BIN, "eval --policy " + policy + " --actions greedy");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--actions"), std::string::npos) << r.output;
  // summary.json says when its evaluation took the mode (and only then: the default file is unchanged).
  const auto summary = nlohmann::json::parse(depaint::testing::slurp(run / "summary.json"));
  EXPECT_FALSE(summary["evaluation"].contains("actions"));
  const fs::path mode_run = fs::path(dir.path()) / "mode_run";
  train(mode_run, "--set iterations=2 --set eval_actions=mode");
  EXPECT_EQ(nlohmann::json::parse(depaint::testing::slurp(mode_run / "summary.json"))["evaluation"]["actions"], "mode");
  r = run_command(DEPAINT_BIN, "eval --controller landmark --actions mode");
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

// eval --reward-mode scores a saved team under another env.reward_mode than its run's: the same
// episodes (same seed, same actions), so only R_i's figure moves; utilities and peaks stay.
TEST(CliLearn, EvalRescoresUnderAnotherRewardMode) {
  depaint::testing::TempDir dir("learn-reward-mode");
  const fs::path run = fs::path(dir.path()) / "run";
  train(run, "--set iterations=2 --set seed=5");
  const std::string policy = (run / "policy.bin").string();
  auto eval = [&](const std::string& extra) { return eval_json(policy, "--episodes 50 --seed 3" + extra); };
  const auto plain = eval(""), dense = eval(" --reward-mode dense"), sparse = eval(" --reward-mode sparse");
  EXPECT_FALSE(plain.contains("reward_mode"));
  EXPECT_EQ(sparse["reward_mode"], "sparse");
  EXPECT_EQ(plain["objective_return"].get<double>(), dense["objective_return"].get<double>());
  // Dense pays minus distances (negative here); sparse counts steps on a landmark (never negative).
  EXPECT_LT(dense["objective_return"].get<double>(), 0.0);
  EXPECT_GE(sparse["objective_return"].get<double>(), 0.0);
  for (const char* same : {"utility_return", "constraint_violation", "peak_violation_rate"})
    EXPECT_EQ(dense[same].get<double>(), sparse[same].get<double>()) << same;
  auto r = run_command(DEPAINT_BIN, "eval --policy " + policy + " --reward-mode sometimes");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--reward-mode"), std::string::npos) << r.output;
  r = run_command(DEPAINT_BIN, "eval --controller landmark --reward-mode sparse");
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

TEST(CliLearn, EvalScoresTheViolationWithAnotherPeakPenalty) {
  depaint::testing::TempDir dir("learn-peak-penalty");
  const fs::path run = fs::path(dir.path()) / "run";
  train(run, "--set iterations=2 --set seed=5");  // an untrained team: it leaves the box often
  const std::string policy = (run / "policy.bin").string();
  auto eval = [&](const std::string& extra) { return eval_json(policy, "--episodes 50 --seed 3" + extra); };
  const auto plain = eval(""), m20 = eval(" --peak-penalty 20"), m0 = eval(" --peak-penalty 0"),
             m40 = eval(" --peak-penalty 40");
  EXPECT_FALSE(plain.contains("peak_penalty"));  // the run's M (the paper's 20): output as before
  EXPECT_EQ(m40["peak_penalty"].get<double>(), 40.0);
  EXPECT_EQ(plain["constraint_violation"].get<double>(), m20["constraint_violation"].get<double>());
  ASSERT_GT(m0["peak_violation_rate"].get<double>(), 0.0);
  // Each step out of the box costs M in Chat: the violation grows with M, nothing else moves.
  EXPECT_LT(m0["constraint_violation"].get<double>(), m20["constraint_violation"].get<double>());
  EXPECT_LT(m20["constraint_violation"].get<double>(), m40["constraint_violation"].get<double>());
  for (const char* same : {"objective_return", "utility_return", "peak_violation_rate"}) {
    EXPECT_EQ(m0[same].get<double>(), m40[same].get<double>()) << same;
    EXPECT_EQ(plain[same].get<double>(), m40[same].get<double>()) << same;
  }
  auto r = run_command(DEPAINT_BIN, "eval --policy " + policy + " --peak-penalty -1");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--peak-penalty"), std::string::npos) << r.output;
  r = run_command(DEPAINT_BIN, "eval --controller landmark --peak-penalty 5");
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

TEST(CliLearn, BadValuesOfTheNewKeysAreClearErrors) {
  depaint::testing::TempDir dir("learn-bad");
  for (const std::string& bad :
       {std::string("step_rule=newton"), std::string("adam_beta1=1"), std::string("adam_eps=0"),
        std::string("entropy_coef=-1"), std::string("eta1_schedule=cosine"), std::string("entropy_schedule=exp"),
        std::string("eval_actions=argmax")}) {
    const auto r = run_command(DEPAINT_BIN, "train --quiet --no-plot --out " + dir.path() + "/x --set " + bad);
    EXPECT_EQ(r.exit_code, 2) << bad << ": " << r.output;
    const std::string key = bad.substr(0, bad.find('='));
    EXPECT_NE(r.output.find(key), std::string::npos) << r.output;
  }
}

TEST(CliLearn, EvalController) {
  auto r = run_command(DEPAINT_BIN, "eval --controller landmark --episodes 200 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["controller"], "landmark");
  EXPECT_GT(j["objective_return"].get<double>(), -40.0);
  r = run_command(DEPAINT_BIN, "eval --controller greedy_pursuit --set env.name=predator_prey --episodes 20");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = run_command(DEPAINT_BIN, "eval --controller nope");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("random, landmark"), std::string::npos) << r.output;
  r = run_command(DEPAINT_BIN, "eval --controller spread --set agents=5 --episodes 10");  // no velocities
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("set env.observe_velocity = true"), std::string::npos) << r.output;
  r = run_command(DEPAINT_BIN, "eval --controller spread --set agents=5 --set env.observe_velocity=true --episodes 10");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = run_command(DEPAINT_BIN, "eval");
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

double evaluation_objective(const fs::path& run) {
  const auto j = nlohmann::json::parse(depaint::testing::slurp(run / "summary.json"));
  return j["evaluation"]["objective_return"].get<double>();
}

// The shipped best settings against the paper's at the same small budget: 300
// iterations, 3 agents, ring, seed 1, 300 evaluation episodes (about 40 s for both: the
// file's batch at 3 agents is 160, 16x the paper's steps per iteration). Both on the file's
// task (velocities in the state): the margin is the learner settings', not the sensors'.
// Measured (evaluation objective, violation; the schedules span the 300 iterations):
// seed 1 best -37.6, 0.41 vs paper -57.2, 16.5; seed 2 best -39.6, 0.15 vs paper -58.2,
// 15.5 (positions only, before issue 24's velocities: -37.4, 1.12 vs -57.4, 12.6 and
// -38.8, 0.16 vs -57.8, 14.7). Asserted: 10 points of objective and half the violation
// (smallest measured: 18.5 points, a fortieth of the violation).
TEST(CliLearn, BestConfigBeatsThePapersSettingsAtASmallBudget) {
  depaint::testing::TempDir dir("learn-best");
  const fs::path best = fs::path(dir.path()) / "best", paper = fs::path(dir.path()) / "paper";
  const std::string budget = " --set iterations=300 --set seed=1 --set eval_episodes=300 --set threads=1";
  const std::string config = std::string(DEPAINT_SOURCE_DIR) + "/configs/cooperative_navigation_best.toml";
  // Both evaluated by sampling their actions: the margin is the learner's, not the evaluation protocol's.
  auto r = run_command(DEPAINT_BIN, "train --quiet --no-plot --config " + config + " --out " + best.string() + budget +
                                        " --set eval_actions=sample");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run_command(DEPAINT_BIN,
                  "train --quiet --no-plot --out " + paper.string() + budget + " --set env.observe_velocity=true");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const double b = evaluation_objective(best), p = evaluation_objective(paper);
  EXPECT_GT(b, p + 10.0) << "best " << b << ", paper's settings " << p;
  auto violation = [](const fs::path& run) {
    return nlohmann::json::parse(depaint::testing::slurp(run / "summary.json"))["evaluation"]["constraint_violation"]
        .get<double>();
  };
  EXPECT_LT(violation(best), 0.5 * violation(paper));
}

}  // namespace
