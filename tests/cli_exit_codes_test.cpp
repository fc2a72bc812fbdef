// Bad input exits 2 naming the file, key or agent; a
// damaged policy (NaN or inf weights, layer sizes its config does not build) is
// refused by eval and rollout alike; output that cannot be written fails; a
// configuration too big for memory is refused naming its keys before allocating.
#include <gtest/gtest.h>

#include "support/test_support.hpp"

#include <unistd.h>

#include <filesystem>
#include <limits>
#include <string>

#include "io/atomic_file.hpp"
#include "io/config.hpp"
#include "io/policy_file.hpp"

namespace {

namespace fs = std::filesystem;
using namespace depaint;

using Result = depaint::testing::CommandResult;
Result run(const std::string& args) { return depaint::testing::run_command(DEPAINT_BIN, args); }

class CliExitCodes : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("depaint_cli_exit_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  // A default team (cooperative navigation, 3 agents, 12 -> 128 -> 64 -> 5), all weights 0.01.
  std::string write_team(const std::string& name, std::vector<int> sizes = {12, 128, 64, 5}, float poison = 0,
                         bool poisoned = false) {
    io::PolicyFile p;
    p.num_agents = 3;
    p.layer_sizes = std::move(sizes);
    p.config_toml = io::to_toml(io::parse_config("", "test", {}));
    long long per = 0;
    for (std::size_t l = 0; l + 1 < p.layer_sizes.size(); ++l)
      per += static_cast<long long>(p.layer_sizes[l]) * p.layer_sizes[l + 1] + p.layer_sizes[l + 1];
    p.theta.assign(3, std::vector<float>(static_cast<std::size_t>(3 * per), 0.01f));
    if (poisoned) p.theta[2][per + 7] = poison;  // agent 2's copy, member 1
    const std::string path = (dir_ / name).string();
    io::write_policy_file(path, p);
    return path;
  }
  fs::path dir_;
};

TEST_F(CliExitCodes, NonFiniteWeightsAreRefusedByEvalAndRolloutNamingFileAndAgent) {
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    const std::string path = write_team("nan.bin", {12, 128, 64, 5}, bad, true);
    for (const std::string& cmd : {"eval --episodes 2 --policy " + path,
                                   "rollout --episodes 1 --out " + (dir_ / "r.jsonl").string() + " --policy " + path}) {
      const Result r = run(cmd);
      EXPECT_EQ(r.exit_code, 2) << cmd << "\n" << r.output;
      EXPECT_NE(r.output.find(path), std::string::npos) << r.output;
      EXPECT_NE(r.output.find("agent 2's copy holds a non-finite weight"), std::string::npos) << r.output;
      EXPECT_NE(r.output.find("member 1"), std::string::npos) << r.output;
    }
  }
}

TEST_F(CliExitCodes, LayerSizesTheConfigDoesNotBuildAreRefusedByBoth) {
  // [12, 8, 724, 5] has as many parameters per member as... nothing in particular:
  // eval used to accept it (and run a network its config never trains).
  const std::string path = write_team("odd.bin", {12, 8, 724, 5});
  for (const std::string& cmd : {"eval --episodes 2 --policy " + path,
                                 "rollout --episodes 1 --out " + (dir_ / "r.jsonl").string() + " --policy " + path}) {
    const Result r = run(cmd);
    EXPECT_EQ(r.exit_code, 2) << cmd << "\n" << r.output;
    EXPECT_NE(r.output.find("layer_sizes = [12, 8, 724, 5] but its config (depaint, cooperative_navigation) builds "
                            "[12, 128, 64, 5]"),
              std::string::npos)
        << r.output;
  }
  const Result good = run("eval --episodes 2 --policy " + write_team("good.bin"));
  EXPECT_EQ(good.exit_code, 0) << good.output;
}

