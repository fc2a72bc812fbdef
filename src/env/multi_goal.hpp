// Multi-goal navigation with hazards (docs/multi_goal.md; after Safety-Gymnasium's
// multi-agent goal tasks): n agents, each with its own goal landmark that moves
// when reached, and H circular hazard regions that cost an agent every step
// inside one. A particle scenario: entities 0..n-1 are the agents, n..2n-1 the
// goals (goal i is agent i's), 2n..2n+H-1 the hazards.
#pragma once

#include <cstdint>

#include "env/particle_scenario.hpp"
#include "env/registry.hpp"

namespace depaint::env {

// Its options ([env] agents, hazards, hazard_radius, goal_bonus, collision_cost and
// the constraint keys), the placement check, sizes, factory and the "goal_seeker" controller.
TaskSpec multi_goal_spec();

class MultiGoal : public ParticleScenario {
 public:
  static constexpr double kAgentSize = 0.1;
  static constexpr double kGoalSize = 0.05;      // drawn size; goals never collide
  static constexpr double kGoalRadius = 0.15;    // R: goal i reached when |p_i - g_i| < R
  static constexpr double kMinGoalGap = 0.25;    // a (new) goal is at least this far from its agent
  static constexpr double kProgressScale = 1.0;  // beta of the progress reward
  static constexpr int kMaxDraws = 10000;        // rejection-sampling attempts per placement

  // Reads the options of multi_goal_spec (missing ones take their defaults).
  // Throws std::invalid_argument for agents < 1, hazards < 0 or num_envs < 1. Resets every copy.
  MultiGoal(const TaskConfig& config, int num_envs, std::uint64_t seed, std::uint64_t stream);

  int num_hazards() const { return hazards_; }
  double hazard_radius() const { return radius_; }
  // Entities: agent i, goal i, hazard h.
  int goal_entity(int i) const { return n_ + i; }
  int hazard_entity(int h) const { return 2 * n_ + h; }
  // D_i of the last step (what the next progress reward subtracts from): copy b, agent i.
  double last_goal_distance(int b, int i) const { return memory_.at(static_cast<std::size_t>(b) * n_ + i); }
  // After hand-placing bodies: the remembered distances become the current ones.
  void remember_goal_distances(int b);

 private:
  MultiGoal(const TaskOptions& complete_options, int num_envs, std::uint64_t seed, std::uint64_t stream);
  void reset_copy(int b, std::mt19937_64& rng) override;
  void observe_copy(int b, float* column) const override;
  void measure_copy(int b, const CopyMeasures& out) const override;
  void sparse_reward_copy(int b, double* reward) const override;
  void advance_copy(int b, std::mt19937_64& rng) override;
  void describe(TaskView& view) const override;
  void place_goal(int b, int i, std::mt19937_64& rng);
  // Signed distance from point p to the edge of the nearest hazard (negative inside), and its index.
  double hazard_margin(int b, const double* p, int& nearest) const;

  int n_, hazards_;
  double radius_, bonus_;
  bool collision_cost_;
  int stride_;  // state rows per agent: 4, or 6 with hazards
};

}  // namespace depaint::env
