// depaint train: parse, hand the run to the library trainer (run/trainer.hpp),
// and print what it did: the resolved config, a progress bar, the results.
#include <iostream>
#include <string>

#include "cli/commands.hpp"
#include "cli/progress.hpp"
#include "io/config.hpp"
#include "run/process.hpp"
#include "run/trainer.hpp"

namespace depaint::cli {

namespace {

void print_results(const run::TrainResult& r) {
  const auto& s = r.summary;
  const auto first = [&](const std::string& k) { return s["first_window"][k].get<double>(); };
  const auto last = [&](const std::string& k) { return s["last_window"][k].get<double>(); };
  const auto window = s["window_iterations"].get<std::size_t>();
  std::cout << "# results (" << r.out_dir << ")\n"
            << "iterations            " << r.iterations_done << "\n"
            << "env_steps             " << s["env_steps"].get<long long>() << "\n"
            << "wall_seconds          " << s["wall_seconds"].get<double>() << "\n"
            << "objective_return      first " << window << " it: " << first("objective_return") << "   last " << window
            << " it: " << last("objective_return") << "\n"
            << "constraint_violation  first: " << first("constraint_violation")
            << "   last: " << last("constraint_violation") << "\n"
            << "peak_violation_rate   first: " << first("peak_violation_rate")
            << "   last: " << last("peak_violation_rate") << "\n";
  static const std::vector<std::string> kCommon = {"objective_return", "utility_return", "constraint_violation",
                                                   "peak_violation_rate", "lambda_mean"};
  for (const auto& [name, value] : s["first_window"].items()) {
    if (std::find(kCommon.begin(), kCommon.end(), name) != kCommon.end()) continue;
    std::cout << name << std::string(name.size() < 22 ? 22 - name.size() : 1, ' ') << "first: " << first(name)
              << "   last: " << last(name) << "\n";
  }
  const auto& e = s["evaluation"];
  const std::string mode = e.contains("actions") ? ", " + e["actions"].get<std::string>() + " actions" : "";
  std::cout << "evaluation (" << count_of(e["episodes"].get<int>(), "episode")
            << ", each agent acting from its own copy" << mode << "): objective " << e["objective_return"].get<double>()
            << ", utility " << e["utility_return"].get<double>() << ", violation "
            << e["constraint_violation"].get<double>() << ", peak rate " << e["peak_violation_rate"].get<double>();
  for (const auto& [name, value] : e.items()) {
    if (name == "episodes" || name == "standard_error" || name == "actions" ||
        std::find(kCommon.begin(), kCommon.end(), name) != kCommon.end())
      continue;
    std::cout << ", " << name << " " << value.get<double>();
  }
  std::cout << "\n";
  if (!r.plot_path.empty()) std::cout << "plot                  " << r.plot_path << "\n";
}

}  // namespace

int run_train(const TrainArgs& args) {
  const bool resume = !args.resume_dir.empty();
  // A resumed run takes its settings from its own config.toml.
  const io::RunConfig config = resume ? run::resume_config(args.resume_dir, args.config_path, args.overrides)
                                      : io::load_config(args.config_path, args.overrides);
  run::TrainOptions options;
  options.out_dir = args.out_dir;
  options.resume = resume;
  options.force = args.force;
  options.plot = args.plot;
  options.private_metrics = args.private_metrics;
  options.audit_dir = args.audit_dir;
  // --quiet: nothing but errors and the final results.
  if (!args.quiet) options.log = [](const std::string& line) { std::cout << line << std::flush; };
  options.notice = [](const std::string& line) { std::cout << line << std::flush; };
  options.error = [](const std::string& text) { std::cerr << text << std::flush; };
  // The bar shows team figures, so only a process that has them draws it.
  ProgressBar progress(config.problem.iterations, !args.quiet);
  run::TrainResult result;
  try {
    result = run::train(config, options, [&](const io::MetricsRow& row) {
      progress.update(row);
      return true;
    });
  } catch (const run::ReportedError&) {
    return kExitBadInput;  // rank 0 said why
  }
  progress.finish();
  if (result.resumed_from >= 0 && result.writes_team_outputs)
    std::cout << "# resumed from the checkpoints of iteration " << result.resumed_from << "\n";
  std::cout << result.traffic << std::flush;
  switch (result.status) {
    case run::RunStatus::kNonFinite: return kExitNonFinite;  // said by options.error (on MPI by rank 0 alone)
    case run::RunStatus::kStopped:
      if (result.writes_team_outputs)
        std::cerr << "interrupted after iteration " << result.iterations_done << "; metrics and policy saved in "
                  << args.out_dir << "\n";
      return kExitInterrupted;
    case run::RunStatus::kCompleted: break;
  }
  if (result.summary.is_null()) return 0;  // not the writing process, or private metrics (no team summary)
  print_results(result);
  if (!result.plot_error.empty()) {
    std::cerr << "warning: no plot: " << result.plot_error << "\n";
    return kExitRuntime;
  }
  return 0;
}

}  // namespace depaint::cli