TEST_F(CliExitCodes, BadOrUnreadableInputAndUnwritablePathsExitTwo) {
  const std::string good = write_team("good.bin");
  std::string bytes = io::read_file(good);
  io::write_file_atomic((dir_ / "cut.bin").string(), bytes.substr(0, bytes.size() - 3));
  struct Case {
    std::string args, message;
  } cases[] = {
      {"eval --policy " + (dir_ / "missing.bin").string(), "missing.bin"},
      {"eval --policy " + (dir_ / "cut.bin").string(), "truncated payload"},
      {"eval --policy " + dir_.string(), "is a directory"},
      {"rollout --policy " + good + " --episodes 1 --out /proc/no/such/r.jsonl", "/proc/no/such/r.jsonl"},
      {"train --quiet --out /proc/depaint-cannot --set iterations=1", "/proc/depaint-cannot"},
  };
  for (const auto& c : cases) {
    const Result r = run(c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << "\n" << r.output;
  }
  // A rollout, then a render target that cannot be written.
  const std::string jsonl = (dir_ / "r.jsonl").string();
  ASSERT_EQ(run("rollout --random --set agents=2 --set horizon=3 --episodes 1 --out " + jsonl).exit_code, 0);
  const Result render = run("render " + jsonl + " --size 64 --out /proc/no/such/r.png");
  EXPECT_EQ(render.exit_code, 2) << render.output;
  EXPECT_NE(render.output.find("cannot create /proc/no/such/r"), std::string::npos)
      << render.output;  // the first file it writes
  // A damaged checkpoint: bad input too.
  const std::string run_dir = (dir_ / "ck").string();
  ASSERT_EQ(run("train --quiet --no-plot --out " + run_dir +
                " --set iterations=3 --set batch=2 --set horizon=4 --set eval_episodes=1 --set checkpoint_every=1")
                .exit_code,
            0);
  int damaged = 0;
  for (const auto& e : fs::recursive_directory_iterator(run_dir))
    if (e.path().filename().string().rfind("iter", 0) == 0 && e.path().extension() == ".bin") {
      std::string ck = io::read_file(e.path().string());
      ck[ck.size() / 2] = static_cast<char>(ck[ck.size() / 2] ^ 0x5a);
      io::write_file_atomic(e.path().string(), ck);
      ++damaged;
    }
  ASSERT_GT(damaged, 0) << "no checkpoints written";
  const Result resumed = run("train --quiet --no-plot --resume " + run_dir + " --set iterations=5");
  EXPECT_EQ(resumed.exit_code, 2) << resumed.output;
  EXPECT_NE(resumed.output.find("damaged"), std::string::npos) << resumed.output;
}

TEST_F(CliExitCodes, AFullStandardOutputIsAFailureWithAMessage) {
  const std::string good = write_team("good.bin");
  const Result r = depaint::testing::run_command(
      "sh", "-c '" + std::string(DEPAINT_BIN) + " eval --episodes 2 --policy " + good + " > /dev/full'");
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("cannot write to standard output"), std::string::npos) << r.output;
  const Result keys =
      depaint::testing::run_command("sh", "-c '" + std::string(DEPAINT_BIN) + " config-keys > /dev/full'");
  EXPECT_NE(keys.exit_code, 0) << keys.output;
}

TEST_F(CliExitCodes, ConfigsTooBigForMemoryAreRefusedNamingTheKeyBeforeAllocating) {
  struct Case {
    std::string set, key;
  } cases[] = {
      {"--set batch=2000000000", "depaint.batch"},
      {"--set horizon=1000000000", "horizon"},
      {"--set agents=100000", "env.agents"},
      {"--set eval_episodes=2000000000", "eval_episodes"},
      {"--set algorithm=cmix --set cmix.buffer_size=2000000000", "cmix.buffer_size"},
      {"--set algorithm=cmix --set cmix.hidden=2000000000", "cmix.hidden"},
      {"--set algorithm=cmix --set cmix.minibatch=2000000000", "cmix.minibatch"},
      {"--set algorithm=cmix --set cmix.episodes=2000000000", "cmix.episodes"},
  };
  for (const auto& c : cases) {
    const Result r = run("train --quiet --no-plot --out " + (dir_ / "big").string() + " " + c.set);
    EXPECT_EQ(r.exit_code, 2) << c.set << "\n" << r.output;
    EXPECT_NE(r.output.find(c.key), std::string::npos) << c.set << "\n" << r.output;
    EXPECT_NE(r.output.find("of memory"), std::string::npos) << c.set << "\n" << r.output;
    EXPECT_EQ(r.output.find("bad_alloc"), std::string::npos) << r.output;
  }
  // The overflow of 2 * agents is out of range now, not undefined behaviour.
  const Result huge = run("train --quiet --out " + (dir_ / "big").string() + " --set agents=2147483647");
  EXPECT_EQ(huge.exit_code, 2) << huge.output;
  EXPECT_NE(huge.output.find("env.agents"), std::string::npos) << huge.output;
  // A long bad value is echoed cut short.
  const Result lng =
      run("train --quiet --out " + (dir_ / "big").string() + " --set topology=" + std::string(5000, 'x'));
  EXPECT_EQ(lng.exit_code, 2);
  EXPECT_LT(lng.output.size(), 1000u) << lng.output.size();
}

}  // namespace
