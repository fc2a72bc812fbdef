// depaint rollout / depaint render: record a team's episodes, draw them.
// Kept apart from commands.hpp so main.cpp needs only two small hooks.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace depaint::cli {

struct VizArgs {
  // rollout
  std::string policy_path, config_path, rollout_out;
  int episodes = 1;
  std::uint64_t seed = 12345;
  std::vector<std::string> overrides;
  bool random = false;
  // render
  std::string render_in, render_out;
  int episode = 0;
  std::string episode_list;  // --episodes 0,1,2 / 0-2
  std::string view = "episode";
  int size = 512;
  int delay_ms = 100;
  CLI::App* rollout_cmd = nullptr;
  CLI::App* render_cmd = nullptr;
};

// Register the two subcommands on `app`, bound to `args` (which must outlive parsing).
void add_viz_commands(CLI::App& app, VizArgs& args);
bool viz_command_selected(const VizArgs& args);
int run_viz_command(const VizArgs& args);  // the exit code

}  // namespace depaint::cli
