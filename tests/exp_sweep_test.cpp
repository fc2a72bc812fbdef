// Sweep files: grid expansion, the overrides each run gets, skipping finished
// runs, errors that name the key; the runner (with a stand-in for the depaint
// binary); the report's statistics.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "exp/report.hpp"
#include "exp/sweep.hpp"
#include "io/atomic_file.hpp"
#include "io/config.hpp"
#include "support/learner_options.hpp"

using depaint::test::cmix_of;
using depaint::test::depaint_of;
namespace {

namespace fs = std::filesystem;
using namespace depaint;

const char* kGrid = R"(
iterations = 7
[env]
agents = 3

[sweep]
name = "grid"
seeds = [0, 4]

[[sweep.axis]]
name = "task"
values = [
  { label = "n3", set = { env.agents = 3 } },
  { label = "pp", set = { env.name = "predator_prey", env.predators = 2, env.prey = 1 } },
]

[[sweep.axis]]
name = "topology"
key = "topology"
values = ["ring", "dense"]

[[sweep.axis]]
name = "beta"
key = "depaint.beta"
values = [0.2, 1.0]
labels = ["b0.2", "b1"]
)";

class SweepTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("depaint_exp_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

std::string error_of(const std::string& text) {
  try {
    exp::parse_sweep(text, "bad.toml");
  } catch (const io::ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST_F(SweepTest, ExpandsTheCartesianProductFirstAxisSlowest) {
  const auto spec = exp::parse_sweep(kGrid, "grid.toml");
  EXPECT_EQ(spec.name, "grid");
  EXPECT_EQ(spec.seeds, (std::vector<std::uint64_t>{0, 4}));
  const auto points = exp::expand(spec);
  ASSERT_EQ(points.size(), 8u);
  EXPECT_EQ(points[0].label, "n3_ring_b0.2");
  EXPECT_EQ(points[1].label, "n3_ring_b1");
  EXPECT_EQ(points[2].label, "n3_dense_b0.2");
  EXPECT_EQ(points[7].label, "pp_dense_b1");
  EXPECT_EQ(points[7].coords[0], (std::pair<std::string, std::string>{"task", "pp"}));
  // Defaults of the layout: first axis in panels, the others as curves.
  EXPECT_EQ(spec.report.panels, std::vector<std::string>{"task"});
  EXPECT_EQ(spec.report.curves, (std::vector<std::string>{"topology", "beta"}));
}

TEST_F(SweepTest, EveryRunResolvesToItsPointSeedAndTheExtraOverrides) {
  const auto spec = exp::parse_sweep(kGrid, "grid.toml");
  exp::PlanOptions options;
  options.out_dir = dir_.string();
  options.extra_overrides = {"batch=2"};
  const auto runs = exp::plan_runs(spec, options);
  ASSERT_EQ(runs.size(), 16u);
  const auto& r = runs[15];  // pp, dense, beta 1, seed 4
  EXPECT_EQ(r.label, "pp_dense_b1");
  EXPECT_EQ(r.seed, 4u);
  EXPECT_EQ(fs::path(r.dir), dir_ / "pp_dense_b1" / "seed4");
  const io::RunConfig c = io::load_config("", r.overrides);
  EXPECT_EQ(c.task.name, "predator_prey");
  EXPECT_EQ(c.task.options.integer("predators"), 2);
  EXPECT_EQ(c.topology, "dense");
  EXPECT_DOUBLE_EQ(depaint_of(c).beta, 1.0);
  EXPECT_EQ(c.problem.seed, 4u);
  EXPECT_EQ(depaint_of(c).batch, 2);
  EXPECT_EQ(c.problem.iterations, 7);  // base key
  for (const auto& run : runs) EXPECT_FALSE(run.complete);
}

// The base's [env] keys are its task's: a run that switches env.name keeps only
// the base keys its own task has; a point's or --set's key of another task is an error.
TEST_F(SweepTest, BaseKeysOfAnotherTaskAreLeftOutOfRunsThatSwitchTask) {
  const auto spec = exp::parse_sweep(
      "[env]\nagents = 4\nbox = 2.0\n[sweep]\nname = \"s\"\nseeds = [0]\n[[sweep.axis]]\nname = \"task\"\n"
      "values = [ { label = \"cn\", set = { env.average_threshold = 5.0 } },\n"
      "  { label = \"pp\", set = { env.name = \"predator_prey\", env.predators = 2 } } ]\n",
      "s.toml");
  exp::PlanOptions options;
  options.out_dir = dir_.string();
  const auto runs = exp::plan_runs(spec, options);
  ASSERT_EQ(runs.size(), 2u);
  const io::RunConfig cn = io::load_config("", runs[0].overrides);
  EXPECT_EQ(cn.task.options.integer("agents"), 4);
  const io::RunConfig pp = io::load_config("", runs[1].overrides);
  EXPECT_EQ(pp.task.options.integer("predators"), 2);
  EXPECT_EQ(pp.task.options.number("box"), 2.0);  // shared: kept
  for (const auto& o : runs[1].overrides) EXPECT_EQ(o.find("agents"), std::string::npos) << o;
  options.extra_overrides = {"agents=5"};
  try {
    exp::plan_runs(spec, options);
    FAIL() << "a --set key of another task was accepted";
  } catch (const io::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("env.agents belongs to cooperative_navigation, multi_goal, not predator_prey"),
              std::string::npos)
        << e.what();
  }
}

TEST_F(SweepTest, TeamSizeTablesOfTheBaseReachEachRunAtItsSize) {
  const auto spec = exp::parse_sweep(
      "[depaint]\nlambda_max = 2.0\n[team_size.5]\ndepaint.lambda_max = 10.0\n[sweep]\nname = \"s\"\n"
      "seeds = [0]\n[[sweep.axis]]\nname = \"n\"\nkey = \"env.agents\"\nvalues = [3, 5]\n"
      "[[sweep.axis]]\nname = \"a\"\nvalues = [ { label = \"d\", set = { algorithm = \"depaint\" } },\n"
      "  { label = \"c\", set = { algorithm = \"cmix\" } },\n"
      "  { label = \"d5\", set = { algorithm = \"depaint\", depaint.lambda_max = 5.0 } } ]\n",
      "s.toml");
  exp::PlanOptions options;
  options.out_dir = dir_.string();
  const auto runs = exp::plan_runs(spec, options);
  ASSERT_EQ(runs.size(), 6u);
  auto lambda_max = [&](std::size_t k) { return depaint_of(io::load_config("", runs[k].overrides)).lambda_max; };
  EXPECT_EQ(lambda_max(0), 2.0);   // n = 3
  EXPECT_EQ(lambda_max(2), 5.0);   // the point's own value
  EXPECT_EQ(lambda_max(3), 10.0);  // n = 5: the sized value
  EXPECT_EQ(lambda_max(5), 5.0);   // the point's value comes after the base's sized one
  for (const auto& o : runs[4].overrides) EXPECT_EQ(o.find("lambda_max"), std::string::npos) << o;  // CMIX
  EXPECT_NE(error_of("[team_size.5]\ndepaint.nokey = 1\n[sweep]\nname = \"s\"\n"
                     "[[sweep.axis]]\nname = \"a\"\nkey = \"seed\"\nvalues = [1]\n")
                .find("unknown key team_size.5.depaint.nokey"),
            std::string::npos);
}

TEST_F(SweepTest, CmixBudgetMatchesDepaintEnvSteps) {
  const auto spec = exp::parse_sweep(R"(
iterations = 9
[sweep]
name = "b"
match_budget = true
[[sweep.axis]]
name = "algorithm"
key = "algorithm"
values = ["depaint", "cmix"]
)",
                                     "b.toml");
  exp::PlanOptions options;
  options.out_dir = dir_.string();
  options.extra_overrides = {"agents=4", "episodes=5"};
  const auto runs = exp::plan_runs(spec, options);
  const io::RunConfig d = io::load_config("", runs[0].overrides);
  const io::RunConfig c = io::load_config("", runs[5].overrides);
  ASSERT_EQ(c.algorithm, "cmix");
  EXPECT_EQ(d.problem.iterations, 9);
  // DePAint: n*B*H per iteration over T+1 iterations; CMIX: E*H per iteration.
  EXPECT_EQ(static_cast<long long>(c.problem.iterations + 1) * cmix_of(c).episodes,
            4LL * (d.problem.iterations + 1) * depaint_of(d).batch);
}

TEST_F(SweepTest, MatchBudgetUnderBothNamesIsRefused) {
  const std::string axis =
      "[[sweep.axis]]\nname = \"algorithm\"\nkey = \"algorithm\"\nvalues = [\"depaint\", \"cmix\"]\n";
  try {
    exp::parse_sweep("[sweep]\nname = \"b\"\nmatch_budget = true\nmatch_cmix_budget = true\n" + axis, "b.toml");
    FAIL() << "both names accepted";
  } catch (const io::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("sweep.match_budget and sweep.match_cmix_budget are the same switch"),
              std::string::npos)
        << e.what();
  }
  // The old name alone is the same switch.
  EXPECT_TRUE(exp::parse_sweep("[sweep]\nname = \"b\"\nmatch_cmix_budget = true\n" + axis, "b.toml").match_budget);
  EXPECT_FALSE(exp::parse_sweep("[sweep]\nname = \"b\"\n" + axis, "b.toml").match_budget);
}

