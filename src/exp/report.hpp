// depaint report: figures (gnuplot PNG) and a Markdown table from the run
// folders of one or more sweeps (DIR/sweep.json, written by depaint sweep).
// Definitions of every number: docs/experiments.md.
#pragma once

#include <limits>
#include <map>
#include <string>
#include <vector>

namespace depaint::exp {

inline constexpr int kFinalWindow = 100;     // "final" = mean of a run's last 100 iterations
inline constexpr int kSpeedSmoothing = 20;   // trailing window of the smoothed objective for "to 90%"

// Quantile of Student's t distribution with `df` >= 1 degrees of freedom, p in (0, 1).
double student_t_quantile(double p, int df);

// Mean and half-width of the two-sided 95% t-interval over the values (NaN half-width for one value).
struct Interval {
  double mean = std::numeric_limits<double>::quiet_NaN();
  double half_width = std::numeric_limits<double>::quiet_NaN();
  int n = 0;
};
Interval t_interval(const std::vector<double>& values);

// The per-run numbers of the report table, from its metrics.csv columns.
struct RunNumbers {
  double objective_return = 0, utility_return = 0, constraint_violation = 0, peak_violation_rate = 0;
  double env_steps = 0;  // at the last row
  double wall_seconds = std::numeric_limits<double>::quiet_NaN();  // at the last row (NaN if not logged)
  // First row whose smoothed objective reaches start + 0.9 * (final - start), start and final
  // the means of the first and last w = clamp(N/10, 1, 100) rows; NaN if never.
  double iterations_to_90 = std::numeric_limits<double>::quiet_NaN();
  double env_steps_to_90 = std::numeric_limits<double>::quiet_NaN();
  // Final values of the task columns the run logs (predator_return, capture_rate), by column.
  std::map<std::string, double> task_columns;
};
RunNumbers run_numbers(const std::map<std::string, std::vector<double>>& columns);

struct ReportOptions {
  std::string out_dir;   // default (empty): DIR/report
  int smooth = 0;        // moving-average window of the figures' curves; 0: iterations / 100
  bool figures = true;   // false: tables only (no gnuplot)
  // Reference teams (issue 13): per sweep and task, "random" and the task's scripted
  // controllers evaluated on `controller_episodes` episodes (seed `controller_seed`,
  // depaint eval's default), beside the runs' own final evaluations (summary.json).
  bool controllers = true;
  int controller_episodes = 1000;
  unsigned long long controller_seed = 12345;
};

struct ReportResult {
  std::string markdown_path, json_path;
  std::vector<std::string> figures;
  std::vector<std::string> missing;  // planned runs without summary.json
};

// DIR is a sweep folder (holds sweep.json) or a folder of sweep folders (one table each).
ReportResult write_report(const std::string& dir, const ReportOptions& options);

}  // namespace depaint::exp
