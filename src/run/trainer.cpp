// The training run, top to bottom: build the learner and its communicator,
// write the resolved config, run the iterations (resuming from checkpoints when
// asked), keep metrics and checkpoints on disk as it goes, and end with the
// policy, the final evaluation, summary.json and curves.png. Every backend and
// learner goes through run_training; only Process differs.
#include "run/trainer.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <limits>

#include "algo/controllers.hpp"
#include "algo/learner.hpp"
#include "algo/team_policy.hpp"
#include "comm/in_process.hpp"
#include "graph/mixing.hpp"
#include "io/atomic_file.hpp"
#include "io/config_checks.hpp"
#include "io/plot.hpp"
#include "io/safe_files.hpp"
#include "run/checkpoint.hpp"
#include "run/previous_run.hpp"
#include "run/process.hpp"
#include "util/build_info.hpp"

namespace depaint::run {

namespace fs = std::filesystem;

namespace {

volatile std::sig_atomic_t g_stop_signal = 0;
volatile std::sig_atomic_t g_stop_signal_second = 0;  // CLOCK_MONOTONIC second of the first signal
// The flag is read only between iterations, and one iteration can be as long as
// asked (critic_epochs, epochs = 10^9): a signal at least kForceAfterSeconds after
// the first ends the process at once (default action; checkpoints are atomic,
// --resume works). Sooner ones are the same stop delivered twice (a terminal's
// Ctrl-C reaches a sweep's children and the sweep forwards SIGTERM; mpirun
// forwards one about a second after a scheduler signalled the ranks) and wait.
constexpr long kForceAfterSeconds = 5;
extern "C" void on_stop_signal(int sig) {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);  // async-signal-safe
  if (g_stop_signal == 0) {
    g_stop_signal_second = static_cast<std::sig_atomic_t>(now.tv_sec);
    g_stop_signal = 1;
    return;
  }
  if (now.tv_sec - g_stop_signal_second >= kForceAfterSeconds) {
    std::signal(sig, SIG_DFL);
    std::raise(sig);
  }
}

// SIGINT and SIGTERM set a flag that the loop reads between iterations; one
// 5 s or more later ends the process. SIGHUP (the terminal or ssh session went away)
// is treated like SIGTERM.
struct SignalScope {
  SignalScope(bool active, bool hangup) : active_(active), hangup_(active && hangup) {
    g_stop_signal = 0;
    if (!active_) return;
    previous_int_ = std::signal(SIGINT, on_stop_signal);
    previous_term_ = std::signal(SIGTERM, on_stop_signal);
    if (hangup_) previous_hup_ = std::signal(SIGHUP, on_stop_signal);
  }
  ~SignalScope() {
    if (!active_) return;
    std::signal(SIGINT, previous_int_);
    std::signal(SIGTERM, previous_term_);
    if (hangup_) std::signal(SIGHUP, previous_hup_);
  }
  SignalScope(const SignalScope&) = delete;
  SignalScope& operator=(const SignalScope&) = delete;

 private:
  bool active_, hangup_;
  void (*previous_int_)(int) = SIG_DFL;
  void (*previous_term_)(int) = SIG_DFL;
  void (*previous_hup_)(int) = SIG_DFL;
};

// An exclusive flock on OUT/.depaint.lock for the run's lifetime, so two runs
// cannot write one folder. The kernel drops it when the process dies, however it
// dies, so a killed run never leaves the folder locked (the file itself stays).
class OutDirLock {
 public:
  explicit OutDirLock(const fs::path& dir) {
    const std::string path = (dir / ".depaint.lock").string();
    fd_ = io::open_lock_file(path);  // never through a symbolic link
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      char holder[32] = {0};
      const ssize_t got = ::pread(fd_, holder, sizeof holder - 1, 0);
      ::close(fd_);
      throw io::ConfigError(
          dir.string() + " is in use by another depaint run" +
          (got > 0 ? std::string(" (pid ") + std::string(holder, std::strcspn(holder, "\n")) + ")" : "") +
          "; wait for it to finish or choose another --out");
    }
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd_, 0) == 0 && ::pwrite(fd_, pid.data(), pid.size(), 0) < 0) { /* the pid is only a hint */
    }
  }
  ~OutDirLock() {
    if (fd_ >= 0) ::close(fd_);  // releases the flock
  }
  OutDirLock(const OutDirLock&) = delete;
  OutDirLock& operator=(const OutDirLock&) = delete;

 private:
  int fd_ = -1;
};

