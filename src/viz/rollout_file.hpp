// The rollout file: every step of every episode of a team (positions,
// velocities, actions and their probabilities, rewards, utilities, peak
// margins, terminations) as JSON Lines (docs/formats.md, "rollout"). Recording
// one is viz/rollout.hpp.
#pragma once

#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "env/task.hpp"

namespace depaint::viz {

using Vec2 = std::array<double, 2>;

// A malformed or unreadable rollout file, or a run the recorder cannot do;
// what() names the file (and line) or the offending key. An invalid_argument,
// so the CLI reports it as bad input (exit code 2).
struct RolloutError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// One moving body. Bodies 0..num_agents-1 are the learners (they act from the
// policy); further bodies are scripted (predator-prey's fleeing prey). The
// task describes its own (env::BatchedTask::view).
using BodyInfo = env::BodyView;

struct RolloutHeader {
  int version = 1;
  std::string task;                    // env.name
  int num_agents = 0;                  // learners
  std::vector<BodyInfo> bodies;        // every moving body, learners first
  std::vector<double> landmark_sizes;  // one radius per static landmark; empty for tasks without landmarks
  std::vector<int>
      landmark_owner;  // per landmark: the learner whose goal it is (-1: nobody's), as the task's view says
  std::vector<std::uint8_t> landmark_hazard;  // per landmark: 1 = a hazard region (radius: its size); empty: none is
  double goal_radius = 0;                     // a learner is done within this of the landmark it owns (0: no goal)
  double box = 1;                             // peak constraint: |x|, |y| <= box
  double prey_wall = 0;                       // scripted prey keep to |x|, |y| <= prey_wall (0: no inner wall)
  std::vector<double> peak_thresholds;        // k_i per learner (violated when peak_margin < k_i)
  int horizon = 0;
  int episodes = 0;
  std::uint64_t seed = 0;
  double dt = 0.1;
  // The other physics constants (dt above is authoritative; physics.dt mirrors it).
  env::PhysicsConstants physics;
  std::string policy;       // policy file path, or "random"
  std::string config_toml;  // resolved config of the recorded run
};

// Per body pos and vel, then the landmarks (as the task's snapshot gives them).
using WorldState = env::WorldSnapshot;

// Step t of an episode: the actions taken in the state before it (the previous
// step's `state`, or the episode's initial state), and what followed.
struct RolloutStep {
  std::vector<int> action;                           // per learner
  std::vector<std::vector<double>> prob;             // per learner x the task's actions: pi(a | s) of each action
  std::vector<double> reward, utility, peak_margin;  // per learner
  std::vector<std::uint8_t> agent_done;              // per learner
  bool episode_done = false;                         // termination (every agent done)
  bool truncated = false;                            // last step of the horizon without termination
  double capture_count = 0;                          // the step figure "capture_count" (predator-prey); else 0
  WorldState state;                                  // after the step
};

struct RolloutEpisode {
  WorldState initial;
  std::vector<RolloutStep> steps;  // until termination or the horizon
};

struct Rollout {
  RolloutHeader header;
  std::vector<RolloutEpisode> episodes;
};

std::string to_jsonl(const Rollout& rollout);
Rollout parse_jsonl(const std::string& text, const std::string& source_name);  // throws RolloutError
void write_rollout(const std::string& path, const Rollout& rollout);           // atomic
Rollout read_rollout(const std::string& path);                                 // throws RolloutError

// Team return of an episode after its first `steps` steps (sum over learners and steps).
double team_return(const RolloutEpisode& episode, std::size_t steps);

}  // namespace depaint::viz
