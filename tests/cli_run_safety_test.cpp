// What `depaint train` does to protect a user's runs: a folder that holds a run
// is not replaced without --force, two runs cannot share a folder, --resume
// takes the run's own settings and refuses to silently rerun a finished run,
// damaged checkpoints and metrics are refused, SIGHUP keeps what was reported,
// and stale temporaries of killed writes are cleaned up.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "support/test_support.hpp"

namespace {

namespace fs = std::filesystem;
using depaint::testing::metrics_without_wall;
using depaint::testing::slurp;
using Result = depaint::testing::CommandResult;
Result run(const std::string& args) { return depaint::testing::run_command(DEPAINT_BIN, args); }

class RunSafety : public depaint::testing::FileFixture {
 protected:
  std::string train(const std::string& out, const std::string& extra = "") const {
    return "train --quiet --no-plot --out " + (dir_ / out).string() +
           " --set batch=3 --set horizon=6 --set eval_episodes=4 " + extra;
  }
};

TEST_F(RunSafety, AFolderHoldingARunIsNotReplacedWithoutForce) {
  Result r = run(train("a", "--set iterations=3"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string policy = slurp(dir_ / "a/policy.bin");
  r = run(train("a", "--set iterations=3 --set seed=9"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "already holds a run (config.toml); give --force to replace it, or --resume");
  EXPECT_EQ(slurp(dir_ / "a/policy.bin"), policy) << "the refused run touched the folder";
  r = run(train("a", "--set iterations=3 --set seed=9 --force"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(slurp(dir_ / "a/policy.bin"), policy);
}

TEST_F(RunSafety, ASecondRunIntoTheSameFolderIsRefusedWhileTheFirstHoldsIt) {
  const std::string first = std::string(DEPAINT_BIN) + " " + train("busy", "--set iterations=1000000");
  const std::string script = first +
                             " > /dev/null 2>&1 & pid=$!; "
                             "while [ ! -f " +
                             (dir_ / "busy/config.toml").string() + " ]; do sleep 0.1; done; sleep 0.5; " +
                             DEPAINT_BIN + " " + train("busy", "--set iterations=3 --force") +
                             "; echo second=$?; kill -TERM $pid; wait $pid; echo first=$?";
  const auto r = depaint::testing::run_command("bash", "-c '" + script + "'");
  EXPECT_CONTAINS(r.output, "is in use by another depaint run (pid ");
  EXPECT_CONTAINS(r.output, "second=2");
  EXPECT_CONTAINS(r.output, "first=130");
  // The first run's files are its own: its config says iterations = 1000000.
  EXPECT_CONTAINS(slurp(dir_ / "busy/config.toml"), "iterations = 1000000");
  // A killed run leaves no lock behind.
  const std::string kill9 = std::string(DEPAINT_BIN) + " " + train("killed", "--set iterations=1000000") +
                            " > /dev/null 2>&1 & pid=$!; sleep 1; kill -KILL $pid; wait $pid; " + DEPAINT_BIN + " " +
                            train("killed", "--set iterations=2 --force") + "; echo after=$?";
  const auto k = depaint::testing::run_command("bash", "-c '" + kill9 + "'");
  EXPECT_CONTAINS(k.output, "after=0");
}

TEST_F(RunSafety, ResumeTakesTheRunsOwnSettingsAndExtendsAFinishedRunOnlyWhenAsked) {
  const std::string every = " --set checkpoint_every=3";
  ASSERT_EQ(run(train("full", "--set iterations=10" + every)).exit_code, 0);
  Result r = run(train("short", "--set iterations=6" + every));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // A bare --resume of a finished run would rerun nothing; it is refused and changes nothing.
  const std::string summary = slurp(dir_ / "short/summary.json");
  r = run("train --quiet --no-plot --resume " + (dir_ / "short").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "the run is finished (6 iterations); give --set iterations=N with N > 6 to extend it");
  EXPECT_EQ(slurp(dir_ / "short/summary.json"), summary);
  // Extending: only iterations is given; batch, horizon, checkpoint_every come from the run's config.toml.
  r = run("train --quiet --no-plot --resume " + (dir_ / "short").string() + " --set iterations=10");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_CONTAINS(r.output, "resumed from the checkpoints of iteration 6");
  EXPECT_EQ(metrics_without_wall(dir_ / "short/metrics.csv"), metrics_without_wall(dir_ / "full/metrics.csv"));
  EXPECT_EQ(slurp(dir_ / "short/policy.bin"), slurp(dir_ / "full/policy.bin"));
  // A setting that changes results is refused, naming it.
  r = run("train --quiet --no-plot --resume " + (dir_ / "short").string() + " --set iterations=12 --set horizon=7");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "cannot change on resume: horizon (6 vs 7)");
}

TEST_F(RunSafety, ResumeRefusesMissingOrDamagedMetricsAndCheckpoints) {
  const std::string every = "--set iterations=6 --set checkpoint_every=3";
  for (const char* name : {"gone", "nan", "flipped"}) ASSERT_EQ(run(train(name, every)).exit_code, 0);
  const std::string more = " --set iterations=8";
  // metrics.csv deleted (this crashed with SIGSEGV before).
  fs::remove(dir_ / "gone/metrics.csv");
  Result r = run("train --quiet --no-plot --resume " + (dir_ / "gone").string() + more);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "metrics.csv is missing");
  // A row with nan and 1e300 in its counters.
  {
    std::string text = slurp(dir_ / "nan/metrics.csv");
    const auto second_line = text.find('\n') + 1;
    text.replace(second_line, text.find(',', text.find(',', second_line) + 1) - second_line, "nan,1e300");
    std::ofstream(dir_ / "nan/metrics.csv", std::ios::binary) << text;
  }
  r = run("train --quiet --no-plot --resume " + (dir_ / "nan").string() + more);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "metrics.csv:2: iteration must be 0");
  // Four flipped bytes in the middle of a checkpoint.
  const fs::path ck = dir_ / "flipped/checkpoints/agent1/iter6.bin";
  std::string bytes = slurp(ck);
  ASSERT_GT(bytes.size(), 1000u);
  for (std::size_t k = 0; k < 4; ++k) bytes[bytes.size() / 2 + k] ^= 0x5a;
  std::ofstream(ck, std::ios::binary) << bytes;
  r = run("train --quiet --no-plot --resume " + (dir_ / "flipped").string() + more);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "iter6.bin: damaged (its checksum does not match its contents)");
}

TEST_F(RunSafety, HangupStopsTheRunLikeSigtermAndStaleTemporariesAreRemoved) {
  ASSERT_EQ(run(train("hup", "--set iterations=2")).exit_code, 0);
  std::ofstream(dir_ / "hup/policy.bin.tmp.4242") << "left by a killed write";
  const std::string script = std::string(DEPAINT_BIN) + " " + train("hup", "--set iterations=1000000 --force") +
                             " & pid=$!; sleep 1.5; kill -HUP $pid; wait $pid; echo exit=$?";
  const auto r = depaint::testing::run_command("bash", "-c '" + script + "'");
  EXPECT_CONTAINS(r.output, "exit=130");
  EXPECT_CONTAINS(r.output, "interrupted after iteration");
  EXPECT_GT(metrics_without_wall(dir_ / "hup/metrics.csv").size(), 100u);
  EXPECT_TRUE(fs::exists(dir_ / "hup/policy.bin"));
  EXPECT_FALSE(fs::exists(dir_ / "hup/policy.bin.tmp.4242"));
}

}  // namespace