TEST_F(SweepTest, FinishedRunsAreSkippedPartialOnesAreNot) {
  const auto spec = exp::parse_sweep(kGrid, "grid.toml");
  exp::PlanOptions options;
  options.out_dir = dir_.string();
  auto runs = exp::plan_runs(spec, options);
  // A finished run: its config.toml as train writes it, and a summary.json.
  const auto done = runs[3];  // a copy: runs is planned again below
  fs::create_directories(done.dir);
  io::write_file_atomic(done.dir + "/config.toml", io::to_toml(io::load_config("", done.overrides)));
  io::write_file_atomic(done.dir + "/summary.json", "{}\n");
  // A partial one: metrics but no summary.
  fs::create_directories(runs[4].dir);
  io::write_file_atomic(runs[4].dir + "/config.toml", io::to_toml(io::load_config("", runs[4].overrides)));
  // Another thread count does not make a finished run different.
  options.threads_per_run = 2;
  runs = exp::plan_runs(spec, options);
  for (std::size_t k = 0; k < runs.size(); ++k) EXPECT_EQ(runs[k].complete, k == 3) << k;

  // A finished run of another configuration is an error naming it and the difference.
  io::write_file_atomic(done.dir + "/config.toml", io::to_toml(io::load_config("", [&] {
                          auto o = done.overrides;
                          o.push_back("batch=3");
                          return o;
                        }())));
  try {
    exp::plan_runs(spec, options);
    FAIL() << "expected an error";
  } catch (const io::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(done.dir), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("batch"), std::string::npos) << e.what();
  }
}

