// The depaint binary end to end: reproducibility of metrics.csv, the files a
// run leaves, eval of a saved policy, and clear errors with non-zero exits.
#include <gtest/gtest.h>

#include "support/test_support.hpp"

#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

using Result = depaint::testing::CommandResult;
Result run(const std::string& args) { return depaint::testing::run_command(DEPAINT_BIN, args); }

using depaint::testing::slurp;

using depaint::testing::metrics_without_wall;

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("depaint_cli_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string small(const std::string& out) const {
    return "train --quiet --no-plot --out " + (dir_ / out).string() +
           " --set iterations=6 --set batch=3 --set horizon=6 --set eval_episodes=4";
  }
  fs::path dir_;
};

TEST_F(CliTest, SameSeedAndConfigGiveTheSameMetricsBitForBit) {
  const Result a = run(small("a") + " --set seed=3 --set threads=1");
  const Result b = run(small("b") + " --set seed=3 --set threads=2");
  ASSERT_EQ(a.exit_code, 0) << a.output;
  ASSERT_EQ(b.exit_code, 0) << b.output;
  const std::string ma = metrics_without_wall(dir_ / "a" / "metrics.csv");
  EXPECT_EQ(ma, metrics_without_wall(dir_ / "b" / "metrics.csv"));
  // The parameters (after the two header lines; the embedded config differs in `threads`).
  auto payload = [](const std::string& bin) { return bin.substr(bin.find('\n', bin.find('\n') + 1) + 1); };
  const std::string pa = payload(slurp(dir_ / "a" / "policy.bin"));
  EXPECT_GT(pa.size(), 100000u);
  EXPECT_TRUE(pa == payload(slurp(dir_ / "b" / "policy.bin"))) << "policy parameters differ";
  // 7 rows (initialisation + 6 iterations) and a header.
  EXPECT_EQ(std::count(ma.begin(), ma.end(), '\n'), 8);
  const Result c = run(small("c") + " --set seed=4");
  ASSERT_EQ(c.exit_code, 0) << c.output;
  EXPECT_NE(ma, metrics_without_wall(dir_ / "c" / "metrics.csv"));
}

TEST_F(CliTest, RunLeavesResolvedConfigMetricsPolicyAndSummaryAndEvalReadsThePolicy) {
  const Result r = run(small("run") + " --set agents=4 --set topology=dense --set beta=1");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* f : {"config.toml", "metrics.csv", "policy.bin", "summary.json"})
    EXPECT_TRUE(fs::exists(dir_ / "run" / f)) << f;
  const std::string config = slurp(dir_ / "run" / "config.toml");
  EXPECT_NE(config.find("agents = 4"), std::string::npos);
  EXPECT_NE(config.find("topology = \"dense\""), std::string::npos);
  EXPECT_NE(config.find("beta = 1.0"), std::string::npos);
  // Nothing half-written is left behind.
  for (const auto& e : fs::directory_iterator(dir_ / "run"))
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
  const Result e = run("eval --policy " + (dir_ / "run" / "policy.bin").string() + " --episodes 5 --seed 1");
  ASSERT_EQ(e.exit_code, 0) << e.output;
  EXPECT_NE(e.output.find("objective_return"), std::string::npos) << e.output;
  EXPECT_NE(e.output.find("4 agents"), std::string::npos) << e.output;
  // The resolved config trains again as it is.
  const Result again = run("train --quiet --no-plot --config " + (dir_ / "run" / "config.toml").string() + " --out " +
                           (dir_ / "again").string() + " --set iterations=1");
  EXPECT_EQ(again.exit_code, 0) << again.output;
}

// Ctrl-C (SIGINT) or SIGTERM between iterations: exit 130 with every reported
// row and the policy on disk, for both learners (one loop serves them).
TEST_F(CliTest, InterruptStopsCleanlyAndKeepsWhatWasReported) {
  for (const std::string algorithm : {"depaint", "cmix"}) {
    const fs::path out = dir_ / ("stopped_" + algorithm);
    const std::string script = std::string(DEPAINT_BIN) + " train --quiet --no-plot --out " + out.string() +
                               " --set algorithm=" + algorithm + " --set iterations=1000000 & pid=$!; sleep 1.5; " +
                               "kill -INT $pid; wait $pid; echo exit=$?";
    const auto r = depaint::testing::run_command("bash", "-c '" + script + "'");
    EXPECT_NE(r.output.find("exit=130"), std::string::npos) << algorithm << ": " << r.output;
    EXPECT_NE(r.output.find("interrupted after iteration"), std::string::npos) << r.output;
    const std::string metrics = slurp(out / "metrics.csv");
    EXPECT_GT(std::count(metrics.begin(), metrics.end(), '\n'), 2) << algorithm;
    EXPECT_TRUE(fs::exists(out / "policy.bin")) << algorithm;
    EXPECT_FALSE(fs::exists(out / "summary.json")) << algorithm;  // not a finished run
  }
}

