#include "io/metrics.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include "support/test_support.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "io/atomic_file.hpp"

namespace {

namespace fs = std::filesystem;
using namespace depaint::io;
using depaint::testing::error_of;
using depaint::testing::TempDir;

MetricsRow row(int it, double base) {
  MetricsRow r;
  r.iteration = it;
  r.env_steps = 600LL * it;
  r.objective_return = -base * 1.1;
  r.utility_return = base / 3.0;
  r.constraint_violation = 0.1 + 0.2;
  r.peak_violation_rate = 1.0 / 7.0;
  r.consensus_error = it == 0 ? 0.0 : 1e-12 * it;
  r.lambda_mean = base;
  r.wall_seconds = 0.5 * it;
  return r;
}

// The spelling metrics.csv files have always had: "%.15g", else "%.16g", else "%.17g",
// the first that reads back bit-identical (the loop format_double used to run).
std::string legacy_format(double v) {
  char buf[64];
  for (int precision : {15, 16, 17}) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, v);
    const double back = std::strtod(buf, nullptr);
    if (precision == 17 || std::memcmp(&back, &v, sizeof v) == 0) break;
  }
  return buf;
}

TEST(FormatDouble, SpellsEveryDoubleAsMetricsFilesAlwaysHave) {
  std::vector<double> values = {0.0,     -0.0,
                                0.1,     1.0 / 3,
                                2.0 / 3, 1e23,
                                5e-324,  1.7976931348623157e308,
                                100,     120000,
                                1e15,    1e16,
                                1e17,    123456789012345678.0,
                                0.5,     9.999999999999999e22};
  for (int e = -1074; e <= 1023; ++e) {  // powers of two: where the round-trip interval is lopsided
    values.push_back(std::ldexp(1.0, e));
    values.push_back(std::nextafter(std::ldexp(1.0, e), 0.0));
    values.push_back(std::nextafter(std::ldexp(1.0, e), INFINITY));
  }
  unsigned long long state = 987654321;
  for (int k = 0; k < 200000; ++k) {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    double v;
    std::memcpy(&v, &state, sizeof v);
    if (std::isfinite(v)) values.push_back(v);
    values.push_back(static_cast<double>(state >> 11) * 0x1p-53 * 200 - 100);  // metric-like magnitudes
    values.push_back(static_cast<double>(static_cast<float>(values.back())));  // float-derived
  }
  for (double v : values) ASSERT_EQ(format_double(v), legacy_format(v)) << legacy_format(v);
}

TEST(FormatDouble, ShortestRoundTrip) {
  EXPECT_EQ(format_double(0.1), "0.1");
  EXPECT_EQ(format_double(0.1 + 0.2), "0.30000000000000004");
  EXPECT_EQ(format_double(1.0), "1");
  EXPECT_EQ(format_double(-0.0), "-0");
  EXPECT_EQ(format_double(1e-300), "1e-300");
  EXPECT_EQ(format_double(std::numeric_limits<double>::quiet_NaN()), "nan");
  EXPECT_EQ(format_double(-std::numeric_limits<double>::infinity()), "-inf");
  // Every double comes back bit-identical.
  unsigned long long state = 12345;
  for (int k = 0; k < 20000; ++k) {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    double v;
    std::memcpy(&v, &state, sizeof v);
    if (!std::isfinite(v)) continue;
    const std::string s = format_double(v);
    const double back = std::strtod(s.c_str(), nullptr);
    ASSERT_EQ(std::memcmp(&back, &v, sizeof v), 0) << s;
    ASSERT_LE(s.size(), 24u);
  }
}

TEST(Metrics, HeaderAndDeterministicBytes) {
  TempDir dir;
  auto write = [&](const std::string& name) {
    MetricsWriter w(dir / name);
    for (int it = 0; it < 5; ++it) {
      MetricsRow r = row(it, 10.0 + it);
      r.extra = {{"predator_return", 0.25 * it}, {"prey_return", -0.25 * it}};
      w.append(r);
      w.flush();
    }
    EXPECT_EQ(w.rows().size(), 5u);
    return read_file(dir / name);
  };
  const std::string a = write("a.csv"), b = write("b.csv");
  EXPECT_EQ(a, b);
  EXPECT_EQ(a.substr(0, a.find('\n')),
            "iteration,env_steps,objective_return,utility_return,constraint_violation,peak_violation_rate,"
            "consensus_error,lambda_mean,wall_seconds,predator_return,prey_return");
  // The second row, exactly.
  const auto second = a.find('\n', a.find('\n') + 1) + 1;
  EXPECT_EQ(a.substr(second, a.find('\n', second) - second),
            "1,600,-12.100000000000001,3.6666666666666665,0.30000000000000004,0.14285714285714285,1e-12,11,0.5,0.25,-"
            "0.25");
}

TEST(Metrics, ReadBack) {
  TempDir dir;
  MetricsWriter w(dir / "metrics.csv");
  for (int it = 0; it < 4; ++it) w.append(row(it, 3.0 * it + 0.1));
  w.flush();
  const auto cols = read_metrics_csv(dir / "metrics.csv");
  ASSERT_EQ(cols.size(), 9u);
  ASSERT_EQ(cols.at("iteration").size(), 4u);
  for (int it = 0; it < 4; ++it) {
    const MetricsRow r = row(it, 3.0 * it + 0.1);
    EXPECT_EQ(cols.at("iteration")[it], it);
    EXPECT_EQ(cols.at("env_steps")[it], static_cast<double>(r.env_steps));
    EXPECT_EQ(cols.at("objective_return")[it], r.objective_return);  // exact, not approximate
    EXPECT_EQ(cols.at("utility_return")[it], r.utility_return);
    EXPECT_EQ(cols.at("constraint_violation")[it], r.constraint_violation);
    EXPECT_EQ(cols.at("peak_violation_rate")[it], r.peak_violation_rate);
    EXPECT_EQ(cols.at("consensus_error")[it], r.consensus_error);
    EXPECT_EQ(cols.at("lambda_mean")[it], r.lambda_mean);
    EXPECT_EQ(cols.at("wall_seconds")[it], r.wall_seconds);
  }
}

