// The particle scenario base (PettingZoo MPE's World + a short scenario): one
// implementation of what every particle-world task does the same way (model
// set-up checks, batched reset, observe and measure loops, scripted-body steps,
// checkpoints, rollout views, setters). A scenario supplies only its bodies
// (init), its reset of one copy, its observation of one copy, its measures of
// one copy and, when some bodies are scripted, their forces.
//
// Entity order: the learners' bodies first (0 .. learners-1), then scripted
// bodies (learners .. moving-1, force-driven by the scenario), then static
// landmarks (moving .. num_entities-1). A snapshot shows the moving bodies as
// bodies and the rest as landmarks.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "env/particle_world.hpp"
#include "env/task.hpp"

namespace depaint::env {

// Where a scenario writes copy b's measures: n entries each (n learners), plus the copy's own.
struct CopyMeasures {
  double* reward;            // n: R_i
  double* utility;           // n: C_i
  double* peak_margin;       // n: K_i
  std::uint8_t* agent_done;  // n
  std::uint8_t& episode_done;
  double* figures;  // F: the copy's step figures this step, in the order of Bodies::figures (0 unless written)
};

class ParticleScenario : public BatchedTask {
 public:
  static constexpr TaskCapabilities kCapabilities{.checkpoints = true, .rollouts = true};

  std::string name() const override { return name_; }
  int num_agents() const override { return learners_; }
  int num_envs() const override { return data_.num_envs; }
  int state_dim() const override { return state_dim_; }
  const AgentConstraint& constraint(int agent) const override;
  std::string agent_type(int agent) const override;
  TaskCapabilities capabilities() const override { return kCapabilities; }
  RewardMode reward_mode() const override { return reward_mode_; }
  const std::vector<StepFigure>& step_figures() const override { return figures_; }

  void reset() override;
  void observe(Eigen::Ref<Eigen::MatrixXf> states) const override;
  // `actions` is B x num_agents(); scripted bodies take their force from scripted_force.
  void step(const int* actions, StepOutput& out) override;
  std::string save_state() const override;
  void load_state(std::string_view bytes) override;
  TaskView view() const override;
  void snapshot(int b, WorldSnapshot& out) const override;

  // --- Beyond BatchedTask: state access for tests and rollouts. ---
  // Redraw copy b only (continues b's random stream).
  void reset_env(int b);
  // Rewards, utilities, margins and terminations of the current state (what
  // step reports after moving). Resizes `out` only when its sizes are not B x n.
  void measure(StepOutput& out) const;

  const WorldModel& world_model() const { return model_; }
  WorldData& world_data() { return data_; }
  const WorldData& world_data() const { return data_; }
  // Any entity of copy b (bodies and landmarks); out of range is std::out_of_range.
  std::array<double, 2> entity_position(int b, int entity) const;
  std::array<double, 2> entity_velocity(int b, int entity) const;
  void set_entity(int b, int entity, double x, double y, double vx = 0.0, double vy = 0.0);
  // Copy b's generator (copy it to snapshot, assign to restore).
  std::mt19937_64& generator(int b) { return rng_[static_cast<std::size_t>(b)]; }

 protected:
  // What a scenario declares once, in its constructor (then it calls reset()).
  struct Bodies {
    WorldModel model;                          // every entity; num_agents = moving (force-driven) bodies
    int learners = 0;                          // n <= model.num_agents
    std::vector<std::string> types;            // per moving body: "agent", "predator", ...
    std::vector<AgentConstraint> constraints;  // per learner
    int state_dim = 0;
    double box = 1;                               // the peak constraint's half-width
    RewardMode reward_mode = RewardMode::kDense;  // env.reward_mode
    std::vector<StepFigure> figures;              // the task's step figures (its TaskShape's)
    // save_state's leading integers (the scenario's sizes) and what they count, for the mismatch error.
    std::vector<std::int32_t> state_sizes;
    std::vector<std::string> state_size_names;
  };
  ParticleScenario(std::string name, int num_envs, std::uint64_t seed, std::uint64_t stream);
  void init(Bodies bodies);

  // One copy: draw its start from `rng` (positions and velocities of every entity).
  virtual void reset_copy(int b, std::mt19937_64& rng) = 0;
  // One copy: write its global state into `column` (state_dim floats).
  virtual void observe_copy(int b, float* column) const = 0;
  // One copy: its measures after a step (the dense reward).
  virtual void measure_copy(int b, const CopyMeasures& out) const = 0;
  // One copy, with reward_mode = sparse: overwrite the n rewards with what reaching pays.
  virtual void sparse_reward_copy(int b, double* reward) const = 0;
  // Scripted body `body` (learners <= body < moving) of copy b: its force now, from
  // the positions before the step. Called only when the scenario has scripted bodies.
  virtual std::array<double, 2> scripted_force(int /*b*/, int /*body*/) const { return {0.0, 0.0}; }
  // After the physics step of every copy, for scenarios that confine scripted bodies.
  virtual void after_scripted_step(int /*b*/) {}
  // After measuring a step, copy b's own changes that the measures must not see
  // until the next step (a reached goal moves, a remembered distance updates).
  virtual void advance_copy(int /*b*/, std::mt19937_64& /*rng*/) {}
  // What the rollout view adds beyond bodies, landmark sizes, box and physics.
  virtual void describe(TaskView& /*view*/) const {}

  // Hot-loop access (no checks): entity e of copy b, x then y.
  double* pos(int b, int e) { return &data_.pos[at(b, e)]; }
  const double* pos(int b, int e) const { return &data_.pos[at(b, e)]; }
  double* vel(int b, int e) { return &data_.vel[at(b, e)]; }
  const double* vel(int b, int e) const { return &data_.vel[at(b, e)]; }
  std::size_t at(int b, int e) const { return (static_cast<std::size_t>(b) * model_.num_entities + e) * 2; }
  double box() const { return box_; }
  int moving() const { return model_.num_agents; }

  WorldModel model_;
  WorldData data_;
  // A scenario's per-copy data beyond positions and velocities that steps change
  // (its layout is the scenario's); saved in checkpoints when not empty.
  std::vector<double> memory_;

 private:
  void check_entity(int b, int entity, const char* who) const;

  std::string name_;
  int learners_ = 0, state_dim_ = 0;
  double box_ = 1;
  RewardMode reward_mode_ = RewardMode::kDense;
  std::vector<std::string> types_;
  std::vector<AgentConstraint> constraints_;
  std::vector<StepFigure> figures_;
  std::vector<std::int32_t> state_sizes_;
  std::vector<std::string> state_size_names_;
  std::vector<std::mt19937_64> rng_;
  std::vector<double> forces_;  // scripted steps: B x moving x 2 scratch
};

// Euclidean distance between two 2-vectors.
inline double distance(const double* p, const double* q) {
  const double dx = p[0] - q[0], dy = p[1] - q[1];
  return std::sqrt(dx * dx + dy * dy);
}

}  // namespace depaint::env
