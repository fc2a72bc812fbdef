// depaint sweep + depaint report end to end on a CI-sized grid (2 seeds, tiny
// batches): the run folders, skipping on a second call, and the report's numbers
// recomputed here from each run's metrics.csv. Also: the shipped experiment files
// expand to the paper's grids, and bad input exits 2 naming the key.
#include <gtest/gtest.h>

#include "support/test_support.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "io/atomic_file.hpp"
#include "io/metrics.hpp"

namespace {

namespace fs = std::filesystem;

using Result = depaint::testing::CommandResult;
Result run(const std::string& args) { return depaint::testing::run_command(DEPAINT_BIN, args); }

int count_lines_starting(const std::string& text, const std::string& prefix) {
  int n = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    if (text.compare(pos, prefix.size(), prefix) == 0) ++n;
    pos = end + 1;
  }
  return n;
}

class CliSweepTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("depaint_cli_sweep_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "_" +
            std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(CliSweepTest, ShippedExperimentFilesExpandToThePaperGrids) {
  const std::string src = DEPAINT_SOURCE_DIR;
  // 6 tasks x 3 graphs, 6 tasks x 2 learners, 2 betas; x 5 seeds. pursuit: 3 tasks x 2 variants x 3 seeds.
  // baselines: 3 tasks x 6 learners x 5 seeds; the tunings: 12 and 6 settings x 2 seeds.
  const std::pair<const char*, int> expected[] = {{"exp1", 90},
                                                  {"exp2", 60},
                                                  {"exp3", 10},
                                                  {"pursuit", 18},
                                                  {"baselines", 90},
                                                  {"tune_ppo_lagrangian", 24},
                                                  {"tune_safe_dec_pg", 12}};
  for (const auto& [name, runs] : expected) {
    const Result r = run("sweep " + src + "/configs/" + name + ".toml --dry-run --out " + (dir_ / "x").string());
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_EQ(count_lines_starting(r.output, "run "), runs) << name << "\n" << r.output;
  }
  EXPECT_FALSE(fs::exists(dir_ / "x"));  // a dry run writes nothing
  // exp2's CMIX runs get n times DePAint's iterations (+ the initialisation): 5 agents.
  const Result r = run("sweep " + src + "/configs/exp2.toml --dry-run --out " + (dir_ / "x").string());
  EXPECT_NE(r.output.find("coopnav-n5_CMIX/seed0 --set threads=1"), std::string::npos);
  EXPECT_NE(r.output.find("iterations=10004 --set seed=0"), std::string::npos) << r.output;
}

TEST_F(CliSweepTest, BadInputExitsTwoNamingTheKey) {
  const fs::path bad = dir_ / "bad.toml";
  std::ofstream(bad) << "[sweep]\nname = \"b\"\n[[sweep.axis]]\nname = \"t\"\nkey = \"topolgy\"\nvalues = [\"ring\"]\n";
  Result r = run("sweep " + bad.string() + " --dry-run");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("topolgy"), std::string::npos) << r.output;
  r = run("sweep " + bad.string() + " --dry-run --set no_such_key=1");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  r = run("report " + dir_.string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("sweep.json"), std::string::npos) << r.output;
}

// The smoothed-objective rule of the report, written again from its definition.
double iterations_to_90(const std::vector<double>& it, const std::vector<double>& obj) {
  const std::size_t n = obj.size(), w = std::clamp<std::size_t>(n / 10, 1, 100);
  double start = 0, final = 0;
  for (std::size_t k = 0; k < w; ++k) start += obj[k] / static_cast<double>(w);
  for (std::size_t k = n - w; k < n; ++k) final += obj[k] / static_cast<double>(w);
  const double target = start + 0.9 * (final - start);
  for (std::size_t k = 0; k < n; ++k) {
    double s = 0;
    const std::size_t first = k >= 19 ? k - 19 : 0;
    for (std::size_t j = first; j <= k; ++j) s += obj[j];
    s /= static_cast<double>(k - first + 1);
    if ((final > start && s >= target) || (final < start && s <= target) || final == start) return it[k];
  }
  return NAN;
}

