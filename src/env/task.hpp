// The one interface every task implements: B independent copies of a
// multi-agent particle-world task, stepped together (EnvPool-style batching).
//
// Layout: everything per (copy, agent) is a flat row-major array of B x n
// (index b * n + i), everything per copy is an array of B. The global state of
// copy b is written as column b of a (state_dim x B) column-major float matrix,
// which is exactly what the networks consume (one sample per column).
#pragma once

#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <Eigen/Core>

#include "env/particle_world.hpp"

namespace depaint::env {

// A number a task reports per copy and step for logging only (nothing learns
// from it), e.g. predator-prey's captures. The learners log its per-episode
// sum, averaged over the episodes, as the column `column`.
struct StepFigure {
  std::string name;     // per step: the key in rollout files and Python infos ("capture_count")
  std::string column;   // per episode: the metrics.csv / summary.json / eval key ("capture_rate")
  std::string meaning;  // of the column ("captures per episode")
  bool operator==(const StepFigure&) const = default;
};
// Index of the figure called `name` in `figures`, or -1.
inline int figure_index(const std::vector<StepFigure>& figures, std::string_view name) {
  for (std::size_t f = 0; f < figures.size(); ++f)
    if (figures[f].name == name) return static_cast<int>(f);
  return -1;
}

// What a step produces, for all B copies at once. Sized by the task; reused
// every step so the hot loop does not allocate.
struct StepOutput {
  std::vector<double> reward;              // B x n: R_i (private to agent i)
  std::vector<double> utility;             // B x n: C_i, long-term utility, before the peak penalty
  std::vector<double> peak_margin;         // B x n: K_i, instantaneous utility; violated when K_i < k_i
  std::vector<std::uint8_t> agent_done;    // B x n: agent i reached its goal (termination)
  std::vector<std::uint8_t> episode_done;  // B: copy ended (all agents done); truncation at H is the caller's
  std::vector<double> figures;             // B x F: the task's step figures (BatchedTask::step_figures) this step
  void resize(int num_envs, int num_agents, int num_figures = 0);
};

// What a step's reward R_i pays (env.reward_mode of the particle tasks,
// docs/config.md): dense, the task's own shaped reward; sparse, only on
// reaching (the task says what that is); delayed, the episode's summed dense
// reward at its last step and 0 before (env::EpisodeStepper applies it, since
// only the caller knows where an episode ends).
enum class RewardMode { kDense, kSparse, kDelayed };

// Per-agent constraint data. Private to agent i: only agent i's learner reads entry i.
struct AgentConstraint {
  bool has_average = true;          // false: no teammate to keep distance from (C_i = 0, c_i = 0)
  double average_threshold = 10.0;  // c_i: J_i^C >= c_i
  double peak_threshold = 0.0;      // k_i: K_i >= k_i
};

// What a rollout file says about a task besides its steps: every moving body
// (learners first), the static landmarks, the goal and walls, the physics.
struct BodyView {
  std::string type;  // "agent", "predator", "prey", ...
  double size = 0;   // radius
  bool learner = true;
  double mass = 1;       // F = m a
  double accel = 0;      // force scale of its action (the particle world's "sensitivity"); 0: no action
  double max_speed = 0;  // speed clamp after each step; 0: none
};
struct TaskView {
  std::vector<BodyView> bodies;
  std::vector<double> landmark_sizes;  // in the order of WorldSnapshot::landmarks
  std::vector<int> landmark_owner;     // per landmark: the learner whose goal it is, -1: nobody's (empty: nobody's)
  std::vector<std::uint8_t> landmark_hazard;  // per landmark: 1 = a hazard region of its size's radius (empty: none is)
  double goal_radius = 0;                     // an agent is done within this of its landmark (0: no goal)
  double box = 1;                             // peak constraint: |x|, |y| <= box
  double prey_wall = 0;  // bodies that are not learners keep to |x|, |y| <= prey_wall (0: no inner wall)
  PhysicsConstants physics;
};

// What a task can do besides training, declared as facts: callers check them
// before asking (a rollout of a task without `rollouts` is refused naming the
// task) instead of calling and catching.
struct TaskCapabilities {
  bool checkpoints = false;  // save_state / load_state: checkpoint_every and --resume
  bool rollouts = false;     // view / snapshot: rollout files, pictures, the Python render()
  bool operator==(const TaskCapabilities&) const = default;
};

class BatchedTask {
 public:
  virtual ~BatchedTask() = default;

  virtual std::string name() const = 0;
  virtual int num_agents() const = 0;  // n: agents in the learning team
  virtual int num_envs() const = 0;    // B
  virtual int state_dim() const = 0;   // size of the global state (4n for both paper tasks)
  virtual const AgentConstraint& constraint(int agent) const = 0;
  // Short type label per agent ("agent", "predator", "prey") for per-type logs.
  virtual std::string agent_type(int agent) const = 0;
  // The figures StepOutput::figures holds, in its order (the TaskShape's step_figures); default none.
  virtual const std::vector<StepFigure>& step_figures() const;
  // What its reward pays (sparse is applied by the task, delayed by env::EpisodeStepper).
  virtual RewardMode reward_mode() const { return RewardMode::kDense; }

