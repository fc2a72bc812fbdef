#include "io/plot.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <stdexcept>

#include "io/atomic_file.hpp"
#include "io/gnuplot.hpp"
#include "io/metrics.hpp"
#include "io/safe_files.hpp"

namespace depaint::io {

namespace {

namespace fs = std::filesystem;

constexpr double kInf = std::numeric_limits<double>::infinity();
// Each panel: its column, title, y-axis label and the metric's natural range
// (the +- one standard deviation band is clamped to it).
struct Panel {
  const char* column;
  const char* title;
  const char* ylabel;
  double lo = -kInf, hi = kInf;
};
constexpr Panel kPanels[] = {
    {"objective_return", "objective return (sum over agents)", "return", -kInf, kInf},
    {"utility_return", "utility return (sum over agents)", "utility return", -kInf, kInf},
    {"constraint_violation", "average-constraint violation", "violation (>= 0)", 0, kInf},
    {"peak_violation_rate", "peak violation rate", "fraction of agent-steps", 0, 1},
    {"consensus_error", "consensus error", "mean pairwise distance", 0, kInf},
    {"lambda_mean", "mean lambda", "multiplier (>= 0)", 0, kInf},
};
constexpr Panel kOptionalPanels[] = {
    {"predator_return", "predator return", "return", -kInf, kInf},
    {"prey_return", "prey return", "return", -kInf, kInf},
    {"capture_rate", "captures per episode", "captures", 0, kInf},
};
// Fixed colours so a label keeps its colour whatever the panel.
constexpr const char* kColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd",
                                    "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};

using Columns = std::map<std::string, std::vector<double>>;

struct Run {
  std::string dir;
  Columns columns;
};
struct Group {
  std::string label;
  std::vector<Run> runs;
};

std::string number(double v) { return std::isfinite(v) ? format_double(v) : "NaN"; }

// Trailing moving average (the first points average what exists so far).
std::vector<double> smooth(const std::vector<double>& v, int window) {
  if (window <= 1) return v;
  std::vector<double> out(v.size());
  for (std::size_t k = 0; k < v.size(); ++k) {
    const std::size_t first = k + 1 >= static_cast<std::size_t>(window) ? k + 1 - window : 0;
    double sum = 0;
    for (std::size_t j = first; j <= k; ++j) sum += v[j];
    out[k] = sum / static_cast<double>(k - first + 1);
  }
  return out;
}

// Removes the scratch folder however plot_runs leaves.
struct TempDir {
  std::string path;
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "depaint-plot-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr)
      throw std::runtime_error("plot: cannot create a temporary folder in " + fs::temp_directory_path().string() +
                               ": " + std::strerror(errno));
    path = pattern;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

}  // namespace

PlotScript plot_script(const std::vector<std::string>& run_dirs, const std::string& out_png, const PlotOptions& options,
                       const std::string& data_path, const std::string& tmp_out) {
  if (run_dirs.empty()) throw std::runtime_error("plot: no result folders given");
  if (options.width < 1 || options.height < 1) throw std::runtime_error("plot: width and height must be >= 1");
  if (options.smooth < 1) throw std::runtime_error("plot: smoothing window must be >= 1");
  if (out_png.empty()) throw std::runtime_error("plot: empty output path");
  plot_extension(out_png);  // .png, .pdf or .svg, before any work

  // Group the folders by label, in order of first appearance.
  std::vector<Group> groups;
  for (const std::string& arg : run_dirs) {
    std::string label, dir = arg;  // no label: the legend counts the runs
    // LABEL=DIR, where either side may itself contain '=': prefer the split that
    // names an existing folder, so neither "a=b/run" nor "lr=1e-3=run" is misread.
    std::error_code ec;  // a name too long for the file system is a folder that does not exist, not a crash
    if (!fs::is_directory(arg, ec)) {
      std::size_t split = arg.find('=');
      for (std::size_t eq = split; eq != std::string::npos; eq = arg.find('=', eq + 1))
        if (eq > 0 && fs::is_directory(arg.substr(eq + 1), ec)) {
          split = eq;
          break;
        }
      if (split != std::string::npos && split > 0) {
        label = arg.substr(0, split);
        dir = arg.substr(split + 1);
      }
    }
    if (!fs::is_directory(dir, ec)) throw FileError("plot: " + one_line(dir) + ": no such folder");
    const std::string csv = (fs::path(dir) / "metrics.csv").string();
    if (!fs::exists(csv, ec)) throw FileError("plot: " + one_line(dir) + ": no metrics.csv");
    Run run{dir, read_metrics_csv(csv)};
    for (const char* col : {"iteration", "env_steps"})
      if (!run.columns.count(col)) throw std::runtime_error("plot: " + csv + ": column " + col + " missing");
    for (const auto& p : kPanels)
      if (!run.columns.count(p.column)) throw std::runtime_error("plot: " + csv + ": column " + p.column + " missing");
    if (run.columns.at("iteration").empty()) throw std::runtime_error("plot: " + csv + ": no rows");
    auto g = std::find_if(groups.begin(), groups.end(), [&](const Group& x) { return x.label == label; });
    if (g == groups.end()) {
      groups.push_back({label, {}});
      g = groups.end() - 1;
    }
    g->runs.push_back(std::move(run));
  }

  std::vector<Panel> panels(std::begin(kPanels), std::end(kPanels));
  for (const auto& p : kOptionalPanels) {
    bool everywhere = true;
    for (const auto& g : groups)
      for (const auto& r : g.runs) everywhere = everywhere && r.columns.count(p.column) > 0;
    if (everywhere) panels.push_back(p);
  }

  // Data: one block per group (gnuplot `index`), columns x then (mean, mean-std, mean+std) per panel.
  std::string data;
  double x_max = 0;
  std::vector<double> y_min(panels.size(), kInf), y_max(panels.size(), -kInf);  // of the mean curves
  for (std::size_t gi = 0; gi < groups.size(); ++gi) {
    const auto& runs = groups[gi].runs;
    // Rows are compared by iteration; only the prefix every run shares is averaged.
    std::size_t len = runs[0].columns.at("iteration").size();
    for (const auto& r : runs) len = std::min(len, r.columns.at("iteration").size());
    const auto& ref_iter = runs[0].columns.at("iteration");
    for (const auto& r : runs) {
      const auto& it = r.columns.at("iteration");
      std::size_t k = 0;
      while (k < len && it[k] == ref_iter[k]) ++k;
      len = k;
    }
    if (len == 0)
      throw std::runtime_error("plot: the runs labelled \"" +
                               (groups[gi].label.empty() ? std::string("(none)") : groups[gi].label) +
                               "\" share no iteration (first: " + runs[0].dir + ")");

    std::vector<std::vector<std::vector<double>>> series(panels.size());  // [panel][run][row]
    for (std::size_t p = 0; p < panels.size(); ++p)
      for (const auto& r : runs) {
        const auto& col = r.columns.at(panels[p].column);
        series[p].push_back(
            smooth(std::vector<double>(col.begin(), col.begin() + static_cast<std::ptrdiff_t>(len)), options.smooth));
      }
    if (gi > 0) data += "\n\n";
    data += "# group " + (groups[gi].label.empty() ? std::string("(unlabelled)") : one_line(groups[gi].label)) + ": " +
            std::to_string(runs.size()) + " run(s)\n";
    const double m = static_cast<double>(runs.size());
    for (std::size_t k = 0; k < len; ++k) {
      double x = 0;
      for (const auto& r : runs) x += r.columns.at("env_steps")[k];
      x_max = std::max(x_max, x / m);
      std::string line = number(x / m);
      for (std::size_t p = 0; p < panels.size(); ++p) {
        double mean = 0;
        for (const auto& s : series[p]) mean += s[k];
        mean /= m;
        double var = 0;
        for (const auto& s : series[p]) var += (s[k] - mean) * (s[k] - mean);
        const double sd = runs.size() > 1 ? std::sqrt(var / (m - 1)) : 0.0;  // sample std
        // The band stays inside the metric's range (a rate in [0, 1], a violation >= 0).
        const double lo = std::clamp(mean - sd, panels[p].lo, panels[p].hi);
        const double hi = std::clamp(mean + sd, panels[p].lo, panels[p].hi);
        for (double v : {mean, lo, hi}) (line += ' ') += number(v);
        if (std::isfinite(mean)) {
          y_min[p] = std::min(y_min[p], mean);
          y_max[p] = std::max(y_max[p], mean);
        }
      }
      data += line + "\n";
    }
  }

  const std::size_t cols = panels.size() <= 6 ? 3 : 4;
  const std::size_t rows = (panels.size() + cols - 1) / cols;
  std::string gp = gnuplot_terminal(out_png, options.width, options.height);
  gp += "set output " + gp_quote(tmp_out) + "\n";
  gp += "set datafile missing 'NaN'\n";
  gp += "set grid\nset key top left box opaque\nset format x '%.1s%c'\n";
  // The x axis ends where the data does (not at gnuplot's next round tick).
  gp += "set xrange [0:" + number(x_max > 0 ? x_max : 1) + "]\n";
  gp += "set xtics 0, " + number(nice_tick_step(x_max, cols == 4 ? 5 : 6)) + "\n";
  gp += "set multiplot layout " + std::to_string(rows) + "," + std::to_string(cols);
  if (!options.title.empty()) gp += " title " + gp_quote(options.title);
  gp += "\n";
  for (std::size_t p = 0; p < panels.size(); ++p) {
    gp += "set title " + gp_quote(panels[p].title) + "\n";
    gp += "set xlabel 'environment steps'\n";
    gp += "set ylabel " + gp_quote(panels[p].ylabel) + "\n";
    // A flat panel says so: a constant line alone reads like a drawing fault.
    const bool constant = y_min[p] <= y_max[p] && y_max[p] - y_min[p] <= 1e-12 * std::max(1.0, std::fabs(y_max[p]));
    if (!(y_min[p] <= y_max[p])) {  // no finite value at all: an empty panel that says so, not gnuplot's error
      gp += "set label 1 'no finite values' at graph 0.5, graph 0.5 center font ',12'\nset yrange [0:1]\n";
      gp += "unset key\nplot 2 notitle\nunset label 1\nset autoscale y\n";
      if (p == 0) gp += "unset key\n";
      continue;
    }
    if (constant) {
      char value[32];
      std::snprintf(value, sizeof value, "%g", y_max[p] == 0 ? 0.0 : y_max[p]);
      gp +=
          "set label 1 " + gp_quote(std::string("constant ") + value) + " at graph 0.5, graph 0.6 center font ',12'\n";
      const double span = std::max(1.0, std::fabs(y_max[p]) * 0.1);  // inside the metric's range
      gp += "set yrange [" + number(std::max(panels[p].lo, y_max[p] - span)) + ":" +
            number(std::min(panels[p].hi, y_max[p] + span)) + "]\n";
    }
    std::string plot;
    for (std::size_t gi = 0; gi < groups.size(); ++gi) {
      const std::string colour = gp_quote(kColours[gi % std::size(kColours)]);
      const std::string base = gp_quote(data_path) + " index " + std::to_string(gi) + " using 1:";
      const std::size_t mean_col = 2 + 3 * p;
      const std::size_t n = groups[gi].runs.size();
      if (!plot.empty()) plot += ", ";
      if (n > 1)
        plot += base + std::to_string(mean_col + 1) + ":" + std::to_string(mean_col + 2) +
                " with filledcurves fs transparent solid 0.2 noborder lc rgb " + colour + " notitle, ";
      const std::string count = n == 1 ? "1 run" : std::to_string(n) + " runs";
      const std::string title = groups[gi].label.empty() ? count
                                : n == 1                 ? groups[gi].label
                                                         : groups[gi].label + " (" + count + ")";
      // The legend appears once, in the first panel: the colours are the same in all.
      plot += base + std::to_string(mean_col) + " with lines lw 2 lc rgb " + colour +
              (p == 0 ? " title " + gp_quote(title) : std::string(" notitle"));
    }
    gp += "plot " + plot + "\n";
    if (p == 0) gp += "unset key\n";
    if (constant) gp += "unset label 1\nset autoscale y\n";
  }
  gp += "unset multiplot\nset output\n";
  return {data, gp};
}

void plot_runs(const std::vector<std::string>& run_dirs, const std::string& out_png, const PlotOptions& options) {
  if (out_png.empty()) throw std::runtime_error("plot: empty output path");
  const std::string ext = plot_extension(out_png);
  TempDir tmp;
  const std::string data_path = tmp.path + "/curves.dat";
  const std::string script_path = tmp.path + "/curves.gp";
  const std::string err_path = tmp.path + "/gnuplot.stderr";
  // gnuplot writes next to the target so the final rename stays on one file system.
  const std::string tmp_out = out_png + ".tmp." + std::to_string(::getpid()) + ext;
  remove_dead_writers_tmp_files(out_png);  // a killed plot's tmp picture
  const PlotScript script = plot_script(run_dirs, out_png, options, data_path, tmp_out);
  try {  // can --out be written? A clear error now, not gnuplot's script later
    ::close(create_tmp_file(tmp_out));
  } catch (const FileError& e) {
    throw FileError("plot: cannot write " + one_line(out_png) + " (" + e.what() + ")");
  }
  write_file_atomic(data_path, script.data);
  write_file_atomic(script_path, script.gnuplot);

  std::error_code ec;
  try {
    run_gnuplot(script_path, err_path);
  } catch (const std::exception& e) {
    fs::remove(tmp_out, ec);
    const std::string what = e.what();
    if (what.rfind("gnuplot not found", 0) == 0) throw;
    throw std::runtime_error("plot: writing " + out_png + ": " + what);
  }
  if (!fs::exists(tmp_out, ec) || fs::file_size(tmp_out, ec) == 0) {
    fs::remove(tmp_out, ec);
    throw std::runtime_error("plot: gnuplot wrote nothing to " + out_png);
  }
  if (std::rename(tmp_out.c_str(), out_png.c_str()) != 0) {
    const int err = errno;
    fs::remove(tmp_out, ec);
    throw std::runtime_error("plot: cannot rename " + tmp_out + " to " + out_png + ": " + std::strerror(err));
  }
}

double nice_tick_step(double span, int max_ticks) {
  if (!(span > 0) || max_ticks < 1) return 1.0;
  const double raw = span / max_ticks;
  double decade = std::pow(10.0, std::floor(std::log10(raw)));
  for (;; decade *= 10)
    for (const double f : {1.0, 2.0, 5.0})
      if (f * decade >= raw) return f * decade;
}

}  // namespace depaint::io
