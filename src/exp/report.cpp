#include "exp/report.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "algo/controllers.hpp"
#include "io/atomic_file.hpp"
#include "io/config.hpp"
#include "io/gnuplot.hpp"
#include "io/metrics.hpp"

namespace depaint::exp {

namespace {

namespace fs = std::filesystem;
using io::gp_quote;
using io::run_gnuplot;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The JSON form of one table cell: mean, half-width (null where undefined) and n.
nlohmann::json interval_json(const Interval& i) {
  auto finite_or_null = [](double d) { return std::isfinite(d) ? nlohmann::json(d) : nlohmann::json(nullptr); };
  return {{"mean", finite_or_null(i.mean)}, {"half_width", finite_or_null(i.half_width)}, {"n", i.n}};
}

std::string num(double v) { return std::isfinite(v) ? io::format_double(v) : "NaN"; }

// "mean ± half" with 4 significant digits; "n/a" where undefined.
std::string cell(const Interval& i) {
  if (i.n == 0 || !std::isfinite(i.mean)) return "n/a";
  char buf[64];
  if (std::isfinite(i.half_width))
    std::snprintf(buf, sizeof buf, "%.4g ± %.2g", i.mean, i.half_width);
  else
    std::snprintf(buf, sizeof buf, "%.4g", i.mean);
  return buf;
}

constexpr Metric kFigureMetrics[] = {
    {"objective_return", "objective return (sum over agents)"},
    {"utility_return", "utility return (sum over agents)"},
    {"constraint_violation", "average-constraint violation"},
    {"peak_violation_rate", "peak violation rate"},
};
constexpr const char* kColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd",
                                    "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};

struct LoadedRun {
  std::uint64_t seed;
  std::string dir;
  Columns columns;
  RunNumbers numbers;
};

// The reference table of one task: the final evaluations (summary.json) of each
// grid point's runs on that task, and the reference teams on the same task.
using ReferenceLines = std::vector<std::pair<std::string, algo::EvaluationResult>>;
void reference_section(const std::vector<std::pair<std::string, std::vector<std::string>>>& points,
                       const ReportOptions& options, std::string& md, nlohmann::json& js, ReferenceLines& lines);
struct Row {  // one grid point
  std::string label, panel, curve;
  std::vector<std::pair<std::string, std::string>> coords;
  std::vector<LoadedRun> runs;
  int planned = 0;
};
struct Sweep {
  std::string name, title, dir;
  std::vector<std::string> axes;
  bool common_budget = false;
  std::string scale_axis;  // empty: no figure against an axis
  std::vector<Row> rows;
  // The task's scripted controllers' evaluations, drawn as dashed lines in the
  // figures (only when every run of the sweep is on one task; filled by the table).
  ReferenceLines references;
};

std::string join(const std::vector<std::string>& parts, const std::string& sep) {
  std::string out;
  for (const auto& p : parts) out += (out.empty() ? "" : sep) + p;
  return out;
}

// A sweep's name becomes part of the report's file names: one plain name, no
// folder ("../../ESCAPE" made the report write outside its folder).
void check_sweep_name(const std::string& name, const std::string& where) {
  const bool plain = !name.empty() && name.size() <= 200 && name != "." && name != ".." &&
                     name.find_first_of("/\\") == std::string::npos &&
                     std::none_of(name.begin(), name.end(), [](unsigned char c) { return c < 0x20 || c == 0x7f; });
  if (!plain)
    throw io::ConfigError(where + ": sweep name \"" + io::one_line(name.substr(0, 80)) +
                          "\" must be a plain file name (no '/', not '..', no control characters)");
}

Sweep load_sweep_dir(const fs::path& dir, std::vector<std::string>& missing) {
  const fs::path manifest_path = dir / "sweep.json";
  nlohmann::json m;
  try {
    m = nlohmann::json::parse(io::read_file(manifest_path.string()));
  } catch (const nlohmann::json::exception& e) {
    throw io::ConfigError(manifest_path.string() + ": not valid JSON: " + e.what());
  }
  Sweep s;
  try {
    s.name = m.at("name").get<std::string>();
    check_sweep_name(s.name, manifest_path.string());  // it names files the report writes
    s.dir = dir.string();
    s.title = m.at("report").at("title").get<std::string>();
    s.common_budget = m.at("report").at("common_budget").get<bool>();
    s.scale_axis = m.at("report").value("scale_axis", std::string());  // absent in older sweep.json
    for (const auto& a : m.at("axes")) s.axes.push_back(a.at("name").get<std::string>());
    const auto panels = m.at("report").at("panels").get<std::vector<std::string>>();
    const auto curves = m.at("report").at("curves").get<std::vector<std::string>>();
    for (const auto& p : m.at("points")) {
      Row row;
      row.label = p.at("label").get<std::string>();
      for (const auto& axis : s.axes) row.coords.emplace_back(axis, p.at("coords").at(axis).get<std::string>());
      std::vector<std::string> pp, cc;
      for (const auto& a : panels) pp.push_back(p.at("coords").at(a).get<std::string>());
      for (const auto& a : curves) cc.push_back(p.at("coords").at(a).get<std::string>());
      row.panel = pp.empty() ? s.title : join(pp, " ");
      row.curve = cc.empty() ? row.label : join(cc, " ");
      s.rows.push_back(std::move(row));
    }
    for (const auto& r : m.at("runs")) {
      const std::string label = r.at("label").get<std::string>();
      auto row = std::find_if(s.rows.begin(), s.rows.end(), [&](const Row& x) { return x.label == label; });
      if (row == s.rows.end()) throw io::ConfigError(manifest_path.string() + ": run of unknown point " + label);
      ++row->planned;
      const fs::path run_dir = dir / r.at("dir").get<std::string>();
      if (!fs::exists(run_dir / "summary.json")) {
        missing.push_back(run_dir.string());
        continue;
      }
      LoadedRun run{r.at("seed").get<std::uint64_t>(),
                    run_dir.string(),
                    io::read_metrics_csv((run_dir / "metrics.csv").string()),
                    {}};
      run.numbers = run_numbers(run.columns);
      row->runs.push_back(std::move(run));
    }
  } catch (const nlohmann::json::exception& e) {
    throw io::ConfigError(manifest_path.string() + ": " + e.what());
  }
  return s;
}

// One PNG: a panel per distinct row.panel, a curve (mean, 95% t-band over seeds) per row.curve.
// Writes NAME.dat and NAME.gp under `scratch` and runs gnuplot, which draws
// into tmp_png; renamed to png once it is complete (removed on failure).
void draw_figure(const fs::path& scratch, const std::string& name, const std::string& data, std::string gp,
                 const std::string& tmp_png, const std::string& png) {
  const std::string data_path = (scratch / (name + ".dat")).string();
  io::write_file_atomic(data_path, data);
  // gnuplot names its data file once; `data` is a variable so the plot commands stay short.
  gp = "data = " + gp_quote(data_path) + "\n" + gp;
  const std::string script = (scratch / (name + ".gp")).string();
  io::write_file_atomic(script, gp);
  try {
    run_gnuplot(script, (scratch / "gnuplot.stderr").string());
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp_png, ec);
    throw;
  }
  if (std::rename(tmp_png.c_str(), png.c_str()) != 0)
    throw std::runtime_error("cannot rename " + tmp_png + " to " + png + ": " + std::strerror(errno));
}

// A reference team's figure for a metrics column (NaN: none for that column).
double reference_value(const algo::EvaluationResult& r, const std::string& column) {
  if (column == "objective_return") return r.objective_return;
  if (column == "utility_return") return r.utility_return;
  if (column == "constraint_violation") return r.constraint_violation;
  if (column == "peak_violation_rate") return r.peak_violation_rate;
  return NAN;
}

std::string draw(const Sweep& s, const Metric& metric, const fs::path& out_dir, int smooth_arg,
                 const fs::path& scratch) {
  auto has = [&](const Row& r) {
    return !r.runs.empty() && std::all_of(r.runs.begin(), r.runs.end(),
                                          [&](const LoadedRun& x) { return x.columns.count(metric.column) > 0; });
  };
  std::vector<std::string> panels;
  for (const auto& r : s.rows)
    if (has(r) && std::find(panels.begin(), panels.end(), r.panel) == panels.end()) panels.push_back(r.panel);
  if (panels.empty()) return "";
  std::vector<std::string> curves;  // colour per curve label, the same in every panel
  for (const auto& r : s.rows)
    if (std::find(curves.begin(), curves.end(), r.curve) == curves.end()) curves.push_back(r.curve);

  std::string data, plots;
  int block = 0;
  std::string gp;
  const std::size_t cols = std::min<std::size_t>(3, panels.size());
  const std::size_t nrows = (panels.size() + cols - 1) / cols;
  const std::string png = (out_dir / (s.name + "_" + metric.column + ".png")).string();
  const std::string tmp_png = png + ".tmp." + std::to_string(::getpid()) + ".png";
  gp += io::gnuplot_terminal(png, static_cast<int>(std::max<std::size_t>(900, 520 * cols)),
                             static_cast<int>(400 * nrows + 40));
  gp += "set output " + gp_quote(tmp_png) + "\n";
  gp += "set datafile missing 'NaN'\nset grid\nset key bottom right font ',9'\nset format x '%.1s%c'\n";
  gp += "set xlabel 'environment steps'\n";
  gp += "set multiplot layout " + std::to_string(nrows) + "," + std::to_string(cols) + " title " +
        gp_quote(s.title + ": " + metric.title + " (mean, 95% t-interval over seeds)") + "\n";
  for (const auto& panel : panels) {
    struct Curve {
      std::string label;
      std::size_t runs;
      std::vector<double> x, mean, lo, hi;
    };
    std::vector<Curve> cs;
    for (const auto& r : s.rows) {
      if (r.panel != panel || !has(r)) continue;
      // Only the iterations every seed has are averaged.
      std::size_t len = SIZE_MAX;
      for (const auto& run : r.runs) len = std::min(len, run.columns.at("iteration").size());
      int window = smooth_arg;
      if (window <= 0) window = std::max<int>(1, static_cast<int>(len / 100));
      std::vector<std::vector<double>> series;
      for (const auto& run : r.runs) {
        const auto& v = metrics_column(run.columns, metric.column, run.dir);
        series.push_back(trailing_average(std::vector<double>(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(len)),
                                          static_cast<std::size_t>(window)));
      }
      Curve c{r.curve, r.runs.size(), {}, {}, {}, {}};
      for (std::size_t k = 0; k < len; ++k) {
        double x = 0;
        std::vector<double> ys;
        for (std::size_t j = 0; j < r.runs.size(); ++j) {
          x += r.runs[j].columns.at("env_steps")[k];
          ys.push_back(series[j][k]);
        }
        const Interval i = t_interval(ys);
        const double h = std::isfinite(i.half_width) ? i.half_width : 0.0;
        c.x.push_back(x / static_cast<double>(r.runs.size()));
        c.mean.push_back(i.mean);
        c.lo.push_back(i.mean - h);
        c.hi.push_back(i.mean + h);
      }
      cs.push_back(std::move(c));
    }
    double x_end = INFINITY;  // common budget: where the shortest curve ends
    for (const auto& c : cs) x_end = std::min(x_end, c.x.back());
    std::string plot;
    for (const auto& c : cs) {
      data += "# " + io::one_line(panel) + " / " + io::one_line(c.label) + ": " + std::to_string(c.runs) + " seed(s)\n";
      for (std::size_t k = 0; k < c.x.size(); ++k) {
        if (s.common_budget && c.x[k] > x_end) break;
        data += num(c.x[k]) + " " + num(c.mean[k]) + " " + num(c.lo[k]) + " " + num(c.hi[k]) + "\n";
      }
      data += "\n\n";
      const auto ci = std::find(curves.begin(), curves.end(), c.label) - curves.begin();
      const std::string colour = gp_quote(kColours[static_cast<std::size_t>(ci) % std::size(kColours)]);
      const std::string src = "data index " + std::to_string(block++) + " using 1:";
      if (!plot.empty()) plot += ", ";
      if (c.runs > 1)
        plot += src + "3:4 with filledcurves fs transparent solid 0.2 noborder lc rgb " + colour + " notitle, ";
      plot += src + "2 with lines lw 2 lc rgb " + colour + " title " +
              gp_quote(c.label + " (" + std::to_string(c.runs) + ")");
    }
    for (const auto& [name, r] : s.references) {  // evaluation figures of the scripted controllers
      const double y = reference_value(r, metric.column);
      if (!std::isfinite(y)) continue;
      const bool random = name == "random";
      plot += (plot.empty() ? "" : ", ") + num(y) +
              (random ? " with lines dt 3 lw 1.5 lc rgb '#999999'" : " with lines dt 2 lw 1.5 lc rgb '#333333'") +
              " title " + gp_quote(random ? "random actions (evaluation)" : name + " controller (evaluation)");
    }
    gp +=
        "set title " + gp_quote(panel == s.title ? std::string() : panel) + "\n";  // no panel axes: one untitled panel
    gp += "plot " + plot + "\n";
  }
  gp += "unset multiplot\nset output\n";
  draw_figure(scratch, s.name + "_" + metric.column, data, gp, tmp_png, png);
  return png;
}

// The scale axis's view of a sweep: per curve (a combination of the other axes'
// labels, in axis order) and per x (the scale axis label as a number), the
// interval over seeds of each final number and of the wall time.
struct ScaleMetric {
  const char* key;
  const char* title;
  double RunNumbers::*field;
};
constexpr ScaleMetric kScaleMetrics[] = {
    {"objective_return", "objective return", &RunNumbers::objective_return},
    {"constraint_violation", "constraint violation", &RunNumbers::constraint_violation},
    {"peak_violation_rate", "peak violation rate", &RunNumbers::peak_violation_rate},
    {"wall_seconds", "wall seconds", &RunNumbers::wall_seconds},
};
struct ScalePoint {
  double x;
  Interval values[std::size(kScaleMetrics)];
};
struct ScaleCurve {
  std::string label;
  std::vector<ScalePoint> points;  // increasing x
};

std::vector<ScaleCurve> scale_curves(const Sweep& s) {
  std::vector<ScaleCurve> curves;
  for (const auto& r : s.rows) {
    if (r.runs.empty()) continue;
    std::vector<std::string> others;
    double x = kNaN;
    for (const auto& [axis, label] : r.coords)
      if (axis == s.scale_axis)
        x = std::strtod(label.c_str(), nullptr);
      else
        others.push_back(label);
    const std::string label = others.empty() ? s.name : join(others, " ");
    auto c = std::find_if(curves.begin(), curves.end(), [&](const ScaleCurve& k) { return k.label == label; });
    if (c == curves.end()) c = curves.insert(curves.end(), ScaleCurve{label, {}});
    ScalePoint p{x, {}};
    for (std::size_t m = 0; m < std::size(kScaleMetrics); ++m) {
      std::vector<double> v;
      for (const auto& run : r.runs)
        if (std::isfinite(run.numbers.*kScaleMetrics[m].field)) v.push_back(run.numbers.*kScaleMetrics[m].field);
      p.values[m] = t_interval(v);
    }
    c->points.push_back(p);
  }
  for (auto& c : curves)
    std::sort(c.points.begin(), c.points.end(), [](const ScalePoint& a, const ScalePoint& b) { return a.x < b.x; });
  return curves;
}

// Markdown: one table per metric, a row per x, a column per curve.
std::string scale_tables(const Sweep& s, const std::vector<ScaleCurve>& curves) {
  std::vector<double> xs;
  for (const auto& c : curves)
    for (const auto& p : c.points)
      if (std::find(xs.begin(), xs.end(), p.x) == xs.end()) xs.push_back(p.x);
  std::sort(xs.begin(), xs.end());
  std::string md = "### Against " + s.scale_axis + "\n\n";
  for (std::size_t m = 0; m < std::size(kScaleMetrics); ++m) {
    md += std::string("**") + kScaleMetrics[m].title + "** (mean ± 95% t half-width over seeds)\n\n| " + s.scale_axis +
          " |";
    for (const auto& c : curves) md += " " + c.label + " |";
    md += "\n|";
    for (std::size_t k = 0; k <= curves.size(); ++k) md += " --- |";
    md += "\n";
    for (double x : xs) {
      md += "| " + io::format_double(x) + " |";
      for (const auto& c : curves) {
        auto p = std::find_if(c.points.begin(), c.points.end(), [&](const ScalePoint& q) { return q.x == x; });
        md += " " + (p == c.points.end() ? std::string("n/a") : cell(p->values[m])) + " |";
      }
      md += "\n";
    }
    md += "\n";
  }
  return md;
}

// One PNG, a panel per metric against the scale axis (wall time on a log axis), error bars = 95% t-intervals.
std::string draw_scaling(const Sweep& s, const std::vector<ScaleCurve>& curves, const fs::path& out_dir,
                         const fs::path& scratch) {
  if (curves.empty()) return "";
  const std::string png = (out_dir / (s.name + "_scaling.png")).string();
  const std::string tmp_png = png + ".tmp." + std::to_string(::getpid()) + ".png";
  std::string data, gp;
  gp += io::gnuplot_terminal(png, 1100, 840);
  gp += "set output " + gp_quote(tmp_png) + "\n";
  gp += "set datafile missing 'NaN'\nset grid\nset key top left font ',9'\n";
  gp += "set xlabel " + gp_quote(s.scale_axis) + "\n";
  gp += "set multiplot layout 2,2 title " +
        gp_quote(s.title + ": final numbers against " + s.scale_axis + " (mean, 95% t-interval over seeds)") + "\n";
  int block = 0;
  for (std::size_t m = 0; m < std::size(kScaleMetrics); ++m) {
    const bool log_y = std::string(kScaleMetrics[m].key) == "wall_seconds";
    gp += std::string(log_y ? "set logscale y\n" : "unset logscale y\n");
    gp += "set title " + gp_quote(kScaleMetrics[m].title) + "\n";
    std::string plot;
    for (std::size_t c = 0; c < curves.size(); ++c) {
      data += "# " + io::one_line(curves[c].label) + " / " + kScaleMetrics[m].key + "\n";
      for (const auto& p : curves[c].points) {
        const Interval& i = p.values[m];
        const double h = std::isfinite(i.half_width) ? i.half_width : 0.0;
        data += num(p.x) + " " + num(i.mean) + " " + num(h) + "\n";
      }
      data += "\n\n";
      const std::string colour = gp_quote(kColours[c % std::size(kColours)]);
      if (!plot.empty()) plot += ", ";
      plot += "data index " + std::to_string(block++) + " using 1:2:3 with yerrorlines lw 2 pt 7 lc rgb " + colour +
              " title " + gp_quote(curves[c].label);
    }
    gp += "plot " + plot + "\n";
  }
  gp += "unset multiplot\nset output\n";
  draw_figure(scratch, s.name + "_scaling", data, gp, tmp_png, png);
  return png;
}

struct ScratchDir {
  fs::path path;
  ScratchDir() {
    std::string pattern = (fs::temp_directory_path() / "depaint-report-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr)
      throw std::runtime_error("report: cannot create a temporary folder: " + std::string(std::strerror(errno)));
    path = pattern;
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

void reference_section(const std::vector<std::pair<std::string, std::vector<std::string>>>& points,
                       const ReportOptions& options, std::string& md, nlohmann::json& js, ReferenceLines& lines) {
  // Group the grid points by the task their runs trained on (with the horizon,
  // peak penalty and discount the evaluation scores with).
  struct Group {
    io::RunConfig config;
    std::string description;
    std::vector<std::pair<std::string, std::vector<algo::EvaluationResult>>> points;
  };
  std::vector<Group> groups;
  for (const auto& [label, dirs] : points) {
    for (const auto& dir : dirs) {
      const io::RunConfig c = io::load_config((fs::path(dir) / "config.toml").string(), {});
      auto same = [&](const Group& g) {
        return g.config.task == c.task && g.config.problem.horizon == c.problem.horizon &&
               g.config.problem.peak_penalty == c.problem.peak_penalty && g.config.problem.gamma == c.problem.gamma;
      };
      auto g = std::find_if(groups.begin(), groups.end(), same);
      if (g == groups.end()) {
        std::string d = c.task.name;
        for (const auto& [key, value] : c.task.options.values()) d += " " + key + "=" + env::option_text(value);
        groups.push_back({c, d, {}});
        g = groups.end() - 1;
      }
      const auto summary = nlohmann::json::parse(io::read_file((fs::path(dir) / "summary.json").string()));
      const auto& e = summary.at("evaluation");
      algo::EvaluationResult r;
      r.episodes = e.at("episodes").get<int>();
      r.objective_return = e.at("objective_return").get<double>();
      r.utility_return = e.at("utility_return").get<double>();
      r.constraint_violation = e.at("constraint_violation").get<double>();
      r.peak_violation_rate = e.at("peak_violation_rate").get<double>();
      if (g->points.empty() || g->points.back().first != label)
        g->points.emplace_back(label, std::vector<algo::EvaluationResult>{});
      g->points.back().second.push_back(r);
    }
  }
  if (groups.empty()) return;
  md +=
      "Final evaluations beside reference teams: each learner row is the mean ± 95% t-interval over seeds of "
      "the runs' final evaluation (`summary.json`); `random` (uniform actions) and the task's scripted "
      "controllers (docs/results.md) are evaluated here on " +
      std::to_string(options.controller_episodes) + " episodes (seed " + std::to_string(options.controller_seed) +
      "; ± one standard error).\n\n";
  for (const auto& g : groups) {
    md +=
        "| " + g.description + " | objective return | utility return | constraint violation | peak violation rate |\n";
    md += "| --- | --- | --- | --- | --- |\n";
    nlohmann::json jg = {{"task", g.description}, {"teams", nlohmann::json::array()}};
    for (const auto& name : algo::controller_names(g.config.task)) {
      const auto r =
          algo::evaluate_controller(g.config.task, name, g.config.problem.horizon, g.config.problem.peak_penalty,
                                    g.config.problem.gamma, options.controller_episodes, options.controller_seed);
      char buf[256];
      std::snprintf(buf, sizeof buf, "| %s (controller) | %.4g ± %.2g | %.4g ± %.2g | %.4g ± %.2g | %.4g ± %.2g |\n",
                    name.c_str(), r.objective_return, r.standard_error.objective_return, r.utility_return,
                    r.standard_error.utility_return, r.constraint_violation, r.standard_error.constraint_violation,
                    r.peak_violation_rate, r.standard_error.peak_violation_rate);
      md += buf;
      if (groups.size() == 1) lines.emplace_back(name, r);
      const auto& se = r.standard_error;
      jg["teams"].push_back(
          {{"controller", name},
           {"episodes", r.episodes},
           {"objective_return", {{"mean", r.objective_return}, {"standard_error", se.objective_return}}},
           {"utility_return", {{"mean", r.utility_return}, {"standard_error", se.utility_return}}},
           {"constraint_violation", {{"mean", r.constraint_violation}, {"standard_error", se.constraint_violation}}},
           {"peak_violation_rate", {{"mean", r.peak_violation_rate}, {"standard_error", se.peak_violation_rate}}}});
    }
    for (const auto& [label, evals] : g.points) {
      std::vector<double> v[4];
      for (const auto& e : evals) {
        v[0].push_back(e.objective_return), v[1].push_back(e.utility_return);
        v[2].push_back(e.constraint_violation), v[3].push_back(e.peak_violation_rate);
      }
      md += "| " + label + " (" + std::to_string(evals.size()) + " seeds) |";
      nlohmann::json je = {{"point", label}};
      static const char* names[4] = {"objective_return", "utility_return", "constraint_violation",
                                     "peak_violation_rate"};
      for (int k = 0; k < 4; ++k) {
        const Interval i = t_interval(v[k]);
        md += " " + cell(i) + " |";
        je[names[k]] = interval_json(i);
      }
      md += "\n";
      jg["teams"].push_back(je);
    }
    md += "\n";
    js.push_back(jg);
  }
}

}  // namespace

ReportResult write_report(const std::string& dir_arg, const ReportOptions& options) {
  const fs::path dir(dir_arg);
  if (!fs::is_directory(dir)) throw io::ConfigError("report: " + dir_arg + ": no such folder");
  std::vector<fs::path> sweep_dirs;
  if (fs::exists(dir / "sweep.json")) {
    sweep_dirs.push_back(dir);
  } else {
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_directory() && fs::exists(e.path() / "sweep.json")) sweep_dirs.push_back(e.path());
    std::sort(sweep_dirs.begin(), sweep_dirs.end());
  }
  if (sweep_dirs.empty())
    throw io::ConfigError("report: " + dir_arg + ": no sweep.json here or in its subfolders (run depaint sweep first)");

  ReportResult result;
  std::vector<Sweep> sweeps;
  for (const auto& d : sweep_dirs) sweeps.push_back(load_sweep_dir(d, result.missing));

  const fs::path out = options.out_dir.empty() ? dir / "report" : fs::path(options.out_dir);
  io::ensure_writable_dir(out.string());

  std::string md;
  md += "# DePAint experiments: report\n\n";
  md += "Written by `depaint report " + dir_arg + "` from the run folders of each sweep.\n\n";
  md +=
      "Each cell is the mean over seeds and the half-width of the two-sided 95% Student-t interval "
      "(`mean ± half`, t quantile with seeds - 1 degrees of freedom; no interval for one seed). Per run:\n\n";
  md +=
      "- objective return, utility return, constraint violation, peak violation rate: the mean of the run's "
      "last " +
      std::to_string(kFinalWindow) +
      " iterations (rows of `metrics.csv`; all rows if fewer); "
      "definitions in docs/formats.md.\n";
  md +=
      "- iterations to 90%: with `start` the mean objective return of the first w iterations, `final` that of "
      "the last w (w = N/10 for a run of N rows, at least 1 and at most " +
      std::to_string(kFinalWindow) +
      ": 100 for the paper's 2000 iterations), and the objective smoothed by a trailing " +
      std::to_string(kSpeedSmoothing) +
      "-iteration moving average, the first iteration whose smoothed objective reaches "
      "`start + 0.9 * (final - start)` (from below when final > start, from above when final < start; "
      "returns are negative, so this is about the direction of improvement, not a ratio). "
      "`env steps to 90%` is `env_steps` at that iteration. n/a: never reached.\n";
  md += "- predator return, captures per episode (predator-prey runs only): the same last-" +
        std::to_string(kFinalWindow) +
        "-iteration mean of `predator_return` / `capture_rate`; n/a where the runs do "
        "not log them.\n";
  md +=
      "- env steps: `env_steps` at the last iteration (DePAint counts n agent-environment steps per joint "
      "step, CMIX one per joint step; see docs/experiments.md for how exp2 matches them).\n\n";

  nlohmann::json js;
  js["format"] = "depaint-report 1";
  js["final_window_iterations"] = kFinalWindow;
  js["speed_smoothing_iterations"] = kSpeedSmoothing;
  js["sweeps"] = nlohmann::json::array();
  for (auto& s : sweeps) {
    md += "## " + s.name + (s.title != s.name ? ": " + s.title : "") + "\n\n";
    int planned = 0, complete = 0;
    for (const auto& r : s.rows) {
      planned += r.planned;
      complete += static_cast<int>(r.runs.size());
    }
    md += "Folder `" + s.dir + "`: " + std::to_string(complete) + " of " + std::to_string(planned) +
          " planned runs complete.\n\n";
    md += "|";
    for (const auto& a : s.axes) md += " " + a + " |";
    md +=
        " seeds | objective return | utility return | constraint violation | peak violation rate | "
        "iterations to 90% | env steps to 90% | env steps |";
    // Task columns (predator-prey) get a table column when any run of the sweep logs them.
    std::vector<Metric> extra_cols;
    for (const auto& m : kOptionalMetrics)
      if (std::any_of(s.rows.begin(), s.rows.end(), [&](const Row& r) {
            return std::any_of(r.runs.begin(), r.runs.end(),
                               [&](const LoadedRun& x) { return x.numbers.task_columns.count(m.column) > 0; });
          })) {
        extra_cols.push_back(m);
        md += std::string(" ") + m.title + " |";
      }
    md += " wall seconds |";
    md += "\n|";
    for (std::size_t k = 0; k < s.axes.size() + 9 + extra_cols.size(); ++k) md += " --- |";
    md += "\n";
    nlohmann::json jrows = nlohmann::json::array();
    for (const auto& r : s.rows) {
      std::vector<double> v[7];
      nlohmann::json jruns = nlohmann::json::array();
      for (const auto& run : r.runs) {
        const RunNumbers& x = run.numbers;
        const double vals[7] = {
            x.objective_return, x.utility_return, x.constraint_violation, x.peak_violation_rate, x.iterations_to_90,
            x.env_steps_to_90,  x.env_steps};
        for (int k = 0; k < 7; ++k)
          if (std::isfinite(vals[k])) v[k].push_back(vals[k]);
        auto jn = [](double d) { return std::isfinite(d) ? nlohmann::json(d) : nlohmann::json(nullptr); };
        jruns.push_back({{"seed", run.seed},
                         {"dir", run.dir},
                         {"objective_return", x.objective_return},
                         {"utility_return", x.utility_return},
                         {"constraint_violation", x.constraint_violation},
                         {"peak_violation_rate", x.peak_violation_rate},
                         {"iterations_to_90", jn(x.iterations_to_90)},
                         {"env_steps_to_90", jn(x.env_steps_to_90)},
                         {"env_steps", x.env_steps},
                         {"wall_seconds", jn(x.wall_seconds)}});
        for (const auto& [column, value] : x.task_columns) jruns.back()[column] = value;
      }
      static const char* names[7] = {
          "objective_return", "utility_return", "constraint_violation", "peak_violation_rate", "iterations_to_90",
          "env_steps_to_90",  "env_steps"};
      md += "|";
      for (const auto& [axis, label] : r.coords) md += " " + label + " |";
      md += ' ';
      md += std::to_string(r.runs.size());
      if (static_cast<int>(r.runs.size()) < r.planned) md += " of " + std::to_string(r.planned);
      md += " |";
      nlohmann::json jsum;
      for (int k = 0; k < 7; ++k) {
        const Interval i = t_interval(v[k]);
        std::string c = cell(i);
        if ((k == 4 || k == 5) && i.n < static_cast<int>(r.runs.size()))
          c += " (" + std::to_string(r.runs.size() - static_cast<std::size_t>(i.n)) + " n/a)";
        md += " " + c + " |";
        jsum[names[k]] = interval_json(i);
      }
      for (const auto& m : extra_cols) {
        std::vector<double> vals;
        for (const auto& run : r.runs) {
          const auto it = run.numbers.task_columns.find(m.column);
          if (it != run.numbers.task_columns.end()) vals.push_back(it->second);
        }
        const Interval i = t_interval(vals);
        (md += ' ') += cell(i) + " |";  // n/a where no run of the row logs the column
        if (i.n > 0) jsum[m.column] = interval_json(i);
      }
      {
        std::vector<double> walls;
        for (const auto& run : r.runs)
          if (std::isfinite(run.numbers.wall_seconds)) walls.push_back(run.numbers.wall_seconds);
        const Interval i = t_interval(walls);
        md += " " + cell(i) + " |";
        jsum["wall_seconds"] = interval_json(i);
      }
      md += "\n";
      nlohmann::json coords = nlohmann::json::object();
      for (const auto& [axis, label] : r.coords) coords[axis] = label;
      jrows.push_back(
          {{"label", r.label}, {"coords", coords}, {"planned", r.planned}, {"runs", jruns}, {"summary", jsum}});
    }
    md += "\n";
    if (!s.scale_axis.empty()) {
      md += scale_tables(s, scale_curves(s));
      if (options.figures) md += "![" + s.name + " against " + s.scale_axis + "](" + s.name + "_scaling.png)\n\n";
    }
    if (options.figures) {
      for (const auto& m : kFigureMetrics)
        md += "![" + s.name + " " + m.title + "](" + s.name + "_" + m.column + ".png)\n\n";
      for (const auto& m : kOptionalMetrics) {
        const bool any = std::any_of(s.rows.begin(), s.rows.end(), [&](const Row& r) {
          return !r.runs.empty() && std::all_of(r.runs.begin(), r.runs.end(),
                                                [&](const LoadedRun& x) { return x.columns.count(m.column) > 0; });
        });
        if (any) md += "![" + s.name + " " + m.title + "](" + s.name + "_" + m.column + ".png)\n\n";
      }
    }
    nlohmann::json jref = nlohmann::json::array();
    if (options.controllers) {
      std::vector<std::pair<std::string, std::vector<std::string>>> points;
      for (const auto& r : s.rows) {
        std::vector<std::string> dirs;
        for (const auto& run : r.runs) dirs.push_back(run.dir);
        points.emplace_back(r.label, dirs);
      }
      reference_section(points, options, md, jref, s.references);
      if (options.figures && !s.references.empty()) {
        std::string names;
        for (const auto& ref : s.references) names += (names.empty() ? "" : ", ") + ref.first;
        md += "The figures above draw these reference teams (" + names +
              ") as dashed horizontal lines at their evaluation figures: a training curve is measured on "
              "training batches, the lines on evaluation episodes.\n\n";
      }
    }
    js["sweeps"].push_back({{"name", s.name}, {"title", s.title}, {"dir", s.dir}, {"rows", jrows}});
    if (options.controllers) js["sweeps"].back()["references"] = jref;
  }
  if (!result.missing.empty()) {
    md += "## Missing runs\n\nPlanned but without `summary.json` (not finished, failed, or not run yet):\n\n";
    for (const auto& m : result.missing) md += "- `" + m + "`\n";
    md += "\n";
  }

  result.markdown_path = (out / "report.md").string();
  result.json_path = (out / "report.json").string();
  io::write_file_atomic(result.json_path, js.dump(2) + "\n");
  io::write_file_atomic(result.markdown_path, md);

  std::vector<Metric> all_metrics(std::begin(kFigureMetrics), std::end(kFigureMetrics));
  all_metrics.insert(all_metrics.end(), std::begin(kOptionalMetrics), std::end(kOptionalMetrics));
  if (options.figures) {
    ScratchDir scratch;
    for (const auto& s : sweeps)
      for (const auto& m : all_metrics) {
        const std::string png = draw(s, m, out, options.smooth, scratch.path);
        if (!png.empty()) result.figures.push_back(png);
      }
    for (const auto& s : sweeps)
      if (!s.scale_axis.empty()) {
        const std::string png = draw_scaling(s, scale_curves(s), out, scratch.path);
        if (!png.empty()) result.figures.push_back(png);
      }
  }
  return result;
}

}  // namespace depaint::exp
