// depaint rollout / render end to end: a trained and an untrained team are
// recorded and drawn, the same seed gives the same file, and bad input gets a
// clear error naming the file or key with a non-zero exit.
#include <gtest/gtest.h>
#include <cstdlib>

#include "support/test_support.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;

using Result = depaint::testing::CommandResult;
Result run(const std::string& args) { return depaint::testing::run_command(DEPAINT_BIN, args); }

using depaint::testing::slurp;

std::uint32_t be32(const std::string& s, std::size_t at) {
  std::uint32_t v = 0;
  for (int k = 0; k < 4; ++k) v = (v << 8) | static_cast<unsigned char>(s[at + k]);
  return v;
}

class CliRollout : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("depaint_cli_rollout_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // One tiny 3-agent training run shared by the tests.
    const Result r = run("train --quiet --no-plot --out " + (dir_ / "run").string() +
                         " --set iterations=2 --set batch=2 --set horizon=5 --set eval_episodes=2");
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static std::string policy() { return (dir_ / "run" / "policy.bin").string(); }
  static fs::path dir_;
};
fs::path CliRollout::dir_;

TEST_F(CliRollout, RecordsATrainedTeamAndRendersTheSummaryAndTheAnimation) {
  const fs::path out = dir_ / "trained.jsonl";
  const Result r = run("rollout --policy " + policy() + " --episodes 2 --seed 3 --set horizon=8 --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string text = slurp(out);
  std::istringstream lines(text);
  std::string header;
  std::getline(lines, header);
  EXPECT_EQ(header.rfind("{\"kind\":\"header\",\"format\":\"depaint-rollout\",\"version\":1", 0), 0u) << header;
  EXPECT_NE(header.find("\"num_agents\":3"), std::string::npos);
  EXPECT_NE(header.find("\"horizon\":8"), std::string::npos);
  EXPECT_NE(header.find("\"policy\":\"" + policy() + "\""), std::string::npos);
  // Two episode lines, up to 8 step lines each.
  std::size_t episode_lines = 0, step_lines = 0;
  for (std::string line; std::getline(lines, line);) {
    episode_lines += line.rfind("{\"kind\":\"episode\"", 0) == 0;
    step_lines += line.rfind("{\"kind\":\"step\"", 0) == 0;
  }
  EXPECT_EQ(episode_lines, 2u);
  EXPECT_GE(step_lines, 2u);
  EXPECT_LE(step_lines, 16u);

  const fs::path png = dir_ / "trained.png";
  const Result d = run("render " + out.string() + " --out " + png.string() + " --episode 1 --size 120");
  ASSERT_EQ(d.exit_code, 0) << d.output;
  const std::string summary = slurp(png), anim = slurp(dir_ / "trained_anim.png");
  ASSERT_GT(summary.size(), 24u);
  EXPECT_EQ(summary.substr(1, 3), "PNG");
  EXPECT_EQ(be32(summary, 16), 120u);  // IHDR width
  EXPECT_GT(be32(summary, 20), 120u);  // IHDR height: the arena and the caption strip above it
  EXPECT_NE(anim.find("acTL"), std::string::npos);
  EXPECT_NE(anim.find("fdAT"), std::string::npos);
  for (const auto& e : fs::directory_iterator(dir_))
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
}

TEST_F(CliRollout, SameSeedGivesTheSameFileAndRandomNeedsNoPolicy) {
  const fs::path a = dir_ / "a.jsonl", b = dir_ / "b.jsonl", c = dir_ / "c.jsonl";
  for (const auto& p : {a, b})
    ASSERT_EQ(run("rollout --random --set agents=3 --set horizon=6 --episodes 2 --out " + p.string()).exit_code, 0);
  EXPECT_EQ(slurp(a), slurp(b));
  EXPECT_NE(slurp(a).find("\"policy\":\"random\""), std::string::npos);
  ASSERT_EQ(run("rollout --random --set agents=3 --set horizon=6 --episodes 2 --seed 4 --out " + c.string()).exit_code,
            0);
  EXPECT_NE(slurp(a), slurp(c));
  const Result pp = run("rollout --random --config " + std::string(DEPAINT_SOURCE_DIR) +
                        "/configs/predator_prey_2v1.toml --set horizon=4 --out " + (dir_ / "pp.jsonl").string());
  ASSERT_EQ(pp.exit_code, 0) << pp.output;
  EXPECT_NE(slurp(dir_ / "pp.jsonl").find("\"type\":\"predator\""), std::string::npos);
  EXPECT_EQ(
      run("render " + (dir_ / "pp.jsonl").string() + " --out " + (dir_ / "pp.png").string() + " --size 64").exit_code,
      0);
  EXPECT_TRUE(fs::exists(dir_ / "pp_anim.png"));
}

using depaint::testing::BadInput;

TEST_F(CliRollout, BadInputGetsAClearErrorAndANonZeroExit) {
  const fs::path garbage = dir_ / "garbage.jsonl";
  std::ofstream(garbage) << "{\"kind\":\"header\"\n";
  const fs::path not_policy = dir_ / "garbage.bin";
  std::ofstream(not_policy) << "not a policy";
  const fs::path small = dir_ / "small.jsonl";
  ASSERT_EQ(run("rollout --random --set agents=2 --set horizon=3 --out " + small.string()).exit_code, 0);
  const std::string out = " --out " + (dir_ / "x").string();
  const std::string png = " --out " + (dir_ / "x.png").string();
  const std::vector<BadInput> cases = {
      {"render " + (dir_ / "missing.jsonl").string() + png, "missing.jsonl"},
      {"render " + garbage.string() + png, garbage.string() + ":1"},
      {"render " + small.string() + png + " --episode 3", "--episode"},
      {"render " + small.string() + png + " --size 2", "--size"},
      {"render " + small.string() + out, "choose .png"},
      {"render " + small.string() + " --out " + (dir_ / "x.jpg").string(), "\".jpg\""},
      {"render " + small.string() + png + " --episodes 0,x", "--episodes 0,x"},
      {"render " + small.string() + png + " --episodes 3-1", "--episodes 3-1"},
      {"render " + small.string() + png + " --episodes 0,7", "--episode 7"},
      {"render " + small.string() + png + " --view wide", "--view wide"},
      {"rollout --policy " + policy() + " --set agents=5" + out, "env.agents"},
      {"rollout --policy " + policy() + " --set agents=5" + out, policy()},
      {"rollout --policy " + policy() + " --set env.name=predator_prey" + out, "env.name"},
      {"rollout --policy " + policy() + " --set bogus=1" + out, "bogus"},
      {"rollout --policy " + (dir_ / "nope.bin").string() + out, "nope.bin"},
      {"rollout --policy " + not_policy.string() + out, not_policy.string()},
      {"rollout --random" + out, "--random"},
      {"rollout --random --policy " + policy() + out, "--random"},
      {"rollout" + out, "--policy"},
  };
  // Every one of these is our own check, so each says "error".
  for (const auto& r : depaint::testing::expect_clear_errors(DEPAINT_BIN, cases)) EXPECT_CONTAINS(r.output, "error");
  EXPECT_FALSE(fs::exists(dir_ / "x"));
  EXPECT_FALSE(fs::exists(dir_ / "x.png"));
}

TEST_F(CliRollout, RenderFormatsFollowTheExtension) {
  const fs::path in = dir_ / "two.jsonl";
  ASSERT_EQ(run("rollout --random --set agents=2 --set horizon=4 --episodes 3 --out " + in.string()).exit_code, 0);
  Result r =
      run("render " + in.string() + " --out " + (dir_ / "t.gif").string() + " --episodes 0-2 --view box --size 96");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(slurp(dir_ / "t.gif").substr(0, 6), "GIF89a");
  EXPECT_EQ(slurp(dir_ / "t_summary.png").substr(1, 3), "PNG");
  EXPECT_FALSE(fs::exists(dir_ / "t.gif_anim.png"));
  r = run("render " + in.string() + " --out " + (dir_ / "a.apng").string() + " --episodes 0,2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(slurp(dir_ / "a.apng").find("acTL"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir_ / "a_summary.png"));
  // MP4 needs ffmpeg: without it on PATH, an error that names it (CI does not install ffmpeg).
  r = depaint::testing::run_command("PATH=" + (dir_ / "no-bin").string() + " " + std::string(DEPAINT_BIN),
                                    "render " + in.string() + " --out " + (dir_ / "v.mp4").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_CONTAINS(r.output, "ffmpeg");
  EXPECT_FALSE(fs::exists(dir_ / "v.mp4"));
}

TEST_F(CliRollout, RenderWritesAnMp4WhenFfmpegIsInstalled) {
  if (std::system("command -v ffmpeg > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "ffmpeg is not on PATH (apt-get install ffmpeg to run this test)";
  const fs::path in = dir_ / "two.jsonl";
  ASSERT_EQ(run("rollout --random --set agents=2 --set horizon=4 --episodes 2 --out " + in.string()).exit_code, 0);
  const Result r = run("render " + in.string() + " --out " + (dir_ / "v.mp4").string() + " --episodes 0-1 --size 96");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string mp4 = slurp(dir_ / "v.mp4");
  ASSERT_GT(mp4.size(), 8u);
  EXPECT_EQ(mp4.substr(4, 4), "ftyp");             // an ISO media file's first box
  EXPECT_NE(mp4.find("avc1"), std::string::npos);  // H.264 video track
  EXPECT_TRUE(fs::exists(dir_ / "v_summary.png"));
}

}  // namespace
