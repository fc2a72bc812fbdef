// depaint sweep / depaint report: run an experiment grid, summarise it.
// Kept apart from commands.hpp so main.cpp needs only two small hooks.
#pragma once

#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace depaint::cli {

struct SweepArgs {
  // sweep
  std::string file, out_dir;
  int jobs = 0;   // 0: number of cores
  int seeds = 0;  // 0: the file's seeds; N: seeds 0..N-1
  std::vector<std::string> overrides;
  bool dry_run = false;
  // report
  std::string report_dir, report_out;
  int smooth = 0;
  bool no_figures = false;
  bool no_controllers = false;
  int controller_episodes = 1000;
  CLI::App* sweep_cmd = nullptr;
  CLI::App* report_cmd = nullptr;
};

// Register the two subcommands on `app`, bound to `args` (which must outlive parsing).
void add_sweep_commands(CLI::App& app, SweepArgs& args);
bool sweep_command_selected(const SweepArgs& args);
int run_sweep_command(const SweepArgs& args);  // the exit code

}  // namespace depaint::cli