TEST_F(SweepTest, BadFilesNameTheKey) {
  const std::string axis = "[[sweep.axis]]\nname = \"t\"\nkey = \"topology\"\nvalues = [\"ring\"]\n";
  EXPECT_NE(error_of("x = 1\n").find("[sweep]"), std::string::npos);
  EXPECT_NE(error_of("[sweep]\nname = \"a\"\n").find("[[sweep.axis]]"), std::string::npos);
  EXPECT_NE(error_of("[sweep]\n" + axis).find("sweep.name"), std::string::npos);
  EXPECT_NE(error_of("[sweep]\nname = \"a\"\nseed = [1]\n" + axis).find("unknown key sweep.seed"), std::string::npos);
  EXPECT_NE(error_of("[sweep]\nname = \"a\"\nseeds = [1, -2]\n" + axis).find("bad.toml:3: sweep.seeds"),
            std::string::npos);
  EXPECT_NE(error_of("[sweep]\nname = \"a\"\nseeds = 5\n" + axis).find("sweep.seeds"), std::string::npos);
  // A base key the config does not know: file, line and key.
  const std::string bad_base = error_of("iterations = 5\nbeta = 0.3\n[sweep]\nname = \"a\"\n" + axis);
  EXPECT_NE(bad_base.find("bad.toml:2:"), std::string::npos) << bad_base;
  EXPECT_NE(bad_base.find("unknown key beta"), std::string::npos) << bad_base;
  // Axis mistakes.
  EXPECT_NE(
      error_of("[sweep]\nname = \"a\"\n[[sweep.axis]]\nname = \"t\"\nvalues = [\"ring\"]\n").find("sweep.axis[0].key"),
      std::string::npos);
  EXPECT_NE(
      error_of("[sweep]\nname = \"a\"\n[[sweep.axis]]\nname = \"t\"\nkey = \"topology\"\nvalues = [\"a\", \"b\"]\n"
               "labels = [\"x\"]\n")
          .find("sweep.axis[0].labels"),
      std::string::npos);
  EXPECT_NE(error_of("[sweep]\nname = \"a\"\n[[sweep.axis]]\nname = \"t\"\nvalues = [{ label = \"a b\", set = {} }]\n")
                .find("may only use"),
            std::string::npos);
  EXPECT_NE(error_of("[sweep]\nname = \"a\"\n[[sweep.axis]]\nname = \"t\"\nvalues = [{ set = { agents = 3 } }]\n")
                .find("sweep.axis[0].values[0].label"),
            std::string::npos);
  EXPECT_NE(error_of("[sweep]\nname = \"a\"\n" + axis + "[sweep.report]\npanels = [\"nope\"]\n")
                .find("\"nope\" is not an axis"),
            std::string::npos);
  EXPECT_NE(
      error_of("[sweep]\nname = \"a\"\n[sweep.report]\ncolor = 1\n" + axis).find("unknown key sweep.report.color"),
      std::string::npos);
  EXPECT_NE(error_of("[sweep\n").find("TOML syntax error"), std::string::npos);
  // scale_axis: an axis, whose labels are numbers.
  EXPECT_NE(error_of("[sweep]\nname = \"a\"\n" + axis + "[sweep.report]\nscale_axis = \"n\"\n")
                .find("sweep.report.scale_axis: \"n\" is not an axis"),
            std::string::npos);
  EXPECT_NE(error_of("[sweep]\nname = \"a\"\n" + axis + "[sweep.report]\nscale_axis = \"t\"\n")
                .find("label \"ring\", which is not a number"),
            std::string::npos);
  EXPECT_NE(error_of("[sweep]\nname = \"a\"\n" + axis + "[sweep.report]\nscale_axis = 3\n")
                .find("sweep.report.scale_axis: expected an axis name"),
            std::string::npos);

  // Errors only visible once a point is resolved name the setting and the key.
  const auto spec = exp::parse_sweep(
      "[sweep]\nname = \"a\"\n[[sweep.setting]]\nlabel = \"ok\"\nset = { agents = 3 }\n"
      "[[sweep.setting]]\nlabel = \"bad\"\nset = { agents = 0 }\n",
      "s.toml");
  exp::PlanOptions options;
  options.out_dir = dir_.string();
  try {
    exp::plan_runs(spec, options);
    FAIL() << "expected an error";
  } catch (const io::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("setting bad"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("env.agents"), std::string::npos) << e.what();
  }
  options.extra_overrides = {"nosuchkey=1"};
  try {
    exp::plan_runs(exp::parse_sweep(kGrid, "grid.toml"), options);
    FAIL() << "expected an error";
  } catch (const io::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("nosuchkey"), std::string::npos) << e.what();
  }
}