// A newline in the report title used to end gnuplot's string and
// run the next line as a command.
TEST_F(CliSweepTest, AReportTitleCannotRunGnuplotCommands) {
  const fs::path pwned = dir_ / "pwned";
  const fs::path file = dir_ / "evil.toml";
  std::ofstream(file) << "iterations = 3\neval_episodes = 1\n[depaint]\nbatch = 2\nhorizon = 5\n"
                         "[sweep]\nname = \"evil\"\nseeds = [0]\n"
                         "[[sweep.axis]]\nname = \"topology\"\nkey = \"topology\"\nvalues = [\"ring\"]\n"
                         "[sweep.report]\ntitle = \"x\\nsystem(\\\"touch "
                      << pwned.string() << "\\\")\\n# it's\"\n";
  const fs::path out = dir_ / "out";
  Result r = run("sweep " + file.string() + " --out " + out.string() + " --jobs 1");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run("report " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(fs::exists(pwned)) << "the title ran a gnuplot command";
  EXPECT_GT(fs::file_size(out / "report" / "evil_objective_return.png"), 1000u);
  EXPECT_NE(depaint::io::read_file((out / "report" / "report.md").string()).find("touch " + pwned.string()),
            std::string::npos);
}

TEST_F(CliSweepTest, SweepThenReportOnACiSizedGrid) {
  const fs::path file = dir_ / "ci.toml";
  std::ofstream(file) << "iterations = 24\neval_episodes = 2\n[depaint]\nbatch = 2\nhorizon = 5\n[cmix]\nepisodes = 2\n"
                         "[sweep]\nname = \"ci\"\nseeds = [0, 1, 2]\nmatch_cmix_budget = true\n"
                         "[[sweep.axis]]\nname = \"task\"\nvalues = [\n"
                         "  { label = \"n2\", set = { env.agents = 2 } },\n"
                         "  { label = \"n3\", set = { env.agents = 3 } },\n]\n"
                         "[[sweep.axis]]\nname = \"algorithm\"\nkey = \"algorithm\"\nvalues = [\"depaint\", \"cmix\"]\n"
                         "[sweep.report]\ncommon_budget = true\n";
  const fs::path out = dir_ / "out";
  // --seeds 2 overrides the file's three seeds; --set applies to every run.
  Result r = run("sweep " + file.string() + " --out " + out.string() + " --jobs 2 --seeds 2 --set gamma=0.95");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("[8/8]"), std::string::npos) << r.output;
  for (const char* label : {"n2_depaint", "n2_cmix", "n3_depaint", "n3_cmix"})
    for (const char* seed : {"seed0", "seed1"}) {
      const fs::path d = out / label / seed;
      EXPECT_TRUE(fs::exists(d / "summary.json")) << d;
      EXPECT_NE(depaint::io::read_file((d / "config.toml").string()).find("gamma = 0.95"), std::string::npos) << d;
    }
  EXPECT_FALSE(fs::exists(out / "n2_depaint" / "seed2"));
  // Same env_steps for both learners: 3 agents x 2 x 5 x 25 = 750 nominal; coop-nav can end early.
  const auto depaint_steps = depaint::io::read_metrics_csv((out / "n3_depaint" / "seed0" / "metrics.csv").string());
  const auto cmix_steps = depaint::io::read_metrics_csv((out / "n3_cmix" / "seed0" / "metrics.csv").string());
  EXPECT_EQ(cmix_steps.at("iteration").size(), 75u);  // T' + 1 = 3 * 25
  EXPECT_LE(depaint_steps.at("env_steps").back(), 750);
  EXPECT_LE(cmix_steps.at("env_steps").back(), 750);

  // A second call finds everything done; a removed summary makes one run again.
  r = run("sweep " + file.string() + " --out " + out.string() + " --jobs 2 --seeds 2 --set gamma=0.95");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("8 complete, 0 to run"), std::string::npos) << r.output;
  fs::remove(out / "n2_cmix" / "seed1" / "summary.json");
  r = run("sweep " + file.string() + " --out " + out.string() + " --jobs 2 --seeds 2 --set gamma=0.95");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("7 complete, 1 to run"), std::string::npos) << r.output;
  // Other settings over finished results: refused, nothing mixed.
  r = run("sweep " + file.string() + " --out " + out.string() + " --seeds 2");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("gamma"), std::string::npos) << r.output;

  r = run("report " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const fs::path rep = out / "report";
  for (const char* m : {"objective_return", "utility_return", "constraint_violation", "peak_violation_rate"})
    EXPECT_GT(fs::file_size(rep / ("ci_" + std::string(m) + ".png")), 1000u) << m;
  const std::string md = depaint::io::read_file((rep / "report.md").string());
  const auto js = nlohmann::json::parse(depaint::io::read_file((rep / "report.json").string()));
  ASSERT_EQ(js["sweeps"].size(), 1u);
  const auto& rows = js["sweeps"][0]["rows"];
  ASSERT_EQ(rows.size(), 4u);
  const double t1 = 12.706204736;  // t quantile 0.975, 1 degree of freedom (2 seeds)
  for (const auto& row : rows) {
    const std::string label = row["label"];
    ASSERT_EQ(row["runs"].size(), 2u) << label;
    std::map<std::string, std::vector<double>> per_seed;
    for (const char* seed : {"seed0", "seed1"}) {
      const auto c = depaint::io::read_metrics_csv((out / label / seed / "metrics.csv").string());
      for (const char* m : {"objective_return", "utility_return", "constraint_violation", "peak_violation_rate"}) {
        const auto& v = c.at(m);  // fewer than 100 rows: the mean of all of them
        double s = 0;
        for (double x : v) s += x;
        per_seed[m].push_back(s / static_cast<double>(v.size()));
      }
      per_seed["iterations_to_90"].push_back(iterations_to_90(c.at("iteration"), c.at("objective_return")));
      per_seed["env_steps"].push_back(c.at("env_steps").back());
    }
    for (const auto& [m, v] : per_seed) {
      const auto& got = row["summary"][m];
      if (std::isnan(v[0]) || std::isnan(v[1])) {  // "never reached" is left out of the mean
        EXPECT_LT(got["n"].get<int>(), 2) << label << " " << m;
        continue;
      }
      const double mean = 0.5 * (v[0] + v[1]);
      const double half = t1 * std::fabs(v[0] - v[1]) / std::sqrt(2.0) / std::sqrt(2.0);
      EXPECT_NEAR(got["mean"].get<double>(), mean, 1e-9 * (1 + std::fabs(mean))) << label << " " << m;
      EXPECT_NEAR(got["half_width"].get<double>(), half, 1e-6 * (1 + half)) << label << " " << m;
      EXPECT_EQ(got["n"].get<int>(), 2) << label << " " << m;
    }
    // The Markdown row says the same numbers (4 significant digits).
    char cell[64];
    std::snprintf(cell, sizeof cell, "%.4g ± ",
                  0.5 * (per_seed["objective_return"][0] + per_seed["objective_return"][1]));
    const std::string coords =
        "| " + std::string(row["coords"]["task"]) + " | " + std::string(row["coords"]["algorithm"]) + " | 2 | " + cell;
    EXPECT_NE(md.find(coords), std::string::npos) << coords << "\n" << md;
  }
  EXPECT_NE(md.find("last 100 iterations"), std::string::npos);
}

