// Cooperative navigation (the paper's task; keys: docs/config.md): n agents, n
// landmarks, landmark i belongs to agent i. A particle scenario
// (env/particle_scenario.hpp): entities 0..n-1 are the agents, n..2n-1 the landmarks.
#pragma once

#include <array>
#include <cstdint>

#include "env/particle_scenario.hpp"
#include "env/registry.hpp"

namespace depaint::env {

// Its options ([env] agents, observe_velocity, observe_nearest_agent, box, average_threshold,
// peak_threshold), sizes and factory.
TaskSpec cooperative_navigation_spec();

class CooperativeNavigation : public ParticleScenario {
 public:
  static constexpr double kAgentSize = 0.15;
  static constexpr double kLandmarkSize = 0.05;    // MPE's value; landmarks never collide
  static constexpr double kGoalRadius = 0.15;      // agent done when |p_i - l_i| < this
  static constexpr double kMinLandmarkGap = 0.25;  // reset: |l_i - p_i| >= this

  // Reads the options of cooperative_navigation_spec (missing ones take their
  // defaults). Throws std::invalid_argument for agents < 1 or num_envs < 1
  // (make_task and the config also refuse a single agent; tests build one). Resets every copy.
  CooperativeNavigation(const TaskConfig& config, int num_envs, std::uint64_t seed, std::uint64_t stream);

  std::array<double, 2> agent_position(int b, int i) const { return entity_position(b, agent(i, "agent")); }
  std::array<double, 2> agent_velocity(int b, int i) const { return entity_velocity(b, agent(i, "agent")); }
  std::array<double, 2> landmark_position(int b, int i) const { return entity_position(b, n_ + agent(i, "landmark")); }
  void set_agent(int b, int i, double x, double y, double vx = 0.0, double vy = 0.0) {
    set_entity(b, agent(i, "set_agent"), x, y, vx, vy);
  }
  void set_landmark(int b, int i, double x, double y) { set_entity(b, n_ + agent(i, "set_landmark"), x, y); }

 private:
  CooperativeNavigation(const TaskOptions& complete_options, int num_envs, std::uint64_t seed, std::uint64_t stream);
  int agent(int i, const char* who) const;  // i, or std::out_of_range
  void reset_copy(int b, std::mt19937_64& rng) override;
  void observe_copy(int b, float* column) const override;
  void measure_copy(int b, const CopyMeasures& out) const override;
  void sparse_reward_copy(int b, double* reward) const override;
  void describe(TaskView& view) const override;

  int n_;
  int stride_;     // floats per agent in the state: 4 (the spec's), + 2 with observe_velocity, + 2 with
                   // observe_nearest_agent
  bool velocity_;  // observe_velocity: rows s i + 4, s i + 5 hold agent i's velocity
  bool nearest_;   // observe_nearest_agent: the last two rows of agent i's slice, its nearest other agent's offset
};

}  // namespace depaint::env