// Files a killed atomic write left behind (NAME.tmp.<pid>): nobody else writes
// this folder while we hold its lock, so every one of them is stale.
void remove_stale_temporaries(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (!io::is_tmp_file_name(name)) continue;  // NAME.tmp.<pid>, and NAME.tmp.<pid>.png of a plot
    fs::remove(entry.path(), ec);
  }
}

// What a run leaves in its folder; one of them means the folder holds a run.
constexpr const char* kRunFiles[] = {"config.toml", "metrics.csv", "policy.bin", "summary.json"};

io::MetricsRow team_row(const algo::IterationStats& s, double wall) {
  io::MetricsRow row;
  row.iteration = s.iteration;
  row.env_steps = s.env_steps;
  row.objective_return = s.objective_return;
  row.utility_return = s.utility_return;
  row.constraint_violation = s.constraint_violation;
  row.peak_violation_rate = s.peak_violation_rate;
  row.consensus_error = s.consensus_error;
  row.lambda_mean = s.lambda_mean;
  row.wall_seconds = wall;
  row.extra = s.per_type;
  return row;
}

// One agent alone (--private-metrics). env_steps: the learner's counter, which
// then sums only this process's entry (the others are zero without the gather).
io::MetricsRow own_row(const algo::IterationStats& s, const algo::AgentFigures& f, double wall) {
  io::MetricsRow r;
  r.iteration = s.iteration;
  r.env_steps = s.env_steps;
  r.objective_return = f.objective;
  r.utility_return = f.utility;
  r.constraint_violation = f.constraint_violation;
  r.peak_violation_rate = f.alive_steps > 0 ? f.peak_violations / f.alive_steps : 0.0;
  r.consensus_error = std::numeric_limits<double>::quiet_NaN();  // needs the others' parameters
  r.lambda_mean = f.lambda;
  r.wall_seconds = wall;
  return r;
}

}  // namespace

nlohmann::json evaluation_json(const algo::EvaluationResult& r) {
  nlohmann::json j = {{"episodes", r.episodes},
                      {"objective_return", r.objective_return},
                      {"utility_return", r.utility_return},
                      {"constraint_violation", r.constraint_violation},
                      {"peak_violation_rate", r.peak_violation_rate}};
  for (const auto& [name, value] : r.per_type) j[name] = value;
  const auto& se = r.standard_error;
  nlohmann::json e = {{"objective_return", se.objective_return},
                      {"utility_return", se.utility_return},
                      {"constraint_violation", se.constraint_violation},
                      {"peak_violation_rate", se.peak_violation_rate}};
  for (const auto& [name, value] : se.per_type) e[name] = value;
  j["standard_error"] = e;
  return j;
}

namespace {

// First and last 100-iteration means of every column, and the evaluation.
nlohmann::json summary_of(const std::vector<io::MetricsRow>& rows, int iterations_done,
                          const algo::EvaluationResult& eval) {
  auto mean_of = [&](auto field, std::size_t first, std::size_t last) {
    double sum = 0;
    for (std::size_t k = first; k < last; ++k) sum += field(rows[k]);
    return last > first ? sum / static_cast<double>(last - first) : 0.0;
  };
  const std::size_t window = std::min<std::size_t>(100, rows.size());
  nlohmann::json summary;
  summary["iterations"] = iterations_done;
  summary["env_steps"] = rows.back().env_steps;
  summary["wall_seconds"] = rows.back().wall_seconds;
  for (const auto& [name, field] : std::vector<std::pair<std::string, double (*)(const io::MetricsRow&)>>{
           {"objective_return", [](const io::MetricsRow& r) { return r.objective_return; }},
           {"utility_return", [](const io::MetricsRow& r) { return r.utility_return; }},
           {"constraint_violation", [](const io::MetricsRow& r) { return r.constraint_violation; }},
           {"peak_violation_rate", [](const io::MetricsRow& r) { return r.peak_violation_rate; }},
           {"lambda_mean", [](const io::MetricsRow& r) { return r.lambda_mean; }}}) {
    summary["first_window"][name] = mean_of(field, 0, window);
    summary["last_window"][name] = mean_of(field, rows.size() - window, rows.size());
  }
  // Task-specific columns (capture_rate, per-type returns): same order in every row.
  for (std::size_t e = 0; e < rows.front().extra.size(); ++e) {
    const auto field = [e](const io::MetricsRow& r) { return r.extra[e].second; };
    const std::string& name = rows.front().extra[e].first;
    summary["first_window"][name] = mean_of(field, 0, window);
    summary["last_window"][name] = mean_of(field, rows.size() - window, rows.size());
  }
  summary["window_iterations"] = window;
  summary["evaluation"] = evaluation_json(eval);
  const util::BuildInfo& build = util::build_info();
  summary["depaint"] = {{"version", build.version}, {"commit", build.commit}, {"build_type", build.build_type}};
  return summary;
}

int team_size(const io::RunConfig& config) { return env::task_shape(config.task).num_agents; }

// Metrics are rewritten atomically at most this often between checkpoints and the end.
constexpr double kFlushSeconds = 1.0;

}  // namespace

