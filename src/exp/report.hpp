// depaint report: figures (gnuplot PNG) and a Markdown table from the run
// folders of one or more sweeps (DIR/sweep.json, written by depaint sweep).
// The numbers come from statistics.hpp; definitions of every number:
// docs/experiments.md.
#pragma once

#include <string>
#include <vector>

#include "exp/statistics.hpp"

namespace depaint::exp {

struct ReportOptions {
  std::string out_dir;  // default (empty): DIR/report
  int smooth = 0;       // moving-average window of the figures' curves; 0: iterations / 100
  bool figures = true;  // false: tables only (no gnuplot)
  // Reference teams (docs/experiments.md): per sweep and task, "random" and the task's scripted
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