// One iteration can last as long as the user asks (depaint.critic_epochs =
// 10^9): the first SIGTERM waits for its end, a second one 5 s or more later ends
// the process at once (issue 28 audit: `timeout` and Ctrl-C could not stop such a
// run); one right after the first (a sweep forwarding a terminal's Ctrl-C) waits too.
TEST_F(CliTest, SecondSignalEndsARunStuckInALongIteration) {
  const fs::path out = dir_ / "long_iteration";
  const std::string script =
      std::string(DEPAINT_BIN) + " train --quiet --no-plot --out " + out.string() +
      " --set iterations=2 --set batch=2 --set horizon=5 --set critic_epochs=1000000000" +
      " & pid=$!; (sleep 30; kill -9 $pid) > /dev/null 2>&1 & dog=$!; sleep 1.5; kill -TERM $pid; " +
      "sleep 0.2; kill -TERM $pid; sleep 1; kill -0 $pid && echo alive_after_duplicate; sleep 5; " +
      "kill -TERM $pid; wait $pid; echo exit=$?; kill $dog 2> /dev/null";
  const auto r = depaint::testing::run_command("bash", "-c '" + script + "'");
  EXPECT_NE(r.output.find("alive_after_duplicate"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("exit=143"), std::string::npos) << r.output;  // SIGTERM's own exit, not the watchdog's 137
}

using depaint::testing::BadInput;

TEST_F(CliTest, BadInputGetsAClearErrorAndANonZeroExit) {
  const fs::path bad_toml = dir_ / "bad.toml";
  std::ofstream(bad_toml) << "iterations = 10\nbogus_key = 3\n";
  const fs::path bad_graph = dir_ / "graph.txt";
  std::ofstream(bad_graph) << "0 1\n1 x\n";
  const fs::path not_a_dir = dir_ / "file";
  std::ofstream(not_a_dir) << "x";
  const fs::path garbage_policy = dir_ / "garbage.bin";
  std::ofstream(garbage_policy) << "not a policy";
  const std::vector<BadInput> cases = {
      {small("x") + " --set beta=0", "beta"},
      {small("x") + " --set beta=1.5", "beta"},
      {small("x") + " --set agents=1", "agents"},
      {small("x") + " --set horizon=0", "horizon"},
      {small("x") + " --set batch=-2", "batch"},
      {small("x") + " --set eta1=-0.1", "eta1"},
      {small("x") + " --set eta2=-1", "eta2"},
      {small("x") + " --set critic_lr=-1", "critic_lr"},
      {small("x") + " --set nonsense=1", "nonsense"},
      {small("x") + " --set iterations=many", "iterations"},
      {small("x") + " --set topology=star", "star"},
      {small("x") + " --set topology=file:" + bad_graph.string(), "line 2"},
      {small("x") + " --set topology=file:/does/not/exist.txt", "/does/not/exist.txt"},
      {"train --quiet --config " + bad_toml.string(), "bogus_key"},
      {"train --quiet --config /does/not/exist.toml", "exist.toml"},
      {"train --quiet --no-plot --set iterations=1 --out " + (not_a_dir / "sub").string(), not_a_dir.string()},
      {"eval --policy /does/not/exist.bin", "exist.bin"},
      {"eval --policy " + garbage_policy.string(), garbage_policy.string()},
  };
  depaint::testing::expect_clear_errors(DEPAINT_BIN, cases);
}

}  // namespace

namespace {

std::vector<std::string> checkpoint_names(const fs::path& agent_dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(agent_dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

TEST_F(CliTest, OldCheckpointsArePrunedAndThePrunedRunStillResumesExactly) {
  const std::string every = " --set checkpoint_every=2 --quiet";
  // Default checkpoint_keep = 2: of iterations 0, 2, 4, 6 each agent keeps 4 and 6.
  Result r = run(small("kept") + every);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (int a = 0; a < 3; ++a)
    EXPECT_EQ(checkpoint_names(dir_ / "kept" / "checkpoints" / ("agent" + std::to_string(a))),
              (std::vector<std::string>{"iter4.bin", "iter6.bin"}))
        << a;
  // checkpoint_keep = 0 keeps every one.
  r = run(small("all") + every + " --set checkpoint_keep=0");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(checkpoint_names(dir_ / "all" / "checkpoints" / "agent1"),
            (std::vector<std::string>{"iter0.bin", "iter2.bin", "iter4.bin", "iter6.bin"}));
  // Continue the pruned run to 10 iterations (keep may change on resume): the
  // same policy as one uninterrupted 10-iteration run, and again only the newest kept.
  r = run(small("full") + every + " --set iterations=10 --set checkpoint_keep=3");  // same embedded config
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run("train --quiet --no-plot --resume " + (dir_ / "kept").string() +
          " --set iterations=10 --set batch=3 --set horizon=6 --set eval_episodes=4 --set checkpoint_every=2"
          " --set checkpoint_keep=3");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("resumed from the checkpoints of iteration 6"), std::string::npos) << r.output;
  EXPECT_EQ(slurp(dir_ / "kept" / "policy.bin"), slurp(dir_ / "full" / "policy.bin"));
  EXPECT_EQ(metrics_without_wall(dir_ / "kept" / "metrics.csv"), metrics_without_wall(dir_ / "full" / "metrics.csv"));
  EXPECT_EQ(checkpoint_names(dir_ / "kept" / "checkpoints" / "agent2"),
            (std::vector<std::string>{"iter10.bin", "iter6.bin", "iter8.bin"}));
  // A negative count is bad input.
  r = run(small("neg") + " --set checkpoint_keep=-1");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("checkpoint_keep = -1 is out of range"), std::string::npos) << r.output;
}

}  // namespace