algo::EvaluationResult evaluate(const io::RunConfig& config, const std::vector<std::vector<float>>& thetas,
                                int episodes, std::uint64_t seed) {
  return algo::evaluate_saved_team(config.learner_settings(), thetas, episodes, seed);
}

algo::EvaluationResult evaluate_controller(const io::RunConfig& config, const std::string& name, int episodes,
                                           std::uint64_t seed) {
  if (const std::string refusal = algo::controller_refusal(config.task, name); !refusal.empty())
    throw io::ConfigError("--controller: " + refusal);  // a config error (exit 2), not a failure
  return algo::evaluate_controller(config.task, name, config.problem.horizon, config.problem.peak_penalty,
                                   config.problem.gamma, episodes, seed);
}

void check_team_fits(const io::PolicyFile& policy, const io::RunConfig& config, const std::string& path) {
  const auto bad = [&](const std::string& what) { return io::PolicyError("policy file " + path + ": " + what); };
  const auto list = [](const std::vector<int>& v) {
    std::string s;
    for (int x : v) s += (s.empty() ? "" : ", ") + std::to_string(x);
    return "[" + s + "]";
  };
  std::vector<int> expected;
  int agents = 0;
  try {
    expected = config.learner_spec().member_layer_sizes(config.learner_settings());
    agents = env::task_shape(config.task).num_agents;
  } catch (const std::invalid_argument& e) {
    throw bad(std::string("embedded config: ") + e.what());
  }
  if (policy.num_agents != agents)
    throw bad("num_agents = " + std::to_string(policy.num_agents) + " but its config's task has " +
              std::to_string(agents) + " agents");
  if (policy.layer_sizes != expected)
    throw bad("layer_sizes = " + list(policy.layer_sizes) + " but its config (" + config.algorithm + ", " +
              config.task.name + ") builds " + list(expected));
}

SavedTeam load_saved_team(const std::string& path) {
  SavedTeam t;
  t.policy = io::read_policy_file(path);
  try {
    t.config = io::parse_config(t.policy.config_toml, path + " (embedded config)", {});
  } catch (const io::ConfigError& e) {
    throw io::PolicyError(std::string("policy file ") + path + ": " + e.what());
  }
  check_team_fits(t.policy, t.config, path);
  return t;
}

namespace {

// One training run in this process, top to bottom: set up (out folder, lock,
// config.toml, learner, metrics writers), iteration 0 or the resume, the loop
// with its metrics, checkpoints and stop agreement, then the policy, the final
// evaluation, summary.json and the plot. Members are what the steps share.
class TrainingRun {
 public:
  TrainingRun(const io::RunConfig& config, const TrainOptions& options, const IterationCallback& on_iteration,
              Process& process)
      : config_(config),
        options_(options),
        on_iteration_(on_iteration),
        process_(process),
        spec_(config.learner_spec()),
        out_(options.out_dir),
        own_path_((out_ / ("metrics.rank" + std::to_string(process.rank) + ".csv")).string()) {
    result_.out_dir = options.out_dir;
    result_.writes_team_outputs = process.root;
    result_.config_path = (out_ / "config.toml").string();
    result_.metrics_path = (out_ / "metrics.csv").string();
    result_.policy_path = (out_ / "policy.bin").string();
    result_.summary_path = (out_ / "summary.json").string();
  }

  TrainResult run() {
    SignalScope signals(options_.catch_signals, options_.catch_hangup);  // from the start: set-up may take a while
    set_up();
    try {
      if (options_.resume)
        resume();
      else
        start();
      loop();
      // The last iteration reached is always resumable (to extend the run, or after a stop).
      if (config_.checkpoint_every > 0 && last_checkpoint_ != learner_->iterations_done()) checkpoint();
    } catch (const algo::NonFiniteError& e) {
      // Every process gets here after the same iteration: the learner agrees on a
      // failure before committing (comm::Communicator::min_over_processes).
      result_.status = RunStatus::kNonFinite;
      result_.message = e.what();
    }
    flush();
    // After a non-finite update, the last good state: the failing update was not applied.
    const std::vector<std::vector<float>> thetas = save_policy();
    finish(thetas);
    return result_;
  }

