// Learning curves of one or more result folders into one picture via gnuplot
// (PNG, PDF or SVG, from the output's extension).
#pragma once

#include <string>
#include <vector>

namespace depaint::io {

struct PlotOptions {
  std::string title;
  int width = 1500, height = 900;
  int smooth = 1;  // moving-average window in iterations (1 = raw)
};

// Panels: objective_return, utility_return, constraint_violation,
// peak_violation_rate, consensus_error, lambda_mean (+ predator_return,
// prey_return, capture_rate when present), x = env_steps. Each argument is DIR or LABEL=DIR;
// folders sharing a label (unlabelled folders share one, shown as "N runs")
// form one curve: the mean across them and a shaded band of +- one standard
// deviation, clamped to the metric's range. Throws naming the folder on bad
// input (missing metrics.csv, missing column), the extension on an unknown
// format (.png, .pdf, .svg). All user text reaches gnuplot through gp_quote.
void plot_runs(const std::vector<std::string>& run_dirs, const std::string& out_png, const PlotOptions& options);

// What plot_runs hands gnuplot: the data (one block per curve: x, then mean,
// band low, band high per panel) and the script, which reads `data_path` and
// writes `tmp_out`. Exposed for tests.
struct PlotScript {
  std::string data, gnuplot;
};
PlotScript plot_script(const std::vector<std::string>& run_dirs, const std::string& out_png, const PlotOptions& options,
                       const std::string& data_path, const std::string& tmp_out);

// Largest-first "nice" tick spacing (1, 2 or 5 x 10^k) that puts at most
// `max_ticks` intervals on [0, span]: keeps axis labels such as 800.0k from
// running into each other in narrow panels. span <= 0 gives 1.
double nice_tick_step(double span, int max_ticks);

}  // namespace depaint::io