// Predator-prey columns: a sweep with a task that logs capture_rate and one that
// does not gets "captures per episode" in its table, recomputed here, and n/a
// for the cooperative-navigation row.
TEST_F(CliSweepTest, ReportTablesCarryCaptureRateWhereRunsLogIt) {
  const fs::path file = dir_ / "pp.toml";
  std::ofstream(file)
      << "iterations = 12\neval_episodes = 2\n[depaint]\nbatch = 2\nhorizon = 5\n"
         "[sweep]\nname = \"pp\"\nseeds = [0, 1]\n"
         "[[sweep.axis]]\nname = \"task\"\nvalues = [\n"
         "  { label = \"cn\", set = { env.agents = 2 } },\n"
         "  { label = \"chase\", set = { env.name = \"predator_prey\", env.predators = 2, env.prey = 1,"
         " env.scripted_prey = true, env.scripted_prey_inset = 0.3, env.pursuit_shaping = 1.0 } },\n]\n";
  const fs::path out = dir_ / "out";
  Result r = run("sweep " + file.string() + " --out " + out.string() + " --jobs 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run("report " + out.string() + " --no-figures");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string md = depaint::io::read_file((out / "report" / "report.md").string());
  EXPECT_NE(md.find("| env steps | captures per episode |"), std::string::npos) << md;
  const auto js = nlohmann::json::parse(depaint::io::read_file((out / "report" / "report.json").string()));
  const auto& rows = js["sweeps"][0]["rows"];
  ASSERT_EQ(rows.size(), 2u);
  for (const auto& row : rows) {
    const std::string label = row["label"];
    if (label == "cn") {
      EXPECT_FALSE(row["summary"].contains("capture_rate"));
      continue;
    }
    double mean = 0;
    for (const char* seed : {"seed0", "seed1"}) {
      const auto c = depaint::io::read_metrics_csv((out / label / seed / "metrics.csv").string());
      double s = 0;
      for (double x : c.at("capture_rate")) s += x;
      mean += 0.5 * s / static_cast<double>(c.at("capture_rate").size());
    }
    EXPECT_NEAR(row["summary"]["capture_rate"]["mean"].get<double>(), mean, 1e-12) << label;
    EXPECT_EQ(row["summary"]["capture_rate"]["n"].get<int>(), 2);
  }
  // The coop-nav row's captures cell (the last before wall seconds) is n/a (its runs have no capture_rate).
  const auto at = md.find("| cn | 2 |");
  ASSERT_NE(at, std::string::npos) << md;
  std::string line = md.substr(at, md.find('\n', at) - at);
  line = line.substr(0, line.size() - 2);       // drop the final " |"
  line = line.substr(0, line.rfind(" |") + 2);  // drop the wall-seconds cell
  EXPECT_EQ(line.substr(line.size() - 6), " n/a |") << line;
}

// One task in the whole sweep: its figures carry the reference teams as dashed
// lines (the objective figure differs from the one drawn with --no-controllers)
// and the report says which they are.
TEST_F(CliSweepTest, ReportDrawsTheReferenceTeamsIntoTheFiguresOfAOneTaskSweep) {
  const fs::path file = dir_ / "one.toml";
  std::ofstream(file) << "iterations = 6\neval_episodes = 2\n[depaint]\nbatch = 2\nhorizon = 5\n"
                         "[sweep]\nname = \"one\"\nseeds = [0, 1]\n"
                         "[[sweep.axis]]\nname = \"beta\"\nkey = \"depaint.beta\"\nvalues = [0.2, 1.0]\n";
  const fs::path out = dir_ / "out";
  Result r = run("sweep " + file.string() + " --out " + out.string() + " --jobs 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run("report " + out.string() + " --controller-episodes 50");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run("report " + out.string() + " --no-controllers --out " + (dir_ / "plain").string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string with = depaint::io::read_file((out / "report" / "one_objective_return.png").string());
  const std::string without = depaint::io::read_file((dir_ / "plain" / "one_objective_return.png").string());
  EXPECT_GT(without.size(), 1000u);
  EXPECT_NE(with, without);
  const std::string md = depaint::io::read_file((out / "report" / "report.md").string());
  EXPECT_NE(md.find("draw these reference teams (random, landmark) as dashed"), std::string::npos) << md;
  const std::string plain_md = depaint::io::read_file((dir_ / "plain" / "report.md").string());
  EXPECT_EQ(plain_md.find("dashed"), std::string::npos) << plain_md;
}

}  // namespace

// scale_axis (configs/scale.toml): the final numbers and the wall time against a
// numeric axis, a column per other-axis combination, recomputed here from the
// per-run numbers of report.json; the table's wall-seconds column and its figure.
TEST_F(CliSweepTest, ReportDrawsFinalNumbersAndWallTimeAgainstTheScaleAxis) {
  const fs::path file = dir_ / "scale.toml";
  std::ofstream(file) << "iterations = 6\neval_episodes = 2\n[depaint]\nbatch = 2\nhorizon = 5\n[cmix]\nepisodes = 2\n"
                         "[sweep]\nname = \"sc\"\nseeds = [0, 1]\nmatch_cmix_budget = true\n"
                         "[[sweep.axis]]\nname = \"n\"\nkey = \"env.agents\"\nvalues = [2, 3]\n"
                         "[[sweep.axis]]\nname = \"algorithm\"\nkey = \"algorithm\"\nvalues = [\"depaint\", \"cmix\"]\n"
                         "[sweep.report]\npanels = [\"n\"]\ncurves = [\"algorithm\"]\nscale_axis = \"n\"\n";
  const fs::path out = dir_ / "out";
  Result r = run("sweep " + file.string() + " --out " + out.string() + " --jobs 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = run("report " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const fs::path rep = out / "report";
  EXPECT_GT(fs::file_size(rep / "sc_scaling.png"), 1000u);
  const std::string md = depaint::io::read_file((rep / "report.md").string());
  EXPECT_NE(md.find("| env steps | wall seconds |"), std::string::npos) << md;
  const auto scale = md.find("### Against n");
  ASSERT_NE(scale, std::string::npos) << md;
  EXPECT_NE(md.find("| n | depaint | cmix |", scale), std::string::npos) << md;
  EXPECT_NE(md.find("**wall seconds**", scale), std::string::npos) << md;
  const auto js = nlohmann::json::parse(depaint::io::read_file((rep / "report.json").string()));
  for (const auto& row : js["sweeps"][0]["rows"]) {
    double sum = 0;
    for (const auto& run : row["runs"]) {
      EXPECT_GT(run["wall_seconds"].get<double>(), 0.0);
      sum += run["wall_seconds"].get<double>();
    }
    EXPECT_NEAR(row["summary"]["wall_seconds"]["mean"].get<double>(), sum / 2, 1e-9 * sum);
    // The n = <value> row of the objective table holds this point's cell.
    char cell[64];
    std::snprintf(cell, sizeof cell, "%.4g ± ", row["summary"]["objective_return"]["mean"].get<double>());
    const std::string line_start = "| " + std::string(row["coords"]["n"]) + " |";
    const auto at = md.find(line_start, scale);
    ASSERT_NE(at, std::string::npos) << line_start << "\n" << md;
    EXPECT_NE(md.substr(at, md.find('\n', at) - at).find(cell), std::string::npos) << cell << "\n" << md;
  }
}