 private:
  void log(const std::string& line) const {
    if (options_.log) options_.log(line);
  }

  // The out folder (root only), config.toml, the learner and the metrics writers.
  void set_up() {
    resolved_ = io::to_toml(config_);
    if (process_.root) {
      io::ensure_writable_dir(options_.out_dir);
      lock_ = std::make_unique<OutDirLock>(out_);
      if (!options_.resume && !options_.force)
        for (const char* name : kRunFiles)
          if (fs::exists(out_ / name))
            throw io::ConfigError("--out " + options_.out_dir + " already holds a run (" + name +
                                  "); give --force to replace it, or --resume " + options_.out_dir + " to continue it");
      remove_stale_temporaries(out_);
      log("# resolved configuration\n" + resolved_);
      // Which build wrote it: a comment, so the file still reads back as the same config.
      io::write_file_atomic(result_.config_path, resolved_ + "# written by " + util::build_line() + "\n");
    }
    learner_ = spec_.make(config_.learner_settings(), process_.comm.get());
    n_ = learner_->num_agents();
    // --force: nothing of the earlier run stays to mix with this one.
    const bool replacing = options_.force && !options_.resume;
    if (replacing && process_.root) remove_previous_team_outputs(options_.out_dir, n_);
    // Team metrics on the root; with private metrics, each process's own figures instead.
    if (options_.private_metrics) {
      fs::create_directories(out_);
      own_ = std::make_unique<io::MetricsWriter>(own_path_);
    } else if (process_.root) {
      team_ = std::make_unique<io::MetricsWriter>(result_.metrics_path);
    }
    start_ = last_flush_ = std::chrono::steady_clock::now();
    fingerprint_ = config_fingerprint(config_);
    if (replacing) remove_previous_agent_outputs(options_.out_dir, learner_->local_agents(), process_.rank);
    remove_failure_record(options_.out_dir, process_.rank);  // this attempt supersedes an earlier one's failure
    for (int agent : learner_->local_agents())
      remove_stale_temporaries(fs::path(checkpoint_path(options_.out_dir, agent, 0)).parent_path());
  }

  void flush() {
    if (team_) team_->flush();
    if (own_) own_->flush();
  }

  double wall() const {
    return wall_offset_ + std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

  void record(const algo::IterationStats& s) {
    const double w = wall();
    if (team_) {
      team_->append(team_row(s, w));
      if (on_iteration_ && !on_iteration_(team_->rows().back())) callback_stop_ = true;
    }
    if (own_) own_->append(own_row(s, learner_->own_figures(0), w));
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last_flush_).count() >= kFlushSeconds) {
      flush();
      last_flush_ = now;
    }
  }

  // Every process takes part (MPI gathers to the root); the root writes. Returns the team's copies.
  std::vector<std::vector<float>> save_policy() {
    io::PolicyFile policy;
    policy.theta = process_.team_policy(*learner_);
    if (!process_.root) return policy.theta;
    policy.num_agents = n_;
    policy.layer_sizes = learner_->member_layer_sizes();
    policy.config_toml = resolved_;
    io::write_policy_file(result_.policy_path, policy);
    return policy.theta;
  }

  // Checkpoints after an iteration; metrics first, so metrics.csv always covers every checkpoint on disk.
  void checkpoint() {
    flush();
    const auto& locals = learner_->local_agents();
    for (std::size_t k = 0; k < locals.size(); ++k)
      save_checkpoint(options_.out_dir, *learner_, static_cast<int>(k), fingerprint_, config_.checkpoint_keep);
    last_checkpoint_ = learner_->iterations_done();
  }

  // After iteration t: its checkpoint when due, and the test-only fault hook.
  void after(int t) {
    if (config_.checkpoint_every > 0 && t % config_.checkpoint_every == 0) checkpoint();
    test_fault_hook(t, process_.rank);
  }

  // Agreed right after an iteration's own messages, so that a rank that hangs
  // between iterations is still named by its neighbours' timeout in the next mix.
  bool stop_agreed() { return process_.any_over_all(g_stop_signal != 0 || callback_stop_); }

  void start() {
    record(learner_->initialise());
    stopping_ = stop_agreed();
    after(0);
  }

