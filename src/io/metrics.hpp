// Per-iteration metrics, kept in memory and rewritten atomically as CSV, so an
// interrupted run always leaves a complete metrics.csv of what was reported.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace depaint::io {

struct MetricsRow {
  int iteration = 0;
  long long env_steps = 0;
  double objective_return = 0, utility_return = 0, constraint_violation = 0;
  double peak_violation_rate = 0, consensus_error = 0, lambda_mean = 0;
  double wall_seconds = 0;
  // Task-specific extra columns (e.g. predator_return, prey_return), in a fixed order per run.
  std::vector<std::pair<std::string, double>> extra;
};

class MetricsWriter {
 public:
  explicit MetricsWriter(std::string path);
  void append(const MetricsRow& row);  // keeps the row; does not write
  void flush();                        // atomic rewrite of the whole file
  const std::vector<MetricsRow>& rows() const { return rows_; }

 private:
  std::string path_;
  std::vector<MetricsRow> rows_;
  std::string text_;  // CSV built incrementally
};

// Read a metrics.csv back: column name -> values. Throws naming the file on malformed input.
std::map<std::string, std::vector<double>> read_metrics_csv(const std::string& path);

// Canonical number formatting of the CSV (shortest round-trip, "%.17g"-exact).
std::string format_double(double v);

}  // namespace depaint::io
