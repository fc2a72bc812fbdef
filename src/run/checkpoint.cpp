#include "run/checkpoint.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iterator>
#include <map>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "io/atomic_file.hpp"

namespace depaint::run {

namespace fs = std::filesystem;

namespace {
constexpr const char* kMagic = "DEPAINT-CHECKPOINT 2\n";  // 2: an FNV-1a checksum of the state follows the fingerprint

std::uint64_t checksum(std::string_view bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char ch : bytes) h = (h ^ ch) * 0x100000001b3ULL;
  return h;
}

std::string agent_dir(const std::string& out_dir, int agent) {
  return (fs::path(out_dir) / "checkpoints" / ("agent" + std::to_string(agent))).string();
}
}  // namespace

namespace {
// The config with every key that cannot change results set to its default.
io::RunConfig result_part(const io::RunConfig& config) {
  io::RunConfig c = config;
  const io::RunConfig defaults;
  c.backend = defaults.backend;
  c.problem.threads = defaults.problem.threads;
  c.problem.iterations = defaults.problem.iterations;
  c.checkpoint_every = defaults.checkpoint_every;
  c.checkpoint_keep = defaults.checkpoint_keep;
  c.comm_timeout_seconds = defaults.comm_timeout_seconds;
  c.comm_spin_seconds = defaults.comm_spin_seconds;
  c.eval_episodes = defaults.eval_episodes;
  return c;
}

}  // namespace

std::uint64_t config_fingerprint(const io::RunConfig& config) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char ch : io::to_toml(result_part(config))) h = (h ^ ch) * 0x100000001b3ULL;
  return h;
}

std::vector<std::string> differing_result_keys(const io::RunConfig& a, const io::RunConfig& b) {
  return io::differing_keys(result_part(a), result_part(b));
}

std::string checkpoint_path(const std::string& out_dir, int agent, int iteration) {
  return (fs::path(agent_dir(out_dir, agent)) / ("iter" + std::to_string(iteration) + ".bin")).string();
}

void save_checkpoint(const std::string& out_dir, const algo::Learner& learner, int local_index,
                     std::uint64_t fingerprint, int keep) {
  const int agent = learner.local_agents().at(static_cast<std::size_t>(local_index));
  fs::create_directories(agent_dir(out_dir, agent));
  const std::string state = learner.save_agent_state(local_index);
  const std::uint64_t sum = checksum(state);
  std::string bytes = kMagic;
  bytes.append(reinterpret_cast<const char*>(&fingerprint), sizeof fingerprint);
  bytes.append(reinterpret_cast<const char*>(&sum), sizeof sum);
  bytes += state;
  io::write_file_atomic(checkpoint_path(out_dir, agent, learner.iterations_done()), bytes);
  if (keep <= 0) return;
  // Only after the new file is in place; a resumed run's later iterations sort last too.
  const std::vector<int> its = checkpoint_iterations(out_dir, agent);
  for (std::size_t k = 0; k + static_cast<std::size_t>(keep) < its.size(); ++k) {
    std::error_code ec;
    fs::remove(checkpoint_path(out_dir, agent, its[k]), ec);
    if (ec)
      throw std::runtime_error("cannot delete old checkpoint " + checkpoint_path(out_dir, agent, its[k]) + ": " +
                               ec.message());
  }
}

void load_checkpoint(const std::string& out_dir, algo::Learner& learner, int local_index, int iteration,
                     std::uint64_t fingerprint) {
  const int agent = learner.local_agents().at(static_cast<std::size_t>(local_index));
  const std::string path = checkpoint_path(out_dir, agent, iteration);
  const std::string bytes = io::read_file(path);
  const std::size_t magic = std::char_traits<char>::length(kMagic);
  std::uint64_t stored = 0, sum = 0;
  if (bytes.size() < magic + sizeof stored + sizeof sum || bytes.compare(0, magic, kMagic) != 0)
    throw io::ConfigError(path + ": not a DePAint checkpoint (or one of an older format)");
  std::memcpy(&stored, bytes.data() + magic, sizeof stored);
  std::memcpy(&sum, bytes.data() + magic + sizeof stored, sizeof sum);
  const std::string_view state = std::string_view(bytes).substr(magic + sizeof stored + sizeof sum);
  if (checksum(state) != sum) throw io::ConfigError(path + ": damaged (its checksum does not match its contents)");
  if (stored != fingerprint)
    throw io::ConfigError(
        path +
        ": made with a different configuration (only backend, threads, iterations, "
        "checkpoint_every, checkpoint_keep, comm_timeout_seconds, comm_spin_seconds and eval_episodes may change on "
        "resume)");
  try {
    learner.load_agent_state(local_index, state);
  } catch (const std::exception& e) {
    throw io::ConfigError(path + ": " + e.what());
  }
}

std::vector<int> checkpoint_iterations(const std::string& out_dir, int agent) {
  std::vector<int> its;
  const fs::path dir = agent_dir(out_dir, agent);
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return its;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    // Only finished files: iter<t>.bin exactly (a torn write is still iter<t>.bin.tmp.<pid>).
    if (name.size() < 9 || name.compare(0, 4, "iter") != 0 || name.compare(name.size() - 4, 4, ".bin") != 0) continue;
    const std::string digits = name.substr(4, name.size() - 8);
    if (digits.empty() || digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos)
      continue;  // not ours: iter99999999999.bin would not fit an int
    its.push_back(std::stoi(digits));
  }
  std::sort(its.begin(), its.end());
  return its;
}