  // Every local agent from the newest iteration all agents have a checkpoint of, and the metrics up to it.
  void resume() {
    const auto& locals = learner_->local_agents();
    std::vector<std::vector<int>> have;
    for (int agent : locals) have.push_back(checkpoint_iterations(options_.out_dir, agent));
    const int t0 = common_checkpoint(have, process_.min_over_all);
    if (t0 < 0)
      throw io::ConfigError("--resume " + options_.out_dir + ": no iteration has a checkpoint of every agent");
    for (std::size_t k = 0; k < locals.size(); ++k)
      load_checkpoint(options_.out_dir, *learner_, static_cast<int>(k), t0, fingerprint_);
    process_.continue_at_iteration(t0 + 1);
    last_checkpoint_ = t0;
    for (auto* m : {team_.get(), own_.get()}) {
      if (m == nullptr) continue;
      for (auto& row : metrics_rows_until(m == team_.get() ? result_.metrics_path : own_path_, t0)) m->append(row);
      if (!m->rows().empty()) wall_offset_ = m->rows().back().wall_seconds;
    }
    if (process_.root) fs::remove(result_.summary_path);  // the run is not finished until it finishes again
    result_.resumed_from = t0;
    first_ = t0 + 1;
  }

  void loop() {
    for (int t = first_; t <= config_.problem.iterations; ++t) {
      if (stopping_) {
        result_.status = RunStatus::kStopped;
        result_.message = callback_stop_ ? "stopped by the callback" : "interrupted";
        // Under mpirun a signal is followed by SIGKILL about a second later and
        // output after it may be lost: say so now, before saving (docs/mpi.md).
        if (process_.comm != nullptr && learner_->local_agents().size() != static_cast<std::size_t>(n_) &&
            process_.root && options_.notice)
          options_.notice("# " + result_.message + ": stopping after iteration " +
                          std::to_string(learner_->iterations_done()) + "; writing metrics.csv and policy.bin\n");
        break;
      }
      record(learner_->iterate());
      stopping_ = stop_agreed();
      after(t);
    }
  }

  // The traffic report, the error message, and for a completed run the final
  // decentralized evaluation, summary.json and the plot.
  void finish(const std::vector<std::vector<float>>& thetas) {
    result_.iterations_done = learner_->iterations_done();
    if (process_.traffic_report) {
      const int ran = learner_->iterations_done() - first_ + 1 + (options_.resume ? 0 : 1);
      result_.traffic = process_.traffic_report(*learner_, ran);
    }
    if (result_.status == RunStatus::kNonFinite && process_.root && options_.error)
      options_.error("error: " + result_.message + "\n  saved the last good policy and the metrics in " +
                     options_.out_dir + "\n");
    // mpirun ends the job as soon as one rank exits non-zero: no rank leaves a
    // stopped run before the root has written its files and said why.
    if (result_.status != RunStatus::kCompleted) process_.min_over_all(0);
    if (result_.status != RunStatus::kCompleted || !team_) return;

    // Every agent acts from its own copy.
    const auto eval = evaluate(config_, thetas, config_.eval_episodes, config_.problem.seed + 1000003);
    result_.summary = summary_of(team_->rows(), result_.iterations_done, eval);
    // Said only when not the default, so a default run's summary.json is unchanged.
    if (spec_.action_rule(config_.learner_settings()) == algo::ActionRule::kMostProbable)
      result_.summary["evaluation"]["actions"] = "mode";
    io::write_file_atomic(result_.summary_path, result_.summary.dump(2) + "\n");
    if (options_.plot) {
      const std::string png = (out_ / "curves.png").string();
      try {
        io::PlotOptions plot;
        plot.title =
            spec_.label + ": " + config_.task.name + ", " + std::to_string(n_) + " agents, " + config_.topology;
        plot.smooth = std::max(1, config_.problem.iterations / 100);
        io::plot_runs({options_.out_dir}, png, plot);
        result_.plot_path = png;
      } catch (const std::exception& e) {
        result_.plot_error = e.what();
      }
    }
  }