TEST(Metrics, FlushBeforeAnyRowWritesTheHeader) {
  TempDir dir;
  MetricsWriter w(dir / "m.csv");
  w.flush();
  const auto cols = read_metrics_csv(dir / "m.csv");
  EXPECT_EQ(cols.size(), 9u);
  EXPECT_TRUE(cols.at("lambda_mean").empty());
}

TEST(Metrics, AppendDoesNotWrite) {
  TempDir dir;
  MetricsWriter w(dir / "m.csv");
  w.append(row(0, 1));
  EXPECT_FALSE(fs::exists(dir / "m.csv"));
  w.flush();
  EXPECT_TRUE(fs::exists(dir / "m.csv"));
}

TEST(Metrics, ExtraColumnsMustNotChange) {
  TempDir dir;
  MetricsWriter w(dir / "m.csv");
  MetricsRow r = row(0, 1);
  r.extra = {{"predator_return", 1.0}};
  w.append(r);
  r.extra = {{"prey_return", 1.0}};
  EXPECT_CONTAINS(error_of([&] { w.append(r); }), "extra columns");
  r.extra = {};
  EXPECT_CONTAINS(error_of([&] { w.append(r); }), "m.csv");
  EXPECT_EQ(w.rows().size(), 1u);  // the bad rows were not kept

  MetricsWriter dup(dir / "d.csv");
  MetricsRow d = row(0, 1);
  d.extra = {{"lambda_mean", 1.0}};
  EXPECT_CONTAINS(error_of([&] { dup.append(d); }), "duplicate column");
}

TEST(Metrics, MalformedCsvNamesFileAndLine) {
  TempDir dir;
  const std::string p = dir / "bad.csv";
  write_file_atomic(p, "iteration,env_steps\n0,10\n1,x\n");
  std::string e = error_of([&] { read_metrics_csv(p); });
  EXPECT_CONTAINS(e, p + ":3");
  EXPECT_CONTAINS(e, "env_steps");
  write_file_atomic(p, "iteration,env_steps\n0,10,5\n");
  EXPECT_CONTAINS(error_of([&] { read_metrics_csv(p); }), p + ":2: expected 2 fields, got 3");
  write_file_atomic(p, "");
  EXPECT_CONTAINS(error_of([&] { read_metrics_csv(p); }), "empty file");
  write_file_atomic(p, "a,a\n1,2\n");
  EXPECT_CONTAINS(error_of([&] { read_metrics_csv(p); }), "duplicate column");
  EXPECT_CONTAINS(error_of<FileError>([&] { read_metrics_csv(dir / "missing.csv"); }), dir / "missing.csv");
}

TEST(AtomicFile, WriteReplacesAndLeavesNoTmp) {
  TempDir dir;
  const std::string p = dir / "out.txt";
  write_file_atomic(p, "first version, longer than the second\n");
  write_file_atomic(p, "second\n");
  EXPECT_EQ(read_file(p), "second\n");
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    ++files;
    EXPECT_EQ(entry.path().filename(), "out.txt");
  }
  EXPECT_EQ(files, 1);
  // Binary contents (NUL bytes) survive.
  const std::string binary("a\0b\xff", 4);
  write_file_atomic(p, binary);
  EXPECT_EQ(read_file(p), binary);
}

TEST(AtomicFile, UnwritablePathsAreNamed) {
  TempDir dir;
  const std::string regular = dir / "plain";
  write_file_atomic(regular, "x");
  const std::string under_file = regular + "/sub/out.txt";
  EXPECT_CONTAINS(error_of<FileError>([&] { write_file_atomic(under_file, "y"); }), under_file);
  EXPECT_CONTAINS(error_of<FileError>([&] { write_file_atomic("/proc/depaint-x", "y"); }), "/proc/depaint-x");
  EXPECT_CONTAINS(error_of<FileError>([&] { read_file(dir / "nope"); }), dir / "nope");
  int files = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 1);  // no tmp left behind by the failures
}

TEST(AtomicFile, EnsureWritableDir) {
  TempDir dir;
  const std::string nested = dir / "a/b/c";
  ensure_writable_dir(nested);
  EXPECT_TRUE(fs::is_directory(nested));
  EXPECT_TRUE(fs::is_empty(nested));  // the probe file is gone
  ensure_writable_dir(nested);        // existing folder: fine
  const std::string regular = dir / "plain";
  write_file_atomic(regular, "x");
  EXPECT_CONTAINS(error_of<FileError>([&] { ensure_writable_dir(regular + "/sub"); }), regular + "/sub");
  EXPECT_CONTAINS(error_of<FileError>([&] { ensure_writable_dir(regular); }), regular);
  EXPECT_CONTAINS(error_of<FileError>([&] { ensure_writable_dir("/proc/depaint-x"); }), "/proc/depaint-x");
  if (::geteuid() != 0) {  // root writes anywhere; the mode test only means something for others
    const std::string ro = dir / "ro";
    fs::create_directory(ro);
    fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec);
    EXPECT_CONTAINS(error_of([&] { ensure_writable_dir(ro); }), ro);
    fs::permissions(ro, fs::perms::owner_all);
  }
}

}  // namespace
