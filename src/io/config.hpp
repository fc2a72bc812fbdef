// The run configuration: one TOML file, every key known, typed and range-checked.
// Unknown keys, wrong types and out-of-range values are errors that name the key.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "algo/learner.hpp"
#include "algo/problem.hpp"
#include "env/task.hpp"

namespace depaint::io {

struct RunConfig {
  RunConfig();
  std::string algorithm;               // a registered learner (algo/learner.hpp); default: the first built-in
  std::string topology = "ring";       // ring | dense | bipartite | file:PATH | matrix:PATH
  std::string backend = "in_process";  // in_process | mpi
  env::TaskConfig task;
  algo::ProblemSettings problem;     // iterations, horizon, gamma, peak_penalty, seed, threads
  algo::LearnerOptions learner;      // the chosen learner's own options ([<algorithm>] keys), complete
  int eval_episodes = 100;           // episodes of the final evaluation in train
  double comm_timeout_seconds = 60;  // mpi: wait for a neighbour at most this long
  double comm_spin_seconds = 0.01;   // mpi: a wait yields the core between polls this long, then sleeps
  // Unreliable links (comm/link_model.hpp, docs/mpi.md); all 0: reliable links, today's numbers.
  double link_drop_rate = 0;                   // each message lost with this probability
  int link_delay = 0;                          // messages arrive this many iterations late
  double link_delay_seconds = 0;               // mpi: hold each message this long at the sender (wall clock)
  double straggler_rate = 0;                   // an agent skips an iteration with this probability
  int straggler_count = 0;                     // only agents 0..count-1 straggle (0: every agent)
  double edge_down_rate = 0;                   // an edge is down for an iteration with this probability
  std::string lossy_tracking = "running_sum";  // running_sum | naive: the tracking round under losses
  std::string mpi_mode = "sync";               // sync | async (backend = "mpi" only)
  int async_max_staleness = 10;                // async: mix a neighbour's value at most this many iterations old
  int checkpoint_every = 0;                    // K: checkpoint every K iterations (0: off)
  int checkpoint_keep = 2;                     // newest checkpoints kept per agent (0: all)

  // Switch to learner `name` with its default options.
  void choose_learner(const std::string& name);
  const algo::LearnerSpec& learner_spec() const { return algo::find_learner(algorithm); }
  // What the learner is built from.
  algo::LearnerSettings learner_settings() const { return {algorithm, problem, learner, task}; }
  // The chosen learner's options as its type (tests and the learner's own code).
  template <class O>
  const O& options() const {
    return learner.as<O>();
  }
  template <class O>
  O& options() {
    return learner.as<O>();
  }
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
// The same for learners: the algorithm the overrides choose (last wins; default:
// the first built-in), and whether "key=value" is a key of another learner than
// `algorithm` (a key of its [<learner>] section; "": of any learner).
std::string algorithm_chosen_by(const std::vector<std::string>& overrides);
bool is_option_of_other_algorithm(const std::string& override_text, const std::string& algorithm);

// The `algorithm` a config's TOML text names (the default when it names none),
// without resolving the rest (whose task may not be registered in this process).
std::string algorithm_in(const std::string& toml_text);
// The [env] section of a config's TOML text as written (env.name, then each key with its TOML
// type: integer, float, boolean or string), checked against no task, for a saved config whose
// task this process may not have. An empty name when it names none or the text is not TOML.
env::TaskConfig saved_task_in(const std::string& toml_text);

// Whether a config file may hold `key` (a full dotted key in its canonical place,
// or a problem key in a learner's section, where older files have it), alone or
// after team_size.N. (a value for one team size, docs/config.md).
bool is_file_key(const std::string& key);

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