  const io::RunConfig& config_;
  const TrainOptions& options_;
  const IterationCallback& on_iteration_;
  Process& process_;
  const algo::LearnerSpec& spec_;
  const fs::path out_;
  const std::string own_path_;
  TrainResult result_;
  std::string resolved_;              // config.toml's text (also embedded in policy.bin)
  std::unique_ptr<OutDirLock> lock_;  // root: held for the run's lifetime
  std::unique_ptr<algo::Learner> learner_;
  int n_ = 0;  // agents of the team
  std::unique_ptr<io::MetricsWriter> team_, own_;
  std::chrono::steady_clock::time_point start_, last_flush_;
  double wall_offset_ = 0;  // a resumed run continues the clock of the rows it keeps
  std::uint64_t fingerprint_ = 0;
  int first_ = 1;  // the first iteration of the loop (after 0, or after the resumed one)
  int last_checkpoint_ = -1;
  bool stopping_ = false, callback_stop_ = false;
};

}  // namespace

TrainResult run_training(const io::RunConfig& config, const TrainOptions& options,
                         const IterationCallback& on_iteration, Process& process) {
  return TrainingRun(config, options, on_iteration, process).run();
}

io::RunConfig resume_config(const std::string& out_dir, const std::string& config_path,
                            const std::vector<std::string>& overrides) {
  const fs::path out(out_dir);
  const std::string own_path = (out / "config.toml").string();
  if (!fs::exists(own_path)) throw io::ConfigError("--resume " + out_dir + ": no run here (no config.toml)");
  const std::string own_text = io::read_file(own_path);
  const io::RunConfig own = io::parse_config(own_text, own_path, {});
  io::RunConfig resumed = io::parse_config(own_text, own_path, overrides);
  auto refuse_changes = [&](const io::RunConfig& given, const std::string& what) {
    const auto keys = differing_result_keys(own, given);
    if (keys.empty()) return;
    std::string list;
    for (const auto& k : keys) list += (list.empty() ? "" : ", ") + k;
    throw io::ConfigError("--resume " + out_dir + ": " + what + " changes settings of the run that cannot change on " +
                          "resume: " + list +
                          " (only iterations, threads, backend, checkpoint_every, checkpoint_keep, " +
                          "comm_timeout_seconds, comm_spin_seconds and eval_episodes may)");
  };
  refuse_changes(resumed, "--set");
  io::check_resume_change(own, resumed);  // a linear schedule cannot be extended
  if (!config_path.empty()) refuse_changes(io::load_config(config_path, overrides), "--config " + config_path);
  const fs::path summary = out / "summary.json";
  if (fs::exists(summary)) {
    int done = own.problem.iterations;
    try {
      done = nlohmann::json::parse(io::read_file(summary.string())).at("iterations").get<int>();
    } catch (const std::exception&) {
      // an unreadable summary: fall back on the configured length
    }
    if (resumed.problem.iterations <= done)
      throw io::ConfigError("--resume " + out_dir + ": the run is finished (" + std::to_string(done) +
                            " iterations); give --set iterations=N with N > " + std::to_string(done) + " to extend it");
  }
  return resumed;
}

TrainResult train(const io::RunConfig& config, const TrainOptions& options, const IterationCallback& on_iteration) {
  const algo::LearnerSpec& kind = config.learner_spec();
  if (!kind.runs_under_mpi && config.backend != "in_process")
    throw io::ConfigError("backend: " + kind.label +
                          (kind.needs_communicator ? " does not run under MPI" : " is centralized") +
                          "; it runs with backend = \"in_process\" only");
  if (!kind.checkpoints && (options.resume || config.checkpoint_every > 0))
    throw io::ConfigError("algorithm = \"" + kind.name + "\": checkpoints and --resume are not supported (" +
                          kind.label + " does not checkpoint)");
  if ((options.resume || config.checkpoint_every > 0) && !env::task_shape(config.task).capabilities.checkpoints)
    throw io::ConfigError("env.name = \"" + config.task.name +
                          "\": this task cannot be checkpointed (checkpoint_every = 0, no --resume)");
  if (config.backend == "mpi") return train_mpi(config, options, on_iteration);

  Process process;
  if (kind.needs_communicator) {
    const int n = team_size(config);
    graph::Topology topology;
    try {
      topology = graph::make_topology(config.topology, n);
    } catch (const std::exception& e) {
      throw io::ConfigError(std::string("topology: ") + e.what());
    }
    process.comm = std::make_unique<comm::InProcessCommunicator>(topology.graph, topology.weights,
                                                                 config.problem.threads, link_options(config));
  }
  process.team_policy = [](const algo::Learner& learner) {
    std::vector<std::vector<float>> thetas;
    for (std::size_t k = 0; k < learner.local_agents().size(); ++k)
      thetas.push_back(learner.policy_copy(static_cast<int>(k)));
    return thetas;
  };
  return run_training(config, options, on_iteration, process);
}

}  // namespace depaint::run
