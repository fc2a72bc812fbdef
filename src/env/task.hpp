// The one interface every task implements: B independent copies of a
// multi-agent particle-world task, stepped together (EnvPool-style batching).
//
// Layout: everything per (copy, agent) is a flat row-major array of B x n
// (index b * n + i), everything per copy is an array of B. The global state of
// copy b is written as column b of a (state_dim x B) column-major float matrix,
// which is exactly what the networks consume (one sample per column).
#pragma once

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

namespace depaint::env {

inline constexpr int kNumActions = 5;  // 0:-x 1:+x 2:-y 3:+y 4:none

// What a step produces, for all B copies at once. Sized by the task; reused
// every step so the hot loop does not allocate.
struct StepOutput {
  std::vector<double> reward;       // B x n: R_i (private to agent i)
  std::vector<double> utility;      // B x n: C_i, long-term utility, before the peak penalty
  std::vector<double> peak_margin;  // B x n: K_i, instantaneous utility; violated when K_i < k_i
  std::vector<std::uint8_t> agent_done;  // B x n: agent i reached its goal (termination)
  std::vector<std::uint8_t> episode_done;  // B: copy ended (all agents done); truncation at H is the caller's
  // Shared quantity for logging only (predator-prey).
  std::vector<double> capture_count;  // B: predator-prey collisions this step (always sized B; 0 for tasks without captures)
  void resize(int num_envs, int num_agents);
};

// Per-agent constraint data. Private to agent i: only agent i's learner reads entry i.
struct AgentConstraint {
  bool has_average = true;   // false: no teammate to keep distance from (C_i = 0, c_i = 0)
  double average_threshold = 10.0;  // c_i: J_i^C >= c_i
  double peak_threshold = 0.0;      // k_i: K_i >= k_i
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
  // True for tasks whose StepOutput::capture_count means something (predator-prey):
  // the learners then log a `capture_rate` column (captures per episode).
  virtual bool has_captures() const { return false; }

  // Redraw the start state of every copy from that copy's own random stream.
  virtual void reset() = 0;
  // Write the global state of every copy: column b of `states` (state_dim x B).
  virtual void observe(Eigen::Ref<Eigen::MatrixXf> states) const = 0;
  // Advance every copy one step. `actions` is B x n row-major, entries in
  // [0, kNumActions). Copies whose episode already ended are stepped anyway
  // (the caller masks them); this keeps the loop branch-free.
  virtual void step(const int* actions, StepOutput& out) = 0;

  // Checkpoints: everything reset/step can change (random streams, world state)
  // as bytes, and back. Tasks without support keep these defaults.
  virtual std::string save_state() const {
    throw std::logic_error(name() + ": checkpoints are not supported by this task");
  }
  virtual void load_state(std::string_view /*bytes*/) {
    throw std::logic_error(name() + ": checkpoints are not supported by this task");
  }
};

// Everything that fixes a task (MuJoCo's "model": what a step never changes).
struct TaskConfig {
  std::string name = "cooperative_navigation";  // or "predator_prey"
  int num_agents = 3;        // cooperative navigation: n agents and n landmarks
  int predators = 1;         // predator-prey only
  int prey = 1;              // predator-prey only
  bool scripted_prey = false;  // predator-prey: prey flee and are not learners
  double scripted_prey_inset = 0.0;  // predator-prey: scripted prey keep to [-(box - inset), box - inset]^2
  double pursuit_shaping = 0.0;  // predator-prey: predator reward -= this x distance to nearest prey
  double box = 1.0;          // bounding box [-box, box]^2 of the peak constraint
  double average_threshold = 10.0;  // c_i for every agent with an average constraint
  double peak_threshold = 0.0;      // k_i
};

// Build B copies of the configured task. Copy b of agent-environment `stream`
// draws from a generator seeded by (seed, stream, b), so any agent's
// environment is reproducible on its own (the MPI backend relies on this).
std::unique_ptr<BatchedTask> make_task(const TaskConfig& config, int num_envs,
                                       std::uint64_t seed, std::uint64_t stream);

}  // namespace depaint::env
