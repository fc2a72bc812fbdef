// Learners describe themselves, as tasks do (env/registry.hpp): each learner's
// own file declares a LearnerSpec (its name, the facts the trainer and the
// tools rely on, its [<name>] config keys with defaults, ranges and meanings,
// its factory, initial team, evaluation and memory model); the registry maps
// `algorithm = "..."` to it. Built-in learners are listed once in learners.cpp
// (one line each); anything else (a test's learner) calls register_learner.
// Nothing outside a learner's own files compares algorithm names.
#pragma once

#include <any>
#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <span>
#include <string>
#include <string_view>
#include <typeinfo>
#include <utility>
#include <variant>
#include <vector>

#include "algo/figures.hpp"
#include "algo/problem.hpp"
#include "comm/communicator.hpp"
#include "env/task.hpp"

namespace depaint::algo {

class TeamPolicy;  // algo/team_policy.hpp

// What the trainer (src/run) needs of a learning algorithm.
class Learner {
 public:
  virtual ~Learner() = default;

  // Iteration 0 (DePAint: Algorithm 1's initialisation and first update).
  virtual IterationStats initialise() = 0;
  // Iterations 1, 2, ...
  virtual IterationStats iterate() = 0;
  virtual int iterations_done() const = 0;

  virtual int num_agents() const = 0;
  // Agents whose state this process holds (all of them, or one per MPI rank).
  virtual const std::vector<int>& local_agents() const = 0;

  // The policy to act with: layer sizes of one member's network, and the k-th
  // local agent's copy of the whole team's parameters (n x that network's
  // parameter count): what policy.bin stores.
  virtual std::vector<int> member_layer_sizes() const = 0;
  virtual std::vector<float> policy_copy(int local_index) const = 0;

  // The k-th local agent's own figures of the last iteration (per-agent logs that need no gather).
  virtual AgentFigures own_figures(int local_index) const = 0;

  // Checkpoints (LearnerSpec::checkpoints): the complete state of the k-th local
  // agent after its last iteration; restoring every local agent and iterating
  // continues bit for bit.
  virtual std::string save_agent_state(int local_index) const;
  virtual void load_agent_state(int local_index, std::string_view bytes);
};

// A learner's own options struct (DepaintOptions, CmixOptions, a test's), held
// by value so the config and the trainer can carry it without knowing its type.
class LearnerOptions {
 public:
  LearnerOptions() = default;
  template <class O>
  explicit LearnerOptions(O options) : value_(std::move(options)) {}
  bool empty() const { return !value_.has_value(); }
  // The options as their learner's type; std::logic_error for another type.
  template <class O>
  const O& as() const {
    if (const O* o = std::any_cast<O>(&value_)) return *o;
    throw_wrong_type(typeid(O));
  }
  template <class O>
  O& as() {
    if (O* o = std::any_cast<O>(&value_)) return *o;
    throw_wrong_type(typeid(O));
  }

 private:
  [[noreturn]] void throw_wrong_type(const std::type_info& wanted) const;
  std::any value_;
};

// One [<learner>] key's value; its alternative is the key's type (string: one of the key's words).
using LearnerValue = std::variant<int, double, bool, std::string>;

// One [<learner>] config key: described once, in the learner's file, bound to a
// field of its options struct (the default is that field's default).
struct LearnerOption {
  std::string key;                   // leaf under [<learner>], e.g. "batch"; its --set alias when unique
  std::string meaning;               // one line, for config-keys, docs/config.md and the resolved config's comments
  env::OptionRange range;            // numbers only
  std::vector<std::string> choices;  // words of a string key
  std::function<LearnerValue(const LearnerOptions&)> get;
  std::function<void(LearnerOptions&, const LearnerValue&)> set;
};

template <class O>
LearnerOption int_option(std::string key, int O::*field, env::OptionRange range, std::string meaning) {
  return {std::move(key),
          std::move(meaning),
          range,
          {},
          [field](const LearnerOptions& o) -> LearnerValue { return o.as<O>().*field; },
          [field](LearnerOptions& o, const LearnerValue& v) { o.as<O>().*field = std::get<int>(v); }};
}
template <class O>
LearnerOption float_option(std::string key, double O::*field, env::OptionRange range, std::string meaning) {
  return {std::move(key),
          std::move(meaning),
          range,
          {},
          [field](const LearnerOptions& o) -> LearnerValue { return o.as<O>().*field; },
          [field](LearnerOptions& o, const LearnerValue& v) { o.as<O>().*field = std::get<double>(v); }};
}
template <class O>
LearnerOption bool_option(std::string key, bool O::*field, std::string meaning) {
  return {std::move(key),
          std::move(meaning),
          {},
          {},
          [field](const LearnerOptions& o) -> LearnerValue { return o.as<O>().*field; },
          [field](LearnerOptions& o, const LearnerValue& v) { o.as<O>().*field = std::get<bool>(v); }};
}
// A field of any type spelled as one of a few words (an enum, or a bool with two names).
template <class O, class E>
LearnerOption word_option(std::string key, E O::*field, std::vector<std::pair<std::string, E>> words,
                          std::string meaning) {
  std::vector<std::string> choices;
  for (const auto& w : words) choices.push_back(w.first);
  return {std::move(key),
          std::move(meaning),
          {},
          std::move(choices),
          [field, words](const LearnerOptions& o) -> LearnerValue {
            for (const auto& w : words)
              if (w.second == o.as<O>().*field) return w.first;
            return words.front().first;
          },
          [field, words](LearnerOptions& o, const LearnerValue& v) {
            for (const auto& w : words)
              if (w.first == std::get<std::string>(v)) o.as<O>().*field = w.second;
          }};
}

// Everything a learner is built from (io::RunConfig's learning part).
struct LearnerSettings {
  std::string algorithm;    // the spec's name
  ProblemSettings problem;  // shared by every learner
  LearnerOptions options;   // the learner's own, complete ([<algorithm>] keys)
  env::TaskConfig task;
};

// How a saved team chooses its actions at evaluation and recording.
enum class ActionRule {
  kSample,        // draw from each member's action distribution
  kMostProbable,  // each member's most probable action (lowest index on a tie)
  kGreedy,        // each member's best action by its own value estimates (no distribution)
};

// One of the dominant buffers of a training run: its size and the keys that make it big.
struct MemoryTerm {
  std::string what;  // e.g. "DePAint rollouts (agents x agents x batch x horizon x state floats)"
  std::string keys;  // e.g. "depaint.batch, horizon, env.agents"
  double bytes = 0;
};

struct LearnerSpec {
  std::string name;   // algorithm = "<name>"; its keys live in the [<name>] section
  std::string label;  // for people: plot titles, messages

