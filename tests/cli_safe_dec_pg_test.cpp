// algorithm = "safe_dec_pg" through the depaint binary: bad [safe_dec_pg] values are refused
// naming the key; checkpoints and --resume continue bit for bit; eval (sampled and most
// probable actions), rollout and render, and a sweep with its report run it.
#include <gtest/gtest.h>

#include "support/test_support.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

using Result = depaint::testing::CommandResult;
Result run(const std::string& args) { return depaint::testing::run_command(DEPAINT_BIN, args); }
using depaint::testing::metrics_without_wall;
using depaint::testing::slurp;

class SafeDecPgCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("depaint_sdpg_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string small(const std::string& out, int iterations = 6) const {
    return "train --quiet --no-plot --out " + (dir_ / out).string() +
           " --set algorithm=safe_dec_pg --set iterations=" + std::to_string(iterations) +
           " --set trajectories=3 --set horizon=6 --set eval_episodes=4";
  }
  fs::path dir_;
};

TEST_F(SafeDecPgCli, BadValuesAreRefusedNamingTheKey) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"trajectories=0", "safe_dec_pg.trajectories = 0 is out of range [1, inf)"},
      {"primal_rate=-1", "safe_dec_pg.primal_rate = -1 is out of range [0, inf)"},
      {"dual_perturbation=-0.5", "safe_dec_pg.dual_perturbation = -0.5 is out of range [0, inf)"},
      {"estimator=ppo", "safe_dec_pg.estimator: unknown value \"ppo\"; expected reinforce | gae"},
      {"trace_decay=2", "safe_dec_pg.trace_decay = 2 is out of range [0, 1]"},
      // Leaves MAPPO-L and IPPO-L share have no alias: written in full.
      {"safe_dec_pg.fold_peak=3", "safe_dec_pg.fold_peak: expected a boolean"},
      {"eval_rule=greedy", "safe_dec_pg.eval_rule: unknown value \"greedy\"; expected sample | mode"},
      {"safe_dec_pg.multiplier_init=2 --set safe_dec_pg.multiplier_max=1",
       "safe_dec_pg.multiplier_init, safe_dec_pg.multiplier_max: safe_dec_pg.multiplier_init = 2 lies above"},
      {"safe_dec_pg.step_size=1", "unknown key safe_dec_pg.step_size"},
  };
  for (const auto& [set, message] : cases) {
    const Result r = run(small("bad") + " --set " + set);
    EXPECT_EQ(r.exit_code, 2) << set << ": " << r.output;
    EXPECT_NE(r.output.find(message), std::string::npos) << set << ": " << r.output;
  }
  // Its keys belong to it: under DePAint they are refused, naming the owner.
  const Result r = run("train --quiet --no-plot --out " + (dir_ / "other").string() + " --set trajectories=3");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("safe_dec_pg.trajectories belongs to algorithm = \"safe_dec_pg\""), std::string::npos)
      << r.output;
}

TEST_F(SafeDecPgCli, ResumeFromCheckpointsEqualsTheUninterruptedRun) {
  const std::string every = " --set checkpoint_every=2";
  Result r = run(small("full", 10) + every);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run(small("part", 6) + every);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run("train --quiet --no-plot --resume " + (dir_ / "part").string() +
          " --set iterations=10 --set trajectories=3 --set horizon=6 --set eval_episodes=4" + every);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("resumed from the checkpoints of iteration 6"), std::string::npos) << r.output;
  EXPECT_EQ(slurp(dir_ / "part" / "policy.bin"), slurp(dir_ / "full" / "policy.bin"));
  EXPECT_EQ(metrics_without_wall(dir_ / "part" / "metrics.csv"), metrics_without_wall(dir_ / "full" / "metrics.csv"));
}

TEST_F(SafeDecPgCli, EvalRolloutRenderAndSweepRunIt) {
  Result r = run(small("run"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string policy = (dir_ / "run" / "policy.bin").string();
  const Result sampled = run("eval --policy " + policy + " --episodes 20 --json");
  const Result mode = run("eval --policy " + policy + " --episodes 20 --json --actions mode");
  ASSERT_EQ(sampled.exit_code, 0) << sampled.output;
  ASSERT_EQ(mode.exit_code, 0) << mode.output;
  EXPECT_NE(sampled.output.find("objective_return"), std::string::npos) << sampled.output;
  EXPECT_NE(sampled.output, mode.output);  // the most probable actions are another team's behaviour
  // The run's own eval_rule is the default of eval.
  r = run(small("mode_run") + " --set eval_rule=mode");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(run("eval --policy " + (dir_ / "mode_run" / "policy.bin").string() + " --episodes 20 --json").output,
            run("eval --policy " + (dir_ / "mode_run" / "policy.bin").string() + " --episodes 20 --json --actions mode")
                .output);

  const std::string rollout = (dir_ / "r.jsonl").string();
  r = run("rollout --policy " + policy + " --episodes 2 --out " + rollout);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run("render " + rollout + " --out " + (dir_ / "r.png").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir_ / "r.png"));

  const fs::path sweep = dir_ / "sweep.toml";
  {
    std::ofstream f(sweep);
    f << "iterations = 3\nhorizon = 6\neval_episodes = 4\n[depaint]\nbatch = 3\n[safe_dec_pg]\ntrajectories = 3\n"
         "[sweep]\nname = \"t\"\nseeds = [0]\n[[sweep.axis]]\nname = \"algorithm\"\nvalues = [\n"
         "  { label = \"DePAint\", set = { algorithm = \"depaint\" } },\n"
         "  { label = \"Safe-Dec-PG\", set = { algorithm = \"safe_dec_pg\" } },\n]\n"
         "[sweep.report]\ntitle = \"t\"\ncurves = [\"algorithm\"]\n";
  }
  r = run("sweep " + sweep.string() + " --jobs 1 --out " + (dir_ / "sw").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run("report " + (dir_ / "sw").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string table = slurp(dir_ / "sw" / "report" / "report.md");
  EXPECT_NE(table.find("Safe-Dec-PG"), std::string::npos) << table;
}

}  // namespace