// A stand-in for `depaint`: writes summary.json into --out unless told to fail.
std::string fake_binary(const fs::path& dir) {
  const fs::path script = dir / "fake_depaint.sh";
  std::ofstream(script) << "#!/bin/sh\n"
                           "out=''\n"
                           "while [ $# -gt 0 ]; do\n"
                           "  case \"$1\" in --out) out=\"$2\"; shift;; esac; shift\n"
                           "done\n"
                           "echo started >> \""
                        << (dir / "starts.txt").string()
                        << "\"\n"
                           "case \"$out\" in *fail*) echo boom >&2; exit 3;; esac\n"
                           "echo '{}' > \"$out/summary.json\"\n";
  ::chmod(script.c_str(), 0755);
  return script.string();
}

TEST_F(SweepTest, ExecuteRunsWhatIsMissingRestartsPartialsAndNamesFailures) {
  const auto spec = exp::parse_sweep(
      "[sweep]\nname = \"e\"\nseeds = [0, 1]\n[[sweep.axis]]\nname = \"t\"\nkey = \"topology\"\n"
      "values = [\"ring\", \"dense\"]\nlabels = [\"good\", \"fail\"]\n",
      "e.toml");
  exp::PlanOptions plan;
  plan.out_dir = (dir_ / "out").string();
  auto runs = exp::plan_runs(spec, plan);
  // good/seed0 is partial: a leftover file must be gone after the restart.
  fs::create_directories(runs[0].dir);
  std::ofstream(runs[0].dir + "/stale.txt") << "x";
  exp::ExecOptions exec;
  exec.exe = fake_binary(dir_);
  exec.jobs = 2;
  std::ostringstream progress;
  exec.progress = &progress;
  const auto outcome = exp::execute(runs, exec);
  EXPECT_EQ(outcome.launched, 4);
  EXPECT_EQ(outcome.succeeded, 2);
  ASSERT_EQ(outcome.failed.size(), 2u);
  EXPECT_NE(outcome.failed[0].find("fail/seed"), std::string::npos) << outcome.failed[0];
  EXPECT_NE(outcome.failed[0].find("exit 3"), std::string::npos) << outcome.failed[0];
  EXPECT_FALSE(fs::exists(runs[0].dir + "/stale.txt"));
  EXPECT_TRUE(fs::exists(runs[0].dir + "/summary.json"));
  EXPECT_NE(io::read_file(runs[2].dir + "/train.log").find("boom"), std::string::npos);  // child output kept
  EXPECT_NE(progress.str().find("[4/4]"), std::string::npos) << progress.str();
  EXPECT_NE(progress.str().find("FAILED"), std::string::npos) << progress.str();

  // Second pass: the two good runs are complete (config.toml is train's job; the fake
  // writes none, so write the planned one), only the failures run again.
  for (int k : {0, 1})
    io::write_file_atomic(runs[k].dir + "/config.toml", io::to_toml(io::load_config("", runs[k].overrides)));
  runs = exp::plan_runs(spec, plan);
  EXPECT_TRUE(runs[0].complete && runs[1].complete);
  EXPECT_FALSE(runs[2].complete || runs[3].complete);
  const auto again = exp::execute(runs, exec);
  EXPECT_EQ(again.launched, 2);
  std::ifstream starts(dir_ / "starts.txt");
  int lines = 0;
  for (std::string l; std::getline(starts, l);) ++lines;
  EXPECT_EQ(lines, 6);
}