  // Declared facts.
  bool needs_communicator = false;  // decentralized: agents exchange through a comm::Communicator;
                                    // false: one centralized learner, built without one
  bool runs_under_mpi = false;      // backend = "mpi" can run it (one agent per process)
  bool checkpoints = false;         // Learner::save/load_agent_state: checkpoint_every and --resume
  bool link_model = false;          // trains under the unreliable-link model (link_drop_rate, ...)
  bool local_observations = false;  // member i reads its own slice of the state (env::TaskShape), not all of it
  // How its saved team acts at evaluation: sampled or most probable (chosen by the
  // key `action_key`, words "sample" | "mode"), or greedily (`action_key` empty).
  std::string action_key;

  std::vector<LearnerOption> options;
  std::function<LearnerOptions()> default_options;
  // Checks across keys, given complete in-range options; throws std::invalid_argument naming the key.
  std::function<void(const LearnerSettings&)> check;
  // Refuses a --resume whose changed settings (`resumed`, from `own`) would not give what a
  // direct run of them gives; throws std::invalid_argument naming the keys. Null: no such limit.
  std::function<void(const LearnerSettings& own, const LearnerSettings& resumed)> check_resume;

  // `comm` is null for learners that do not need one.
  std::function<std::unique_ptr<Learner>(const LearnerSettings&, comm::Communicator* comm)> make;
  // One member's network as this learner builds it for these settings (what
  // Learner::member_layer_sizes returns, without building the learner).
  std::function<std::vector<int>(const LearnerSettings&)> member_layer_sizes;
  // The team before any training (policy.bin layout: one copy per agent), as the learner starts from for this seed.
  std::function<std::vector<std::vector<float>>(const LearnerSettings&)> initial_team;
  // A saved team (policy.bin layout, which must outlive it) acting by `rule` with draws
  // from `rng` (algo/team_policy.hpp); std::invalid_argument when it does not fit the task.
  std::function<std::unique_ptr<TeamPolicy>(const LearnerSettings&, std::span<const std::vector<float>> thetas,
                                            ActionRule rule, std::mt19937_64& rng)>
      team_policy;
  // The dominant buffers of training (every agent in one process), computed in double.
  std::function<std::vector<MemoryTerm>(const LearnerSettings&)> memory;
  // Its keys that size a member's network (member_layer_sizes), e.g. "cmix.hidden"; "" when
  // none does. The evaluation's workspaces (one per member and copy) grow with them.
  std::string member_size_keys;
  // Environment steps the metrics count per iteration (the budget a sweep can match across learners).
  std::function<double(const LearnerSettings&)> env_steps_per_iteration;
  // A sweep with match_budget gives this learner's runs the iterations whose env steps
  // equal those of learner `budget_of` at the same `iterations` ("": runs as set).
  std::string budget_of;

  const LearnerOption* option(const std::string& key) const;  // nullptr when there is no such key
  // The action rule of a saved team with these settings.
  ActionRule action_rule(const LearnerSettings& settings) const;
};

// Add a learner. Throws std::logic_error when the name is taken or the spec lacks a part.
void register_learner(LearnerSpec spec);
// The registered learner; std::invalid_argument naming `algorithm` and the known names otherwise.
const LearnerSpec& find_learner(const std::string& algorithm);
// Every registered learner, built-ins first, in registration order.
std::vector<std::string> learner_names();
// The learner of a config that names none: the first built-in (DePAint).
const std::string& default_learner();

// The settings of learner `algorithm` at its defaults (every key of its section).
LearnerSettings default_settings(const std::string& algorithm);

// For the specs' own files: the shortest text that reads back as v (defaults in messages and
// docs), and the parameters of an MLP with these layer sizes, weights and biases (memory models).
std::string shortest_text(double v);
double mlp_params(const std::vector<int>& layer_sizes);

}  // namespace depaint::algo
