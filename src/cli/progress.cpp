#include "cli/progress.hpp"

#include <unistd.h>

#include <cstdio>

namespace depaint::cli {

ProgressBar::ProgressBar(int total, bool enabled) : total_(total), enabled_(enabled), tty_(isatty(STDERR_FILENO) != 0) {
  start_ = last_print_ = std::chrono::steady_clock::now();
}

bool ProgressBar::update(const io::MetricsRow& s, bool force) {
  const auto now = std::chrono::steady_clock::now();
  const double since_print = std::chrono::duration<double>(now - last_print_).count();
  // A terminal gets ~5 redraws a second; a log file a line every 5 seconds.
  const double interval = tty_ ? 0.2 : 5.0;
  if (!force && since_print < interval && s.iteration != total_) return false;
  last_print_ = now;
  last_iteration_ = s.iteration;
  if (!enabled_) return true;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double rate = elapsed > 0 ? s.iteration / elapsed : 0.0;
  const double eta = rate > 0 ? (total_ - s.iteration) / rate : 0.0;
  constexpr int kWidth = 24;
  const int filled = total_ > 0 ? kWidth * s.iteration / total_ : kWidth;
  char bar[kWidth + 1];
  for (int i = 0; i < kWidth; ++i) bar[i] = i < filled ? '#' : '.';
  bar[kWidth] = '\0';
  std::fprintf(stderr,
               "%s[%s] it %d/%d  obj %.2f  util %.2f  viol %.3f  peak %.3f  lambda %.3f  "
               "%.1f it/s  eta %.0fs%s",
               tty_ ? "\r" : "", bar, s.iteration, total_, s.objective_return, s.utility_return, s.constraint_violation,
               s.peak_violation_rate, s.lambda_mean, rate, eta, tty_ ? "\033[K" : "\n");
  std::fflush(stderr);
  return true;
}

void ProgressBar::finish() {
  if (enabled_ && tty_) std::fprintf(stderr, "\n");
}

}  // namespace depaint::cli