  // What this task supports beyond reset/observe/step (the TaskShape of its spec says the same).
  virtual TaskCapabilities capabilities() const { return {}; }

  // Redraw the start state of every copy from that copy's own random stream.
  virtual void reset() = 0;
  // Write the global state of every copy: column b of `states` (state_dim x B).
  virtual void observe(Eigen::Ref<Eigen::MatrixXf> states) const = 0;
  // Advance every copy one step. `actions` is B x n row-major, entries in
  // [0, TaskShape::num_actions). Copies whose episode already ended are stepped anyway
  // (the caller masks them); this keeps the loop branch-free.
  virtual void step(const int* actions, StepOutput& out) = 0;

  // Checkpoints (capabilities().checkpoints): everything reset/step can change
  // (random streams, world state) as bytes, and back. Called on a task without
  // the capability they are a std::logic_error (a caller that did not check).
  virtual std::string save_state() const {
    throw std::logic_error(name() + ": checkpoints are not supported by this task");
  }
  virtual void load_state(std::string_view /*bytes*/) {
    throw std::logic_error(name() + ": checkpoints are not supported by this task");
  }

  // Rollout files (capabilities().rollouts): the task's fixed description, and
  // copy b's world now; without the capability a std::logic_error, as above.
  virtual TaskView view() const { throw std::logic_error(name() + ": rollouts are not supported by this task"); }
  virtual void snapshot(int /*b*/, WorldSnapshot& /*out*/) const {
    throw std::logic_error(name() + ": rollouts are not supported by this task");
  }
};

// The value of one task option ([env] key): its type is the option's type.
using OptionValue = std::variant<int, double, bool, std::string>;
std::string option_text(const OptionValue& value);  // 3, 0.25, true, "dense" (shortest exact spelling)

// A numeric interval of allowed values; infinite ends are open.
struct OptionRange {
  double lo = -HUGE_VAL, hi = HUGE_VAL;
  bool lo_open = true, hi_open = true;
  bool contains(double v) const { return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi); }
  bool unbounded() const { return std::isinf(lo) && std::isinf(hi); }
};
inline OptionRange at_least(double lo) { return {lo, HUGE_VAL, false, true}; }
inline OptionRange above(double lo) { return {lo, HUGE_VAL, true, true}; }
inline OptionRange closed(double lo, double hi) { return {lo, hi, false, false}; }
inline OptionRange half_open_above(double lo, double hi) { return {lo, hi, true, false}; }  // (lo, hi]

// A task's options by key (the leaf under [env]). Only what was given is held;
// the task's spec supplies the defaults (see TaskSpec::complete in registry.hpp).
class TaskOptions {
 public:
  void set(const std::string& key, OptionValue value) { values_[key] = value; }
  bool has(const std::string& key) const { return values_.count(key) != 0; }
  // Typed reads; a missing key or another type is a std::invalid_argument naming env.KEY.
  int integer(const std::string& key) const;
  double number(const std::string& key) const;  // an int value reads as a double too
  bool boolean(const std::string& key) const;
  const std::string& text(const std::string& key) const;
  const OptionValue& value(const std::string& key) const;
  const std::map<std::string, OptionValue>& values() const { return values_; }
  bool operator==(const TaskOptions&) const = default;

 private:
  std::map<std::string, OptionValue> values_;
};

// Everything that fixes a task (MuJoCo's "model": what a step never changes):
// the task's name and its own options.
struct TaskConfig {
  std::string name = "cooperative_navigation";  // a registered task (env/registry.hpp)
  TaskOptions options;
  TaskConfig& set(const std::string& key, OptionValue value) {
    options.set(key, value);
    return *this;
  }
  bool operator==(const TaskConfig&) const = default;
};

// Rows offset .. offset + size - 1 of the global state: what one learner
// observes on its own (a learner of local observations reads only these).
struct ObservationSlice {
  int offset = 0;
  int size = 0;
  bool operator==(const ObservationSlice&) const = default;
};

// What the learners need to know of a task before building one: its layout.
struct TaskShape {
  int num_agents = 0;  // learners
  int state_dim = 0;
  std::vector<std::string> agent_types;  // per learner, as BatchedTask::agent_type
  std::vector<StepFigure> step_figures;  // as BatchedTask::step_figures
  int num_actions = 0;                   // every learner picks one of [0, num_actions) per step
  // Per learner (n entries), its own slice of the state; empty: the task declares none.
  std::vector<ObservationSlice> local_observation;
  TaskCapabilities capabilities;  // as BatchedTask::capabilities
};

// Build B copies of the configured task. Copy b of agent-environment `stream`
// draws from a generator seeded by (seed, stream, b), so any agent's
// environment is reproducible on its own (the MPI backend relies on this).
// Options missing from `config` take the task's defaults; bad options (unknown
// task or key, out of range, cross-key checks) are std::invalid_argument naming the key.
std::unique_ptr<BatchedTask> make_task(const TaskConfig& config, int num_envs, std::uint64_t seed,
                                       std::uint64_t stream);
// The same task's sizes and agent types, without building a world. A shape
// without actions, or with a slice outside the state, is a std::logic_error
// naming the task (and the agent).
TaskShape task_shape(const TaskConfig& config);

}  // namespace depaint::env
