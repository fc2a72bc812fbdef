// The run configuration: one TOML file, every key known, typed and range-checked.
// Unknown keys, wrong types and out-of-range values are errors that name the key.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "algo/cmix_options.hpp"
#include "algo/depaint_options.hpp"
#include "env/task.hpp"

namespace depaint::io {

struct RunConfig {
  std::string algorithm = "depaint";   // "depaint" | "cmix"
  std::string topology = "ring";       // ring | dense | bipartite | file:PATH | matrix:PATH
  std::string backend = "in_process";  // in_process | mpi
  env::TaskConfig task;
  algo::DepaintOptions depaint;
  algo::CmixOptions cmix;              // algorithm = "cmix" (docs/cmix.md)
  int eval_episodes = 100;             // episodes of the final evaluation in train
  double comm_timeout_seconds = 60;    // mpi: wait for a neighbour at most this long
  // Unreliable links (comm/link_model.hpp, docs/mpi.md); all 0: reliable links, today's numbers.
  double link_drop_rate = 0;           // each message lost with this probability
  int link_delay = 0;                  // messages arrive this many iterations late
  double link_delay_seconds = 0;       // mpi: hold each message this long at the sender (wall clock)
  double straggler_rate = 0;           // an agent skips an iteration with this probability
  int straggler_count = 0;             // only agents 0..count-1 straggle (0: every agent)
  double edge_down_rate = 0;           // an edge is down for an iteration with this probability
  std::string lossy_tracking = "running_sum";  // running_sum | naive: the tracking round under losses
  std::string mpi_mode = "sync";       // sync | async (backend = "mpi" only)
  int async_max_staleness = 10;        // async: mix a neighbour's value at most this many iterations old
  int checkpoint_every = 0;            // K: checkpoint every K iterations (0: off)
  int checkpoint_keep = 2;             // newest checkpoints kept per agent (0: all)
};

// Thrown for every bad configuration; what() names the key (or file) and the problem.
struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Parse a TOML file (empty path: defaults only), then apply `overrides`
// ("key=value", full dotted key or its documented short alias), then validate.
RunConfig load_config(const std::string& path, const std::vector<std::string>& overrides);
// Same from TOML text (tests, policy files that embed their config).
RunConfig parse_config(const std::string& toml_text, const std::string& source_name,
                       const std::vector<std::string>& overrides);

// [env] keys belong to tasks (env/registry.hpp): only the chosen task's keys
// may be given (another task's key is an error naming the task it belongs to),
// and the resolved config holds every key of the chosen task.

// For sweeps, whose base config may set one task's keys while a run picks
// another task: the task `overrides` choose (their last env.name, else the
// default), and whether override "key=value" sets an [env] key that task
// `task_name` does not have. Unknown keys are ConfigErrors.
std::string task_chosen_by(const std::vector<std::string>& overrides);
bool is_option_of_other_task(const std::string& override_text, const std::string& task_name);
// The same for learners: the algorithm the overrides choose (last wins; default
// "depaint"), and whether "key=value" is a key of another learner ([cmix] on a
// DePAint run; [depaint] keys other than horizon, gamma, peak_penalty on CMIX).
std::string algorithm_chosen_by(const std::vector<std::string>& overrides);
bool is_option_of_other_algorithm(const std::string& override_text, const std::string& algorithm);

// The resolved configuration as TOML, every key present (of [env], the chosen task's); parse_config(to_toml(c)) == c.
std::string to_toml(const RunConfig& config);

// Keys whose values differ, each as "section.key (value in a vs value in b)", in key order.
std::vector<std::string> differing_keys(const RunConfig& a, const RunConfig& b);

// One row per key: full key, short alias (or empty), type, default, meaning. For docs and --help.
struct KeyDoc {
  std::string key, alias, type, default_value, meaning;
};
std::vector<KeyDoc> config_reference();

}  // namespace depaint::io
