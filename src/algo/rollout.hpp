// Sampling B trajectories of horizon H from a batched task, every team member
// acting from its own policy parameters. Shared by training (every member's
// parameters come from ONE agent's local copy) and evaluation (member j acts
// from agent j's copy).
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "env/task.hpp"
#include "nn/mlp.hpp"
#include "util/random.hpp"

namespace depaint::algo {

// One batch, time-major (column / index h * B + b). Sized once, refilled each iteration.
struct RolloutBuffer {
  int horizon = 0, batch = 0, num_agents = 0;
  Eigen::MatrixXf states;             // state_dim x (H+1)*B; block H = state after the last step
  std::vector<int> actions;           // H*B x n row-major
  std::vector<double> reward;         // H*B x n row-major: R_i
  std::vector<double> utility;        // H*B x n: C_i before the peak penalty
  std::vector<double> peak_margin;    // H*B x n: K_i
  std::vector<std::uint8_t> alive;    // H*B: step happened (episode not over before it)
  std::vector<std::uint8_t> terminal; // H*B: episode ended at this step
  std::vector<double> capture_count;  // H*B
  long long steps_taken = 0;          // alive steps in this batch

  void resize(int horizon, int batch, int num_agents, int state_dim);
  std::size_t index(int h, int b) const { return static_cast<std::size_t>(h) * batch + b; }
};

// Reused scratch for action sampling (one small forward per member per step).
struct RolloutScratch {
  std::vector<nn::MlpWorkspace<float>> member_ws;
  Eigen::MatrixXf log_probs;  // A x B
  std::vector<int> step_actions;  // B x n
  std::vector<std::uint8_t> ended;  // B
  env::StepOutput step_out;
};

using util::mix_seed;
using util::uniform01;

// Draw an action index from column `col` of log-probabilities (A x B).
int sample_action(const Eigen::MatrixXf& log_probs, int col, std::mt19937_64& rng);

// Reset the task and fill `out` with B trajectories. member_params[j] points at
// the parameters of team member j's policy network `net`.
void collect_batch(env::BatchedTask& task, const nn::Mlp<float>& net,
                   std::span<const float* const> member_params, std::mt19937_64& rng,
                   RolloutBuffer& out, RolloutScratch& scratch);

}  // namespace depaint::algo
