// What the tool prints and records about itself: --version, the build in every
// output, --quiet, the sections a resolved config shows, and plural wording.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "support/test_support.hpp"

namespace {

namespace fs = std::filesystem;
using depaint::testing::slurp;
using Result = depaint::testing::CommandResult;
Result run(const std::string& args) { return depaint::testing::run_command(DEPAINT_BIN, args); }

class CliOutput : public depaint::testing::FileFixture {};

TEST_F(CliOutput, VersionNamesTheVersionCommitAndBuildTypeAndEveryOutputRecordsIt) {
  const Result v = run("--version");
  EXPECT_EQ(v.exit_code, 0) << v.output;
  EXPECT_EQ(v.output.rfind("depaint 0.1.0 (commit ", 0), 0u) << v.output;
  const std::string commit = v.output.substr(22, v.output.find(',') - 22);
  EXPECT_FALSE(commit.empty());
  const Result r = run("train --quiet --no-plot --out " + (dir_ / "a").string() +
                       " --set iterations=2 --set batch=2 --set horizon=4 --set eval_episodes=1");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string line = v.output.substr(0, v.output.find('\n'));
  EXPECT_CONTAINS(slurp(dir_ / "a/config.toml"), "# written by " + line);
  const auto summary = nlohmann::json::parse(slurp(dir_ / "a/summary.json"));
  EXPECT_EQ(summary["depaint"]["commit"].get<std::string>(), commit);
  const std::string policy = slurp(dir_ / "a/policy.bin");
  EXPECT_CONTAINS(policy.substr(0, policy.find('\n', policy.find('\n') + 1)), "\"commit\":\"" + commit + "\"");
  // --quiet prints the results but not the resolved configuration; wording is singular for one.
  EXPECT_EQ(r.output.find("# resolved configuration"), std::string::npos) << r.output;
  EXPECT_CONTAINS(r.output, "# results");
  EXPECT_CONTAINS(r.output, "evaluation (1 episode, ");
}

TEST_F(CliOutput, TheResolvedConfigShowsOnlyTheSectionsThatApply) {
  Result r = run("train --no-plot --out " + (dir_ / "d").string() +
                 " --set iterations=1 --set batch=2 --set horizon=4 --set eval_episodes=2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_CONTAINS(r.output, "# resolved configuration");
  EXPECT_EQ(r.output.find("[cmix]"), std::string::npos) << r.output;
  EXPECT_CONTAINS(r.output, "evaluation (2 episodes, ");
  // A key of the other learner is refused instead of ignored.
  r = run("train --no-plot --out " + (dir_ / "e").string() + " --set lr=0.1");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "cmix.lr belongs to algorithm = \"cmix\", not \"depaint\"");
  EXPECT_FALSE(fs::exists(dir_ / "e"));
}

TEST_F(CliOutput, EvalReportsAStandardErrorBesideEachMean) {
  ASSERT_EQ(run("train --quiet --no-plot --out " + (dir_ / "p").string() +
                " --set iterations=1 --set batch=2 --set horizon=4 --set eval_episodes=2")
                .exit_code,
            0);
  Result r = run("eval --policy " + (dir_ / "p/policy.bin").string() + " --episodes 30");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_CONTAINS(r.output, "each figure \u00b1 its standard error");
  EXPECT_CONTAINS(r.output, "objective_return      ");
  r = run("eval --policy " + (dir_ / "p/policy.bin").string() + " --episodes 30 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  for (const char* k : {"objective_return", "utility_return", "constraint_violation", "peak_violation_rate"}) {
    EXPECT_TRUE(j.contains(k)) << k;
    EXPECT_GT(j["standard_error"][k].get<double>(), 0.0) << k;
  }
}

}  // namespace

namespace {

// One description per key: docs/config.md's table is what `depaint config-keys --markdown` prints.
TEST(CliConfigKeys, TheDocsTableIsTheRegisteredKeys) {
  const Result r = run("config-keys --markdown");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string docs = slurp(fs::path(DEPAINT_SOURCE_DIR) / "docs/config.md");
  EXPECT_NE(docs.find(r.output), std::string::npos)
      << "docs/config.md's key table differs from `depaint config-keys --markdown`; paste its output there";
  EXPECT_NE(r.output.find("| `horizon` |  | integer [1, inf) | `20` |"), std::string::npos) << r.output;
}

}  // namespace