// The duplicate-label checks were quadratic (a 300 x 300 grid,
// 90 000 folder names, took 12 s to plan); now they sort. Repeats are still found.
TEST(SweepScale, A300By300GridExpandsQuicklyAndRepeatsAreStillFound) {
  std::string a, b;
  for (int i = 0; i < 300; ++i) {
    a += (i ? ", " : "") + std::to_string(i + 1);
    b += (i ? ", \"b" : "\"b") + std::to_string(i) + "\"";
  }
  const std::string head = "[sweep]\nname = \"big\"\nseeds = [0]\n";
  const std::string axes = "[[sweep.axis]]\nname = \"a\"\nkey = \"horizon\"\nvalues = [" + a +
                           "]\n[[sweep.axis]]\nname = \"b\"\nkey = \"topology\"\nvalues = [" + b + "]\n";
  const auto start = std::chrono::steady_clock::now();
  const exp::SweepSpec spec = exp::parse_sweep(head + axes, "big.toml");
  const auto points = exp::expand(spec);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(points.size(), 90000u);
  EXPECT_LT(seconds, 5.0) << "parse + expand of 90 000 points (quadratic: about 12 s)";

  // Labels x + y_z and x_y + z join to the same folder name.
  const std::string clash =
      head +
      "[[sweep.axis]]\nname = \"a\"\nkey = \"horizon\"\nvalues = [3, 4]\nlabels = [\"x\", \"x_y\"]\n"
      "[[sweep.axis]]\nname = \"b\"\nkey = \"topology\"\nvalues = [\"ring\", \"dense\"]\n"
      "labels = [\"y_z\", \"z\"]\n";
  try {
    exp::expand(exp::parse_sweep(clash, "clash.toml"));
    ADD_FAILURE() << "no error for x_y_z twice";
  } catch (const io::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("share the folder name \"x_y_z\""), std::string::npos) << e.what();
  }
  std::string twice = head + "[[sweep.axis]]\nname = \"a\"\nkey = \"horizon\"\nvalues = [" + a + ", 17]\n";
  EXPECT_THROW(exp::parse_sweep(twice, "twice.toml"), io::ConfigError);
}

