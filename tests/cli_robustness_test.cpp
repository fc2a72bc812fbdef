// Robustness: each test reproduces one finding of an outside audit through
// the built `depaint` binary and fails without its fix.
#include <gtest/gtest.h>

#include "support/test_support.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "io/atomic_file.hpp"
#include "io/config.hpp"
#include "io/policy_file.hpp"

namespace {

namespace fs = std::filesystem;

using Result = depaint::testing::CommandResult;
Result run(const std::string& args) { return depaint::testing::run_command(DEPAINT_BIN, args); }

const std::string kSmall = " --quiet --no-plot --set batch=2 --set horizon=5 --set eval_episodes=2 --set threads=1 ";

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Item 1: link_delay's buffers count in the memory estimate, so a huge delay is
// refused naming the key instead of growing until std::bad_alloc.
TEST(Robustness, LinkDelayBuffersCountInTheMemoryEstimate) {
  depaint::testing::TempDir dir("depaint-i28");
  const Result r = run("train" + kSmall + "--out " + dir / "x" + " --set iterations=2 --set link_delay=100000");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "link_delay");
  EXPECT_CONTAINS(r.output, "of memory");
  EXPECT_EQ(r.output.find("bad_alloc"), std::string::npos) << r.output;
}

// Item 6: the lock file is never opened through a symbolic link (it truncated
// whatever the link pointed at), and neither is an atomic write's tmp file.
TEST(Robustness, LockAndTmpFilesDoNotFollowSymbolicLinks) {
  depaint::testing::TempDir dir("depaint-i28");
  { std::ofstream(dir / "victim.txt") << "precious\n"; }
  fs::create_directories(dir / "r6");
  fs::create_symlink("../victim.txt", dir / "r6/.depaint.lock");
  const Result r = run("train" + kSmall + "--set iterations=1 --out " + dir / "r6");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "symbolic link");
  EXPECT_EQ(slurp(dir / "victim.txt"), "precious\n");
  // A tmp name taken by a link (this process's pid, as write_file_atomic would use).
  const std::string target = dir / "out.txt";
  fs::create_symlink(dir / "victim.txt", target + ".tmp." + std::to_string(::getpid()));
  depaint::io::write_file_atomic(target, "new\n");
  EXPECT_EQ(slurp(dir / "victim.txt"), "precious\n");
  EXPECT_EQ(slurp(target), "new\n");
}

// Item 9: a device or a FIFO as an input file is refused at once, naming it
// (it was read until std::bad_alloc, or waited for ever).
TEST(Robustness, NonRegularInputFilesAreRefused) {
  depaint::testing::TempDir dir("depaint-i28");
  const std::string fifo = dir / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& input : {std::string("/dev/zero"), fifo}) {
    for (const std::string& cmd :
         {"train" + kSmall + "--set iterations=1 --out " + dir / "t" + " --config " + input,
          "eval --episodes 1 --policy " + input,
          "train" + kSmall + "--set iterations=1 --out " + dir / "t" + " --set topology=file:" + input,
          "render " + input + " --out " + dir / "f.png"}) {
      const Result r = depaint::testing::run_command("timeout 60 " + std::string(DEPAINT_BIN), cmd);
      EXPECT_EQ(r.exit_code, 2) << cmd << "\n" << r.output;
      EXPECT_CONTAINS(r.output, "regular file");
      EXPECT_EQ(r.output.find("bad_alloc"), std::string::npos) << r.output;
    }
  }
}

