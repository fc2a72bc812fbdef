// Predator-prey (docs/predator_prey.md; MPE's simple_tag bodies):
// P predators and Q prey, predators first. With `scripted_prey` the prey are
// not learners: they flee the nearest predator, and the learning team is the
// predators alone (num_agents() = P) while the global state still holds every
// body, so the predators can see the prey (state_dim() = 4 (P + Q)).
#pragma once

#include <array>
#include <cstdint>

#include "env/particle_scenario.hpp"
#include "env/registry.hpp"

namespace depaint::env {

// Its options ([env] predators, prey, scripted_prey, scripted_prey_inset,
// pursuit_shaping and the constraint keys), their cross-key checks, sizes and factory.
TaskSpec predator_prey_spec();

class PredatorPrey : public ParticleScenario {
 public:
  static constexpr double kPredatorSize = 0.075;
  static constexpr double kPredatorAccel = 3.0;
  static constexpr double kPredatorMaxSpeed = 1.0;
  static constexpr double kPreySize = 0.05;
  static constexpr double kPreyAccel = 4.0;
  static constexpr double kPreyMaxSpeed = 1.3;
  // Scripted prey stay inside [-box, box]^2: within this distance of a wall
  // they stop fleeing out through it (see flee_force and step).
  static constexpr double kPreyWallMargin = 0.1;

  // Reads the options of predator_prey_spec (missing ones take their defaults).
  // Throws std::invalid_argument for predators < 1, prey < 1 or num_envs < 1. Resets every copy.
  PredatorPrey(const TaskConfig& config, int num_envs, std::uint64_t seed, std::uint64_t stream);

  // --- Beyond BatchedTask: state access for tests. ---
  int num_predators() const { return predators_; }
  int num_prey() const { return prey_; }
  bool scripted_prey() const { return scripted_; }
  // Force a scripted prey `prey_index` (0-based among the prey) would apply in
  // copy b now: accel along the unit vector away from the nearest predator,
  // except that within kPreyWallMargin of a wall the outward component is
  // dropped and the rest rescaled to accel (zero if nothing is left). After
  // the physics step a scripted prey beyond a wall is clamped onto it and its
  // outward velocity zeroed. Learning prey are not confined.
  std::array<double, 2> flee_force(int b, int prey_index) const;

  // Bodies 0..P-1 are the predators, P..P+Q-1 the prey.
  std::array<double, 2> body_position(int b, int body) const { return entity_position(b, body); }
  std::array<double, 2> body_velocity(int b, int body) const { return entity_velocity(b, body); }
  void set_body(int b, int body, double x, double y, double vx = 0.0, double vy = 0.0) {
    set_entity(b, body, x, y, vx, vy);
  }

 private:
  PredatorPrey(const TaskOptions& complete_options, int num_envs, std::uint64_t seed, std::uint64_t stream);
  void reset_copy(int b, std::mt19937_64& rng) override;
  void observe_copy(int b, float* column) const override;
  void measure_copy(int b, const CopyMeasures& out) const override;
  void sparse_reward_copy(int b, double* reward) const override;
  std::array<double, 2> scripted_force(int b, int body) const override { return flee_force(b, body - predators_); }
  void after_scripted_step(int b) override;
  void describe(TaskView& view) const override;

  int predators_, prey_;
  bool scripted_;
  double prey_wall_;  // scripted prey keep to [-prey_wall_, prey_wall_]^2
  bool prey_inset_;   // prey_wall_ < box: a rollout draws the inner wall
  double pursuit_shaping_;
};

}  // namespace depaint::env