TEST(ReportStats, StudentTQuantilesMatchTables) {
  EXPECT_NEAR(exp::student_t_quantile(0.975, 1), 12.7062, 1e-4);
  EXPECT_NEAR(exp::student_t_quantile(0.975, 4), 2.7764, 1e-4);
  EXPECT_NEAR(exp::student_t_quantile(0.975, 30), 2.0423, 1e-4);
  EXPECT_NEAR(exp::student_t_quantile(0.975, 100000), 1.95996, 1e-4);
  EXPECT_NEAR(exp::student_t_quantile(0.025, 4), -2.7764, 1e-4);
  const auto i = exp::t_interval({1, 2, 3, 4, 5});
  EXPECT_DOUBLE_EQ(i.mean, 3);
  EXPECT_NEAR(i.half_width, 2.7764 * std::sqrt(2.5) / std::sqrt(5.0), 1e-4);
  EXPECT_TRUE(std::isnan(exp::t_interval({7}).half_width));
}

TEST(ReportStats, RunNumbersUseTheLastHundredIterationsAndTheNinetyPercentRule) {
  // 300 iterations: objective -100 for the first 100, then a step to -20 at iteration 150.
  std::map<std::string, std::vector<double>> c;
  for (int t = 0; t < 300; ++t) {
    c["iteration"].push_back(t);
    c["env_steps"].push_back(10.0 * (t + 1));
    c["objective_return"].push_back(t < 150 ? -100 : -20);
    c["utility_return"].push_back(t);
    c["constraint_violation"].push_back(t >= 200 ? 1 : 5);
    c["peak_violation_rate"].push_back(0.5);
  }
  const auto r = exp::run_numbers(c);
  EXPECT_DOUBLE_EQ(r.objective_return, -20);
  EXPECT_DOUBLE_EQ(r.utility_return, 249.5);  // mean of 200..299
  EXPECT_DOUBLE_EQ(r.constraint_violation, 1);
  EXPECT_DOUBLE_EQ(r.env_steps, 3000);
  // Target -100 + 0.9 * 80 = -28; a 20-wide trailing mean of the step passes it when
  // k - 149 >= 18 of the 20 values are -20, i.e. at iteration 167.
  EXPECT_DOUBLE_EQ(r.iterations_to_90, 167);
  EXPECT_DOUBLE_EQ(r.env_steps_to_90, 1680);
  // Getting worse is measured the same way, towards the final value.
  for (auto& v : c["objective_return"]) v = v == -20 ? -180 : v;
  EXPECT_DOUBLE_EQ(exp::run_numbers(c).iterations_to_90, 167);
}

}  // namespace