int common_checkpoint(const std::vector<std::vector<int>>& mine, const std::function<int(int)>& min_over_all) {
  // Iterations every local agent has; then the latest of them <= bound, or -1.
  std::vector<int> shared = mine.empty() ? std::vector<int>{} : mine.front();
  for (std::size_t k = 1; k < mine.size(); ++k) {
    std::vector<int> both;
    std::set_intersection(shared.begin(), shared.end(), mine[k].begin(), mine[k].end(), std::back_inserter(both));
    shared.swap(both);
  }
  auto best_below = [&](int bound) {
    auto it = std::upper_bound(shared.begin(), shared.end(), bound);
    return it == shared.begin() ? -1 : *std::prev(it);
  };
  int candidate = min_over_all(best_below(INT32_MAX - 1));
  // Shrink until everyone holds the candidate (converges: values only decrease).
  while (candidate >= 0) {
    const int agreed = min_over_all(best_below(candidate));
    if (agreed == candidate) return candidate;
    candidate = agreed;
  }
  return -1;
}

std::vector<io::MetricsRow> metrics_rows_until(const std::string& path, int last) {
  std::error_code ec;
  if (!fs::exists(path, ec))
    throw io::ConfigError("--resume: " + path + " is missing; the checkpoints of iteration " + std::to_string(last) +
                          " need the metrics rows 0.." + std::to_string(last) + " beside them");
  std::map<std::string, std::vector<double>> columns;
  try {
    columns = io::read_metrics_csv(path);
  } catch (const std::exception& e) {
    throw io::ConfigError(std::string("--resume: ") + e.what());
  }
  // The map is sorted by name; the header gives the order of the extra columns.
  const std::string text = io::read_file(path);
  std::vector<std::string> order;
  {
    std::string header = text.substr(0, text.find('\n'));
    std::size_t start = 0;
    while (start <= header.size()) {
      const std::size_t comma = std::min(header.find(',', start), header.size());
      order.push_back(header.substr(start, comma - start));
      start = comma + 1;
    }
  }
  static const char* const kColumns[] = {
      "iteration",           "env_steps",       "objective_return", "utility_return", "constraint_violation",
      "peak_violation_rate", "consensus_error", "lambda_mean",      "wall_seconds"};
  for (std::size_t c = 0; c < std::size(kColumns); ++c)
    if (c >= order.size() || order[c] != kColumns[c])
      throw io::ConfigError("--resume: " + path + ": column " + std::to_string(c + 1) + " must be " + kColumns[c]);
  auto bad_row = [&](std::size_t k, const std::string& what) {
    return io::ConfigError("--resume: " + path + ":" + std::to_string(k + 2) + ": " + what);
  };
  std::vector<io::MetricsRow> rows;
  const auto& it = columns.at("iteration");
  for (std::size_t k = 0; k < it.size(); ++k) {
    // Rows are iterations 0, 1, 2, ... in order; anything else is not a file this program wrote.
    if (it[k] != static_cast<double>(k)) throw bad_row(k, "iteration must be " + std::to_string(k));
    if (it[k] > last) break;
    const double steps = columns.at("env_steps")[k];
    if (!(steps >= 0 && steps <= 0x1p62 && steps == std::floor(steps)))
      throw bad_row(k, "env_steps must be a whole number in [0, 2^62]");
    io::MetricsRow r;
    r.iteration = static_cast<int>(it[k]);
    r.env_steps = static_cast<long long>(steps);
    r.objective_return = columns.at("objective_return")[k];
    r.utility_return = columns.at("utility_return")[k];
    r.constraint_violation = columns.at("constraint_violation")[k];
    r.peak_violation_rate = columns.at("peak_violation_rate")[k];
    r.consensus_error = columns.at("consensus_error")[k];  // NaN with private metrics
    r.lambda_mean = columns.at("lambda_mean")[k];
    r.wall_seconds = columns.at("wall_seconds")[k];
    if (!(r.wall_seconds >= 0 && std::isfinite(r.wall_seconds)))
      throw bad_row(k, "wall_seconds must be finite and >= 0");
    for (double v :
         {r.objective_return, r.utility_return, r.constraint_violation, r.peak_violation_rate, r.lambda_mean})
      if (!std::isfinite(v)) throw bad_row(k, "a figure is not finite");
    for (std::size_t c = 9; c < order.size(); ++c) r.extra.emplace_back(order[c], columns.at(order[c])[k]);
    rows.push_back(std::move(r));
  }
  if (static_cast<int>(rows.size()) != last + 1)
    throw io::ConfigError("--resume: " + path + " holds iterations 0.." +
                          std::to_string(static_cast<int>(rows.size()) - 1) + " but the checkpoints are of iteration " +
                          std::to_string(last));
  return rows;
}

void test_fault_hook(int iteration, int rank) {
  auto number = [](const char* name) {
    const char* v = std::getenv(name);
    return v != nullptr && *v != '\0' ? std::atoi(v) : -1;
  };
  const int only = number("DEPAINT_TEST_FAULT_RANK");
  if (only >= 0 && only != rank) return;
  if (number("DEPAINT_TEST_EXIT_AT_ITERATION") == iteration) _exit(1);             // a crash: no cleanup, no flush
  if (number("DEPAINT_TEST_KILL_AT_ITERATION") == iteration) std::raise(SIGKILL);  // killed from outside
  if (number("DEPAINT_TEST_PAUSE_AT_ITERATION") == iteration)  // a slow rank (as if stopped for a while)
    std::this_thread::sleep_for(std::chrono::seconds(std::max(0, number("DEPAINT_TEST_PAUSE_SECONDS"))));
  if (number("DEPAINT_TEST_HANG_AT_ITERATION") == iteration)
    for (;;) std::this_thread::sleep_for(std::chrono::seconds(1));
}

}  // namespace depaint::run
