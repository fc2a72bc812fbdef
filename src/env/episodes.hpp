// The episode bookkeeping a BatchedTask leaves to its caller, one step at a
// time, in one place: B episodes start together, a copy's episode ends on
// termination (the task's episode_done) or is cut after `horizon` steps, and a
// copy whose episode is over is stepped on (tasks stay branch-free) but
// masked: its rewards and utilities read 0. The episode loop of the learners
// (algo::sample_episodes), the Python batched environment (python/core.cpp)
// and the Python custom-environment protocol (depaint/_custom_env.py) all use
// it. Sized once; stepping allocates nothing.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "env/task.hpp"

namespace depaint::env {

class EpisodeStepper {
 public:
  EpisodeStepper() = default;
  EpisodeStepper(int num_envs, int horizon) { resize(num_envs, horizon); }
  void resize(int num_envs, int horizon);  // then start(); throws std::invalid_argument for sizes < 1

  // New episodes in every copy: no step taken, every copy running.
  void start();
  // Step every copy of `task` (copies already over too: they are masked) and take in its episode ends.
  // A task with reward_mode = delayed gets its rewards held back: 0 at every step of an episode
  // but its last (termination or the horizon), which pays the episode's summed reward.
  void step(BatchedTask& task, const int* actions, StepOutput& out) {
    task.step(actions, out);
    advance(out.episode_done);
    if (task.reward_mode() == RewardMode::kDelayed) delay(out.reward);
  }
  // Take in the episode ends (B flags, the task's episode_done) of the step just taken.
  // A step past the horizon is a std::logic_error.
  void advance(std::span<const std::uint8_t> episode_done);

  int num_envs() const { return static_cast<int>(ended_.size()); }
  int horizon() const { return horizon_; }
  int t() const { return t_; }  // steps taken since start()
  // Every copy's episode is over (each ended, or the horizon is reached): start() before stepping again.
  bool over() const { return t_ >= horizon_ || running_ == 0; }
  // [b]: copy b's episode is over (before the next step; after start(), none).
  std::span<const std::uint8_t> ended() const { return ended_; }

  // Of the step last taken, per copy b:
  std::span<const std::uint8_t> alive() const { return alive_; }            // it was running: its figures count
  std::span<const std::uint8_t> terminated() const { return terminated_; }  // alive, and its episode ended here
  std::span<const std::uint8_t> truncated() const {
    return truncated_;
  }  // alive, not terminated, the horizon's last step
  int alive_count() const { return alive_count_; }

  // `src` (B x n, copy-major: index b * n + i) into `dst` (the same layout), rows of copies
  // not alive in the last step set to 0.
  void mask(std::span<const double> src, int n, std::span<double> dst) const;
  // Copy b's value if it was alive in the last step, else 0.
  double masked(int b, double value) const { return alive_[b] ? value : 0.0; }

  // For tasks that learn of an episode's end agent by agent (a Python environment): whether a
  // copy whose agents are all done after the step now being taken (step t() + 1) ends its
  // episode. A termination does; a truncation by the environment itself only before the
  // horizon, because the cut at the horizon is this stepper's (truncated()).
  bool ends_episode(bool all_agents_done, bool any_terminated) const {
    return all_agents_done && (any_terminated || t_ + 1 < horizon_);
  }

 private:
  // Adds the step's rewards (B x n) of live copies to held_ and pays them out at each copy's last step.
  void delay(std::vector<double>& reward);

  int horizon_ = 0, t_ = 0, running_ = 0, alive_count_ = 0;
  std::vector<std::uint8_t> ended_, alive_, terminated_, truncated_;  // B each
  std::vector<double> held_;  // B x n: delayed rewards so far this episode (sized at the first delayed step)
};

}  // namespace depaint::env
