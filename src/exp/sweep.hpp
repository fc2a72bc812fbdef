// Experiment sweeps: a TOML file describing a grid of training runs (base
// config keys + axes of `--set`-style overrides + seeds), its expansion into
// runs, and a runner that trains them as parallel child processes of the
// depaint binary. Format: docs/experiments.md.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

namespace depaint::exp {

// One value of an axis: a folder-name-safe label and the overrides it applies.
struct AxisValue {
  std::string label;
  std::vector<std::string> overrides;  // "key=value", as `depaint train --set`
};

struct Axis {
  std::string name;
  std::vector<AxisValue> values;
};

// How `depaint report` draws a sweep: one panel per combination of the `panels`
// axes, one curve per combination of the `curves` axes (each axis in exactly one).
struct ReportLayout {
  std::string title;
  std::vector<std::string> panels, curves;
  bool common_budget = false;  // cut every panel's curves at the smallest final env_steps among them
  // Optional: an axis whose labels are numbers (e.g. the team size). The report then
  // also draws the final numbers and the wall time against it, a curve per
  // combination of the other axes. Empty: no such figure.
  std::string scale_axis;
};

struct SweepSpec {
  std::string name;
  std::string source;                // file it came from (for messages)
  std::vector<std::uint64_t> seeds;  // default 0..4
  std::vector<std::string> base;     // the file's config keys, as "key=value" overrides
  std::vector<Axis> axes;            // [[sweep.setting]] first (axis "setting"), then [[sweep.axis]]
  // sweep.match_budget (or its old name match_cmix_budget): a learner whose spec names a
  // budget_of (CMIX: DePAint) gets the iterations that match that learner's env_steps.
  bool match_budget = false;
  ReportLayout report;
};

// Parse a sweep file; every error is an io::ConfigError naming the file and key.
SweepSpec parse_sweep(const std::string& toml_text, const std::string& source_name);
SweepSpec load_sweep(const std::string& path);

// A grid point: one value of every axis, in axis order.
struct Point {
  std::string label;                                        // axis labels joined by '_'
  std::vector<std::pair<std::string, std::string>> coords;  // axis name -> value label
  std::vector<std::string> overrides;                       // the axes' overrides, in axis order
};
std::vector<Point> expand(const SweepSpec& spec);  // cartesian product, first axis slowest

struct PlanOptions {
  std::string out_dir;
  std::vector<std::string> extra_overrides;  // sweep --set: applied to every run after the point's
  int threads_per_run = 1;                   // config `threads` of each child (results do not depend on it)
};

struct PlannedRun {
  std::string label;  // setting label
  std::uint64_t seed = 0;
  std::string dir;                     // OUT/<label>/seed<k>
  std::vector<std::string> overrides;  // everything, in order; `train --set` each
  bool complete = false;               // summary.json exists (and its config matches)
};

// Expand, resolve and validate every run's config (errors name the setting and
// the key), and mark the ones whose results exist. A complete run whose stored
// config.toml differs from the planned one is an error: its results would be
// reported as the wrong setting.
std::vector<PlannedRun> plan_runs(const SweepSpec& spec, const PlanOptions& options);

// DIR/sweep.json: what `depaint report` needs (axes, layout, runs).
std::string manifest_json(const SweepSpec& spec, const std::vector<PlannedRun>& runs,
                          const std::vector<std::string>& extra_overrides);

// The child's argument vector (without argv[0]).
std::vector<std::string> train_arguments(const PlannedRun& run);

struct ExecOptions {
  std::string exe;  // the depaint binary
  int jobs = 1;
  std::ostream* progress = nullptr;  // progress lines; null: silent
};
struct ExecOutcome {
  int launched = 0, succeeded = 0;
  std::vector<std::string> failed;  // "label/seedK: exit N (log: ...)"
  bool interrupted = false;
};
// Train every incomplete run (its folder removed first: a partial run restarts
// from scratch), at most `jobs` at a time; each child's output goes to DIR/train.log.
// SIGINT/SIGTERM stop launching, forward SIGTERM to the running children and wait.
ExecOutcome execute(const std::vector<PlannedRun>& runs, const ExecOptions& options);

}  // namespace depaint::exp
