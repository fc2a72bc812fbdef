// Progress on stderr: a redrawn bar on a terminal, a line every few seconds otherwise.
#pragma once

#include <chrono>
#include <string>

#include "io/metrics.hpp"

namespace depaint::cli {

class ProgressBar {
 public:
  explicit ProgressBar(int total_iterations, bool enabled);
  // True when it printed (callers flush files at the same moments, so whatever
  // the screen reported is already on disk).
  bool update(const io::MetricsRow& row, bool force = false);
  void finish();

 private:
  int total_;
  bool enabled_, tty_;
  std::chrono::steady_clock::time_point start_, last_print_;
  int last_iteration_ = 0;
};

}  // namespace depaint::cli
