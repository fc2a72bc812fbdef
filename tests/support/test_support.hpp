// Small helpers shared by the test programs.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#define EXPECT_CONTAINS(haystack, needle) EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << (haystack)

namespace depaint::testing {

// A fresh folder per test (mkdtemp), removed with everything in it afterwards.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "depaint-test") {
    std::string pattern = (std::filesystem::temp_directory_path() / (prefix + "-XXXXXX")).string();
    if (::mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed for " + pattern);
    path_ = pattern;
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string operator/(const std::string& name) const { return (std::filesystem::path(path_) / name).string(); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// The message of the exception of type E that f throws (a test failure if none).
template <class E = std::runtime_error, class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  ADD_FAILURE() << "no exception of the expected type was thrown";
  return "";
}

// Output (stdout and stderr) and exit code of a command.
struct CommandResult {
  int exit_code;
  std::string output;
};

// Run `program args` through the shell (tests only), capturing both streams.
inline CommandResult run_command(const std::string& program, const std::string& args) {
  const std::string command = program + " " + args + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return {-1, "popen failed: " + command};
  std::string out;
  std::array<char, 4096> buf{};
  while (std::size_t n = std::fread(buf.data(), 1, buf.size(), pipe)) out.append(buf.data(), n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

// One bad command line and a part of the message it must print.
struct BadInput {
  std::string args, expected_message;
};

// Each case exits non-zero, names what is wrong, and does not crash. Returns
// the results, in order, for checks of a caller's own.
inline std::vector<CommandResult> expect_clear_errors(const std::string& program, const std::vector<BadInput>& cases) {
  std::vector<CommandResult> results;
  for (const auto& c : cases) {
    const CommandResult r = run_command(program, c.args);
    EXPECT_NE(r.exit_code, 0) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.expected_message), std::string::npos)
        << c.args << "\n  expected the message to name: " << c.expected_message << "\n  got: " << r.output;
    EXPECT_EQ(r.output.find("terminate called"), std::string::npos) << c.args << "\n" << r.output;
    results.push_back(r);
  }
  return results;
}

// A whole file as bytes ("" when it cannot be read).
inline std::string slurp(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// metrics.csv without its wall_seconds column (the only one allowed to differ).
inline std::string metrics_without_wall(const std::filesystem::path& p) {
  std::istringstream in(slurp(p));
  std::string line, out;
  int wall_col = -1;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ls(line);
    std::string cell;
    while (std::getline(ls, cell, ',')) cells.push_back(cell);
    if (wall_col < 0)
      for (std::size_t k = 0; k < cells.size(); ++k)
        if (cells[k] == "wall_seconds") wall_col = static_cast<int>(k);
    for (std::size_t k = 0; k < cells.size(); ++k)
      if (static_cast<int>(k) != wall_col) out += cells[k] + ",";
    out += "\n";
  }
  return out;
}

// A gtest fixture with a fresh folder per test and a helper to write a file into it.
class FileFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() /
           ("depaint_" + std::string(info->test_suite_name()) + "_" + std::to_string(::getpid()) + "_" + info->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    const auto path = dir_ / name;
    std::ofstream(path) << text;
    return path.string();
  }
  std::filesystem::path dir_;
};

// fn() must throw an E whose message contains every one of `parts`.
template <class E, class Fn>
void expect_throw_with(Fn&& fn, const std::vector<std::string>& parts) {
  try {
    fn();
    ADD_FAILURE() << "expected an exception";
  } catch (const E& e) {
    const std::string msg = e.what();
    for (const auto& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
  }
}

}  // namespace depaint::testing
