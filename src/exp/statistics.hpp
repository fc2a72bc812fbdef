// The numbers of `depaint report`, computed from metrics.csv columns: the
// per-run figures of the table and the 95% t-intervals over seeds.
// Definitions of every number: docs/experiments.md. Writing the tables and
// figures is report.cpp's job.
#pragma once

#include <cstddef>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace depaint::exp {

inline constexpr int kFinalWindow = 100;    // "final" = mean of a run's last 100 iterations
inline constexpr int kSpeedSmoothing = 20;  // trailing window of the smoothed objective for "to 90%"

// A run's metrics.csv by column name.
using Columns = std::map<std::string, std::vector<double>>;

// A metrics column and its figure title.
struct Metric {
  const char* column;
  const char* title;
};
// Task columns a run may log besides the team figures (predator-prey); the
// report shows them for the runs that log them.
inline constexpr Metric kOptionalMetrics[] = {
    {"predator_return", "predator return"},
    {"capture_rate", "captures per episode"},
};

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
  double env_steps = 0;                                            // at the last row
  double wall_seconds = std::numeric_limits<double>::quiet_NaN();  // at the last row (NaN if not logged)
  // First row whose smoothed objective reaches start + 0.9 * (final - start), start and final
  // the means of the first and last w = clamp(N/10, 1, 100) rows; NaN if never.
  double iterations_to_90 = std::numeric_limits<double>::quiet_NaN();
  double env_steps_to_90 = std::numeric_limits<double>::quiet_NaN();
  // Final values of the task columns the run logs (kOptionalMetrics), by column.
  std::map<std::string, double> task_columns;
};
RunNumbers run_numbers(const Columns& columns);

// Mean of v[first, last); NaN for an empty range.
double mean_of(const std::vector<double>& v, std::size_t first, std::size_t last);
// Trailing moving average; the first points average what exists so far.
std::vector<double> trailing_average(const std::vector<double>& v, std::size_t window);
// Column `name` of `c`; a missing or empty column throws naming `where`.
const std::vector<double>& metrics_column(const Columns& c, const std::string& name, const std::string& where);

}  // namespace depaint::exp
