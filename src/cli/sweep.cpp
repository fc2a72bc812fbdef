// depaint sweep FILE / depaint report DIR (docs/experiments.md).
#include "cli/sweep.hpp"

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <thread>

#include <CLI/CLI.hpp>

#include "cli/validators.hpp"

#include "cli/commands.hpp"
#include "exp/report.hpp"
#include "exp/sweep.hpp"
#include "io/atomic_file.hpp"

namespace depaint::cli {

namespace {

namespace fs = std::filesystem;

// A POSIX shell word, quoted only when it needs it (dry-run lines stay readable and pasteable).
std::string shell_word(const std::string& s) {
  const bool plain = !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) ||
           std::string_view("-_./=:+,").find(c) != std::string_view::npos;
  });
  if (plain) return s;
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

int run_sweep(const SweepArgs& args) {
  exp::SweepSpec spec = exp::load_sweep(args.file);
  if (args.seeds > 0) {
    spec.seeds.clear();
    for (int k = 0; k < args.seeds; ++k) spec.seeds.push_back(static_cast<std::uint64_t>(k));
  }
  const int cores = std::max(1u, std::thread::hardware_concurrency());
  const int jobs = args.jobs > 0 ? args.jobs : cores;
  exp::PlanOptions plan;
  plan.out_dir = args.out_dir.empty() ? "runs/" + spec.name : args.out_dir;
  plan.extra_overrides = args.overrides;
  plan.threads_per_run = std::max(1, cores / jobs);  // jobs x threads stays within the cores
  const auto runs = exp::plan_runs(spec, plan);
  const auto todo = std::count_if(runs.begin(), runs.end(), [](const exp::PlannedRun& r) { return !r.complete; });
  std::cerr << "sweep " << spec.name << " (" << args.file << "): " << runs.size() / spec.seeds.size() << " settings x "
            << spec.seeds.size() << " seeds = " << runs.size() << " runs; "
            << runs.size() - static_cast<std::size_t>(todo) << " complete, " << todo << " to run, " << jobs
            << " at a time -> " << plan.out_dir << "\n";

  std::error_code ec;
  std::string exe = fs::read_symlink("/proc/self/exe", ec).string();
  if (ec || exe.empty()) exe = "depaint";
  if (args.dry_run) {
    for (const auto& r : runs) {
      std::cout << (r.complete ? "complete " : "run      ") << shell_word(exe);
      for (const auto& a : exp::train_arguments(r)) std::cout << " " << shell_word(a);
      std::cout << "\n";
    }
    return 0;
  }
  io::ensure_writable_dir(plan.out_dir);
  io::write_file_atomic((fs::path(plan.out_dir) / "sweep.json").string(),
                        exp::manifest_json(spec, runs, args.overrides));
  exp::ExecOptions exec;
  exec.exe = exe;
  exec.jobs = jobs;
  exec.progress = &std::cerr;
  const auto outcome = exp::execute(runs, exec);
  std::cerr << "sweep " << spec.name << ": " << count_of(outcome.succeeded, "run") << " finished now, "
            << runs.size() - static_cast<std::size_t>(todo) << " already complete, " << outcome.failed.size()
            << " failed" << (outcome.interrupted ? ", interrupted" : "") << "\n";
  if (!outcome.failed.empty()) {
    std::cerr << "error: failed runs:\n";
    for (const auto& f : outcome.failed) std::cerr << "  " << f << "\n";
    return kExitRuntime;
  }
  if (outcome.interrupted) return kExitInterrupted;
  return 0;
}

int run_report(const SweepArgs& args) {
  exp::ReportOptions options;
  options.out_dir = args.report_out;
  options.smooth = args.smooth;
  options.figures = !args.no_figures;
  options.controllers = !args.no_controllers;
  options.controller_episodes = args.controller_episodes;
  const auto result = exp::write_report(args.report_dir, options);
  std::cout << result.markdown_path << "\n" << result.json_path << "\n";
  for (const auto& f : result.figures) std::cout << f << "\n";
  if (!result.missing.empty())
    std::cerr << "warning: " << count_of(static_cast<long long>(result.missing.size()), "planned run")
              << (result.missing.size() == 1 ? " has" : " have") << " no summary.json (listed in "
              << result.markdown_path << ")\n";
  return 0;
}

}  // namespace

void add_sweep_commands(CLI::App& app, SweepArgs& args) {
  args.sweep_cmd =
      app.add_subcommand("sweep", "run an experiment grid (docs/experiments.md) in parallel child processes");
  args.sweep_cmd->add_option("file", args.file, "sweep file (e.g. configs/exp1.toml)")
      ->required()
      ->check(CLI::ExistingFile);
  args.sweep_cmd->add_option("--out", args.out_dir, "output folder (default: runs/<sweep name>)");
  args.sweep_cmd->add_option("--jobs", args.jobs, "runs at a time (default: number of cores)")
      ->check(cli::positive_count());
  args.sweep_cmd->add_option("--seeds", args.seeds, "use seeds 0..N-1 instead of the file's")
      ->check(cli::positive_count());
  args.sweep_cmd->add_option("--set", args.overrides, "override a config key in every run: key=value (repeatable)");
  args.sweep_cmd->add_flag("--dry-run", args.dry_run, "list the runs and their commands; run nothing");

  args.report_cmd = app.add_subcommand("report", "figures and a Markdown table from a sweep's run folders");
  args.report_cmd->add_option("dir", args.report_dir, "a sweep's --out folder, or a folder of them")->required();
  args.report_cmd->add_option("--out", args.report_out, "output folder (default: DIR/report)");
  args.report_cmd->add_option("--smooth", args.smooth, "moving-average window of the curves (default: iterations/100)")
      ->check(cli::positive_count());
  args.report_cmd->add_flag("--no-figures", args.no_figures, "tables only (no gnuplot)");
  args.report_cmd->add_flag("--no-controllers", args.no_controllers,
                            "leave out the reference teams (random and the task's controllers)");
  args.report_cmd
      ->add_option("--controller-episodes", args.controller_episodes, "episodes of each reference team's evaluation")
      ->capture_default_str()
      ->check(cli::positive_count());
}

bool sweep_command_selected(const SweepArgs& args) {
  return (args.sweep_cmd && args.sweep_cmd->parsed()) || (args.report_cmd && args.report_cmd->parsed());
}

int run_sweep_command(const SweepArgs& args) {
  if (args.sweep_cmd && args.sweep_cmd->parsed()) return run_sweep(args);
  return run_report(args);
}

}  // namespace depaint::cli