// Item 2: --force leaves nothing of the earlier run: its higher-numbered
// checkpoints used to win the checkpoint_keep rotation (the new run's own were
// deleted as written, and --resume failed), and its rank metrics and plot stayed.
TEST(Robustness, ForceRemovesTheEarlierRunsFiles) {
  depaint::testing::TempDir dir("depaint-i28");
  const std::string out = dir / "run";
  Result r = run("train" + kSmall + "--private-metrics --set iterations=8 --set checkpoint_every=2 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  { std::ofstream(fs::path(out) / "curves.png") << "old plot"; }
  r = run("train" + kSmall + "--force --set iterations=3 --set checkpoint_every=1 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (int agent = 0; agent < 3; ++agent) {
    std::set<std::string> names;
    for (const auto& e : fs::directory_iterator(fs::path(out) / "checkpoints" / ("agent" + std::to_string(agent))))
      names.insert(e.path().filename().string());
    EXPECT_EQ(names, (std::set<std::string>{"iter2.bin", "iter3.bin"})) << agent;
  }
  EXPECT_FALSE(fs::exists(fs::path(out) / "metrics.rank0.csv"));
  EXPECT_FALSE(fs::exists(fs::path(out) / "curves.png"));
  r = run("train --quiet --no-plot --resume " + out + " --set iterations=4");
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

// Item 2: a sweep re-run after kill -9 kept its orphaned train running and
// deleted the folder it still wrote, then started a second writer in it.
TEST(Robustness, SweepLeavesAFolderAnotherRunStillWrites) {
  depaint::testing::TempDir dir("depaint-i28");
  const fs::path file = fs::path(dir.path()) / "s.toml";
  std::ofstream(file) << "iterations = 2\neval_episodes = 1\nthreads = 1\n[depaint]\nbatch = 2\nhorizon = 5\n"
                         "[sweep]\nname = \"s\"\nseeds = [0]\n"
                         "[[sweep.axis]]\nname = \"topology\"\nkey = \"topology\"\nvalues = [\"ring\"]\n";
  const std::string out = dir / "out";
  Result r = run("sweep " + file.string() + " --out " + out + " --jobs 1");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  fs::path run_dir;
  for (const auto& e : fs::recursive_directory_iterator(out))
    if (e.path().filename() == "summary.json") run_dir = e.path().parent_path();
  ASSERT_FALSE(run_dir.empty());
  fs::remove(run_dir / "summary.json");  // unfinished: the sweep redoes it
  { std::ofstream(run_dir / "marker") << "still written"; }
  // An orphan holding the folder's lock (here: this test process).
  const std::string lock = (run_dir / ".depaint.lock").string();
  const int fd = ::open(lock.c_str(), O_RDWR | O_CREAT, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  r = run("sweep " + file.string() + " --out " + out + " --jobs 1");
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_CONTAINS(r.output, "in use by another depaint run");
  EXPECT_TRUE(fs::exists(run_dir / "marker"));
  ::close(fd);
}

// Item 12: one rule for nonsense combinations: an error naming both keys.
TEST(Robustness, NonsenseKeyCombinationsAreRefusedNamingBothKeys) {
  depaint::testing::TempDir dir("depaint-i28");
  struct Case {
    std::string set, first, second;
  } cases[] = {
      {"--set lambda_init=5 --set lambda_max=1", "lambda_init", "lambda_max"},
      {"--set depaint.adam_beta1=0.5", "adam_beta1", "step_rule"},
      {"--set lossy_tracking=naive", "lossy_tracking", "link_drop_rate"},
      {"--set straggler_count=1", "straggler_count", "straggler_rate"},
      {"--set async_max_staleness=3", "async_max_staleness", "mpi_mode"},
  };
  for (const auto& c : cases) {
    const Result r = run("train" + kSmall + "--set iterations=1 --out " + dir / "x" + " " + c.set);
    EXPECT_EQ(r.exit_code, 2) << c.set << "\n" << r.output;
    EXPECT_CONTAINS(r.output, c.first);
    EXPECT_CONTAINS(r.output, c.second);
  }
  // The same keys used sensibly still run.
  const Result ok = run("train" + kSmall + "--set iterations=1 --out " + dir / "ok" +
                        " --set step_rule=adam --set depaint.adam_beta1=0.5 --set lambda_init=0.5 --set lambda_max=1");
  EXPECT_EQ(ok.exit_code, 0) << ok.output;
}

// Item 12: extending a run with a linear schedule cannot equal a direct run of
// the new length (the schedule runs over the configured iterations): refused.
TEST(Robustness, ResumeCannotExtendALinearSchedule) {
  depaint::testing::TempDir dir("depaint-i28");
  const std::string out = dir / "lin";
  Result r =
      run("train" + kSmall + "--set iterations=3 --set checkpoint_every=1 --set eta1_schedule=linear --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run("train --quiet --no-plot --resume " + out + " --set iterations=5");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "eta1_schedule");
  EXPECT_CONTAINS(r.output, "iterations");
}

// A small rollout to draw (an untrained team, 1 episode of 6 steps).
std::string small_rollout(const depaint::testing::TempDir& dir) {
  const std::string path = dir / "r.jsonl";
  const Result r = run("rollout --random --set agents=3 --set horizon=6 --episodes 1 --out " + path);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return path;
}

// Item 5: render holds every frame in memory; a size that does not fit is
// refused naming --size before drawing (a legal 400-step rollout at 4096 px
// needed about 24 GB).
TEST(Robustness, RenderRefusesAnAnimationThatDoesNotFitInMemory) {
  depaint::testing::TempDir dir("depaint-i28");
  const std::string rollout = small_rollout(dir);
  const Result r = depaint::testing::run_command("DEPAINT_MEMORY_LIMIT_MB=40 " + std::string(DEPAINT_BIN),
                                                 "render " + rollout + " --size 1024 --out " + dir / "big.gif");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "--size");
  EXPECT_CONTAINS(r.output, "of memory");
  EXPECT_FALSE(fs::exists(dir / "big.gif"));
  const Result fits = depaint::testing::run_command("DEPAINT_MEMORY_LIMIT_MB=40 " + std::string(DEPAINT_BIN),
                                                    "render " + rollout + " --size 128 --out " + dir / "small.gif");
  EXPECT_EQ(fits.exit_code, 0) << fits.output;
}

// Item 10: the MP4 is written to a tmp file and renamed (a failing ffmpeg left
// a truncated file in place of the old one), and its name reaches ffmpeg as a
// plain file ("-y.mp4" was parsed as an option, "pipe:1.mp4" as a protocol).
// ffmpeg is stood in for by a script that reads its output argument as ffmpeg does.
TEST(Robustness, Mp4IsAtomicAndItsNameIsAPlainFile) {
  depaint::testing::TempDir dir("depaint-i28");
  const std::string rollout = small_rollout(dir);
  fs::create_directories(dir / "bin");
  {
    std::ofstream f(dir / "bin/ffmpeg");
    f << "#!/bin/sh\n"
         "for a; do out=$a; done\n"
         "cat > /dev/null\n"
         "case $out in -*) echo \"Unrecognized option '$out'\" >&2; exit 1;; pipe:*) echo video; exit 0;; "
         "file:*) out=${out#file:};; esac\n"
         "printf partial > \"$out\"\n"
         "[ -n \"$FAKE_FFMPEG_FAIL\" ] && exit 1\n"
         "printf complete > \"$out\"\n";
  }
  fs::permissions(dir / "bin/ffmpeg", fs::perms::owner_all);
  const std::string env = "cd " + dir.path() + " && PATH=" + dir / "bin" + ":$PATH ";
  for (const std::string name : {"-y.mp4", "pipe:1.mp4"}) {
    const Result r = depaint::testing::run_command(env + DEPAINT_BIN, "render " + rollout + " --size 64 --out=" + name);
    EXPECT_EQ(r.exit_code, 0) << name << "\n" << r.output;
    EXPECT_EQ(slurp(fs::path(dir.path()) / name), "complete") << name;
  }
  { std::ofstream(dir / "old.mp4") << "old video"; }
  const Result r = depaint::testing::run_command(env + "FAKE_FFMPEG_FAIL=1 " + DEPAINT_BIN,
                                                 "render " + rollout + " --size 64 --out old.mp4");
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_EQ(slurp(dir / "old.mp4"), "old video");
  for (const auto& e : fs::directory_iterator(dir.path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
}

// A pid that no process has now (a child that has exited and been reaped).
pid_t dead_pid() {
  const pid_t pid = ::fork();
  if (pid == 0) ::_exit(0);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return pid;
}

// Item 13: tmp files of killed writers are removed by the next writer of the
// same file (curves.png.tmp.<pid>.png in a run folder, a rollout's and a
// render's tmp beside their output), and a killed run's gnuplot dies with it.
TEST(Robustness, TmpFilesOfKilledWritersAreCleanedAndGnuplotDiesWithItsParent) {
  depaint::testing::TempDir dir("depaint-i28");
  const std::string out = dir / "run";
  Result r = run("train" + kSmall + "--set iterations=2 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string dead = std::to_string(dead_pid());
  const fs::path stale_plot = fs::path(out) / ("curves.png.tmp." + dead + ".png");
  const fs::path stale_rollout = fs::path(dir.path()) / ("r.jsonl.tmp." + dead);
  const fs::path stale_gif = fs::path(dir.path()) / ("a.gif.tmp." + dead);
  for (const auto& p : {stale_plot, stale_rollout, stale_gif}) std::ofstream(p) << "torn";
  r = run("train" + kSmall + "--force --set iterations=2 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(fs::exists(stale_plot));
  const std::string rollout = small_rollout(dir);
  EXPECT_FALSE(fs::exists(stale_rollout));
  r = run("render " + rollout + " --size 64 --out " + dir / "a.gif");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(fs::exists(stale_gif));
  // gnuplot (a stand-in that records its pid and sleeps) is killed with its parent.
  fs::create_directories(dir / "bin");
  {
    std::ofstream f(dir / "bin/gnuplot");
    f << "#!/bin/sh\necho $$ > " << dir / "gp.pid"
      << "\nexec sleep 30\n";
  }
  fs::permissions(dir / "bin/gnuplot", fs::perms::owner_all);
  const std::string script =
      "PATH=" + dir / "bin" + ":$PATH " + DEPAINT_BIN + " plot " + out + " --out " + dir / "p.png" +
      " >/dev/null 2>&1 & dp=$!; i=0; while [ ! -s " + dir / "gp.pid" +
      " ] && [ $i -lt 100 ]; do sleep 0.1; "
      "i=$((i+1)); done; kill -9 $dp; sleep 1; gp=$(cat " +
      dir / "gp.pid" +
      "); "
      "st=$(ps -o stat= -p $gp); case $st in ''|Z*) echo GONE;; *) kill $gp; echo ALIVE;; esac";  // a zombie is dead
  std::ofstream(dir / "kill.sh") << script << "\n";
  const Result k = depaint::testing::run_command("sh", dir / "kill.sh");
  EXPECT_CONTAINS(k.output, "GONE");
}

// Item 8: weights that are finite but absurd (3e38) gave NaN probabilities that
// eval reported as normal figures and rollout recorded as "nan"; and a rollout
// file's probabilities were not checked.
TEST(Robustness, AbsurdWeightsAndProbabilitiesAreRefused) {
  depaint::testing::TempDir dir("depaint-i28");
  depaint::io::PolicyFile p;
  p.num_agents = 3;
  p.layer_sizes = {12, 128, 64, 5};
  p.config_toml = depaint::io::to_toml(depaint::io::parse_config("", "test", {}));
  const std::size_t per = 12 * 128 + 128 + 128 * 64 + 64 + 64 * 5 + 5;
  p.theta.assign(3, std::vector<float>(3 * per, 0.01f));
  for (auto& t : p.theta) std::fill(t.begin(), t.begin() + 12 * 128, 3e38f);
  const std::string path = dir / "absurd.bin";
  depaint::io::write_policy_file(path, p);
  for (const std::string& cmd :
       {"eval --episodes 2 --policy " + path, "rollout --episodes 1 --out " + dir / "r.jsonl" + " --policy " + path}) {
    const Result r = run(cmd);
    EXPECT_EQ(r.exit_code, 2) << cmd << "\n" << r.output;
    EXPECT_CONTAINS(r.output, "beyond");
  }
  EXPECT_FALSE(fs::exists(dir / "r.jsonl"));
  // A rollout file whose probabilities are not probabilities.
  const std::string good = small_rollout(dir);
  std::string text = slurp(good);
  const auto at = text.find("\"prob\":[[");
  ASSERT_NE(at, std::string::npos) << text.substr(0, 400);
  const auto end = text.find(']', at);
  text.replace(at + 9, end - at - 9, "2,0,0,0,0");
  std::ofstream(dir / "bad.jsonl") << text;
  const Result r = run("render " + dir / "bad.jsonl" + " --size 64 --out " + dir / "b.gif");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "prob");
}

// Item 11: exit codes and messages.
TEST(Robustness, PlotErrorsAreClearAndNaNOrLongLabelsPlot) {
  depaint::testing::TempDir dir("depaint-i28");
  const std::string out = dir / "run";
  ASSERT_EQ(run("train" + kSmall + "--set iterations=2 --out " + out).exit_code, 0);
  Result r = run("plot " + dir / "nosuch" + " --out " + dir / "p.png");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "no such folder");
  r = run("plot " + out + " --out " + dir / "no/such/dir/p.png");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "cannot write");
  EXPECT_EQ(r.output.find("set output"), std::string::npos) << r.output;  // no gnuplot script
  r = run("plot " + std::string(300, 'L') + "=" + out + " --out " + dir / "long.png");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  // Every metric NaN: empty panels that say so, not gnuplot's error.
  fs::create_directories(dir / "nan");
  {
    std::ifstream in(fs::path(out) / "metrics.csv");
    std::ofstream o(dir / "nan/metrics.csv");
    std::string line;
    std::getline(in, line);
    o << line << "\n";
    while (std::getline(in, line)) {
      const auto c1 = line.find(','), c2 = line.find(',', c1 + 1);
      o << line.substr(0, c2);
      for (int k = 0; k < 7; ++k) o << ",nan";
      o << "\n";
    }
  }
  r = run("plot " + dir / "nan" + " --out " + dir / "nan.png");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir / "nan.png"));
}

TEST(Robustness, StrayCheckpointNamesEscapingSweepNamesAndLongMessages) {
  depaint::testing::TempDir dir("depaint-i28");
  // A stray iter99999999999.bin is not one of ours: --resume ignores it.
  const std::string out = dir / "ck";
  ASSERT_EQ(run("train" + kSmall + "--set iterations=2 --set checkpoint_every=1 --out " + out).exit_code, 0);
  std::ofstream(fs::path(out) / "checkpoints/agent0/iter99999999999.bin") << "x";
  Result r = run("train --quiet --no-plot --resume " + out + " --set iterations=3");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(r.output.find("stoi"), std::string::npos) << r.output;
  // A hand-edited sweep.json name cannot make report write outside its folder.
  const fs::path file = fs::path(dir.path()) / "s.toml";
  std::ofstream(file) << "iterations = 2\neval_episodes = 1\nthreads = 1\n[depaint]\nbatch = 2\nhorizon = 5\n"
                         "[sweep]\nname = \"s\"\nseeds = [0]\n"
                         "[[sweep.axis]]\nname = \"topology\"\nkey = \"topology\"\nvalues = [\"ring\"]\n";
  const std::string sweep = dir / "deep/er/sweep";
  ASSERT_EQ(run("sweep " + file.string() + " --out " + sweep + " --jobs 1").exit_code, 0);
  std::string manifest = slurp(fs::path(sweep) / "sweep.json");
  const auto at = manifest.find("\"name\": \"s\"");
  ASSERT_NE(at, std::string::npos) << manifest.substr(0, 300);
  manifest.replace(at, 11, "\"name\": \"../../ESCAPE\"");
  std::ofstream(fs::path(sweep) / "sweep.json") << manifest;
  r = run("report " + sweep);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "plain file name");
  for (const auto& e : fs::recursive_directory_iterator(dir.path()))
    EXPECT_EQ(e.path().filename().string().find("ESCAPE"), std::string::npos) << e.path();
  // Range messages without 310 digits, --set errors on one line.
  r = run("eval --episodes 0");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_CONTAINS(r.output, "positive whole number");
  EXPECT_LT(r.output.size(), 200u) << r.output;
  r = run("train --quiet --out " + dir / "nl" + " --set \"$(printf 'beta=0.5\\nevil')\"");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_EQ(r.output.find("0.5\nevil"), std::string::npos) << r.output;
  EXPECT_CONTAINS(r.output, "0.5\\nevil");
}

}  // namespace
