// Particle-world physics (MPE) on structure-of-arrays state for B copies.
// `WorldModel` is fixed per task (sizes, masses, which bodies move/collide);
// `WorldData` is what a step changes (positions, velocities), B copies long.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace depaint::env {

// The particle world's actions per body: 0:-x 1:+x 2:-y 3:+y 4:none (its tasks' TaskShape::num_actions).
inline constexpr int kParticleActions = 5;

struct PhysicsConstants {
  double dt = 0.1;
  double damping = 0.25;
  double contact_force = 100.0;
  double contact_margin = 1e-3;
  double default_sensitivity = 5.0;
};

// Entity order: agents first (0 .. num_agents-1), then static landmarks.
struct WorldModel {
  int num_entities = 0;
  int num_agents = 0;                 // movable, action-driven bodies
  std::vector<double> size;           // per entity
  std::vector<double> mass;           // per entity (1 for all in the paper's tasks)
  std::vector<double> sensitivity;    // per agent: action force scale ("accel"), else default
  std::vector<double> max_speed;      // per entity, <= 0 means unlimited
  std::vector<std::uint8_t> movable;  // per entity
  std::vector<std::uint8_t> collide;  // per entity
  PhysicsConstants constants;
};

// Entity e of `model` as a rollout file's body: its size, mass, action force scale and speed clamp.
struct BodyView;
BodyView body_view(const WorldModel& model, int entity, std::string type, bool learner);

// Positions and velocities, entity-major per copy: index (b * num_entities + e) * 2 + axis.
struct WorldData {
  int num_envs = 0;
  std::vector<double> pos;
  std::vector<double> vel;
  std::vector<double> force;  // scratch, same layout
  void resize(const WorldModel& model, int num_envs);
};

// Positions of one copy for a rollout file: the moving bodies, then the static landmarks.
struct WorldSnapshot {
  std::vector<std::array<double, 2>> pos, vel;  // per body
  std::vector<std::array<double, 2>> landmarks;
};
// Entities 0..bodies-1 of copy b as bodies, the rest as landmarks.
void snapshot_world(const WorldModel& model, const WorldData& data, int b, int bodies, WorldSnapshot& out);

// Overflow-safe k * log(1 + exp(-(dist - dist_min) / k)).
double contact_penetration(double dist, double dist_min, double margin);

// One physics step for every copy. `actions` is B x num_agents row-major.
// Forces use positions before the step (as MPE does).
void step_world(const WorldModel& model, WorldData& data, const int* actions);

// Same as step_world but with an explicit per-agent force (B x num_agents x 2)
// instead of discrete actions (scripted bodies use it).
void step_world_forces(const WorldModel& model, WorldData& data, const double* agent_forces);

}  // namespace depaint::env
