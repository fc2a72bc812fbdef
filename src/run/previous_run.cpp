#include "run/previous_run.hpp"

#include <filesystem>
#include <stdexcept>
#include <system_error>

#include "run/checkpoint.hpp"

namespace depaint::run {

namespace fs = std::filesystem;

namespace {

void remove_or_throw(const fs::path& p) {
  std::error_code ec;
  fs::remove_all(p, ec);
  if (ec) throw std::runtime_error("--force: cannot remove the earlier run's " + p.string() + ": " + ec.message());
}

// The number in NAME = PREFIX<digits>SUFFIX, or -1.
long long index_in(const std::string& name, const std::string& prefix, const std::string& suffix) {
  if (name.size() <= prefix.size() + suffix.size() || name.compare(0, prefix.size(), prefix) != 0 ||
      name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
    return -1;
  const std::string digits = name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
  if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) return -1;
  return std::stoll(digits);
}

}  // namespace

void remove_previous_team_outputs(const std::string& out_dir, int first_foreign) {
  const fs::path out(out_dir);
  for (const char* name : {"metrics.csv", "policy.bin", "summary.json", "curves.png"}) remove_or_throw(out / name);
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(out, ec)) {
    const std::string name = entry.path().filename().string();
    if (index_in(name, "metrics.rank", ".csv") >= first_foreign ||
        index_in(name, "failed.rank", ".txt") >= first_foreign)
      remove_or_throw(entry.path());
  }
  const fs::path checkpoints = fs::path(checkpoint_path(out_dir, 0, 0)).parent_path().parent_path();
  for (const auto& entry : fs::directory_iterator(checkpoints, ec)) {
    const long long a = index_in(entry.path().filename().string(), "agent", "");
    if (a >= first_foreign) remove_or_throw(entry.path());
  }
}

void remove_previous_agent_outputs(const std::string& out_dir, const std::vector<int>& agents, int rank) {
  for (int agent : agents) remove_or_throw(fs::path(checkpoint_path(out_dir, agent, 0)).parent_path());
  remove_or_throw(fs::path(out_dir) / ("metrics.rank" + std::to_string(rank) + ".csv"));
}

std::string failure_record_path(const std::string& out_dir, int rank) {
  return (fs::path(out_dir) / ("failed.rank" + std::to_string(rank) + ".txt")).string();
}

void remove_failure_record(const std::string& out_dir, int rank) {
  const fs::path record = failure_record_path(out_dir, rank);
  std::error_code ec;
  if (!fs::is_symlink(record, ec) && fs::exists(record, ec)) remove_or_throw(record);
}

}  // namespace depaint::run
