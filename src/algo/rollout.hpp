// The one episode-sampling loop: B trajectories of horizon H from a batched
// task, the actions chosen by an ActionChooser (DePAint's softmax policies,
// CMIX's epsilon-greedy Q networks), each step optionally shown to a
// StepObserver (rollout recording). Training, evaluation and recording all
// run through sample_episodes, so they cannot drift apart.
#pragma once

#include <cstdint>
#include <random>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "env/controller.hpp"
#include "env/episodes.hpp"
#include "env/task.hpp"
#include "nn/mlp.hpp"
#include "util/random.hpp"

namespace depaint::algo {

using util::mix_seed;
using util::uniform01;

// One batch, time-major (column / index h * B + b). Sized once, refilled each iteration.
struct RolloutBuffer {
  int horizon = 0, batch = 0, num_agents = 0;
  int num_figures = 0;                 // F: the task's step figures (sized by sample_episodes)
  Eigen::MatrixXf states;              // state_dim x (H+1)*B; block H = state after the last step
  std::vector<int> actions;            // H*B x n row-major
  std::vector<double> reward;          // H*B x n row-major: R_i
  std::vector<double> utility;         // H*B x n: C_i before the peak penalty
  std::vector<double> peak_margin;     // H*B x n: K_i
  std::vector<std::uint8_t> alive;     // H*B: step happened (episode not over before it)
  std::vector<std::uint8_t> terminal;  // H*B: episode ended at this step
  std::vector<double> figures;         // H*B x F row-major: the task's step figures, 0 where not alive
  long long steps_taken = 0;           // alive steps in this batch

  void resize(int horizon, int batch, int num_agents, int state_dim);
  std::size_t index(int h, int b) const { return static_cast<std::size_t>(h) * batch + b; }
};

// Chooses every agent's action in every copy for one step: the one interface of
// everything that acts (a learner's policies in training, a saved team's
// algo::TeamPolicy, a task's scripted controllers, the random team).
// states: state_dim x B (copy b in column b); actions: B x n row-major.
using ActionChooser = env::Controller;

// Sees the episodes as they are sampled (rollout recording). `episodes` says
// of step h which copies were still running (alive), ended (terminated) or
// were cut at the horizon (truncated).
class StepObserver {
 public:
  virtual ~StepObserver() = default;
  virtual void after_reset(const env::BatchedTask& task) = 0;
  virtual void after_step(int h, const env::BatchedTask& task, std::span<const int> actions, const env::StepOutput& out,
                          const env::EpisodeStepper& episodes) = 0;
};

// Reused per-step state of the loop (sized on first use).
struct EpisodeScratch {
  std::vector<int> step_actions;  // B x n
  env::EpisodeStepper episodes;   // which copies still run; masking and the cut at the horizon
  env::StepOutput step_out;
};

// Reset the task and fill `out` (sized for the task) with B trajectories.
void sample_episodes(env::BatchedTask& task, ActionChooser& chooser, RolloutBuffer& out, EpisodeScratch& scratch,
                     StepObserver* observer = nullptr);

// Draw an action index from column `col` of log-probabilities (A x B).
int sample_action(const Eigen::MatrixXf& log_probs, int col, std::mt19937_64& rng);
// The most probable action of column `col` (the lowest index among equals).
int mode_action(const Eigen::MatrixXf& log_probs, int col);

// Team member j acts from its own policy network parameters member_params[j]:
// one batched forward per member, then one draw per copy, member by member.
class SoftmaxPolicyChooser final : public ActionChooser {
 public:
  SoftmaxPolicyChooser(const nn::Mlp<float>& net, std::mt19937_64& rng) : net_(net), rng_(rng) {}
  void set_members(std::span<const float* const> member_params);
  // On: each member takes its most probable action (lowest index on a tie) and draws nothing.
  void set_mode_actions(bool on) { mode_actions_ = on; }
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& states, std::span<int> actions) override;
  // Member j's log-probabilities of the last step (A x B); not kept while recording.
  const Eigen::MatrixXf& log_probs(int member) const { return log_probs_[member]; }
  // Recording (a training batch): step t's pass of member j writes its activations
  // and log-probabilities into columns [t * B, (t + 1) * B) of ws[j] and log_probs[j]
  // (prepared for every step of the batch), t counted from this call, so the
  // gradient at the same parameters need not repeat the pass (nn/stepwise_forward.hpp).
  void start_recording(std::span<nn::MlpWorkspace<float>> ws, std::span<Eigen::MatrixXf> log_probs);
  void stop_recording() { record_ws_ = {}, record_log_probs_ = {}; }

 private:
  const nn::Mlp<float>& net_;
  std::mt19937_64& rng_;
  std::vector<const float*> members_;
  std::vector<nn::MlpWorkspace<float>> ws_;  // per member
  std::vector<Eigen::MatrixXf> log_probs_;   // per member, A x B
  bool mode_actions_ = false;
  std::span<nn::MlpWorkspace<float>> record_ws_;  // recording: per member, every step's columns
  std::span<Eigen::MatrixXf> record_log_probs_;
  Eigen::Index record_cols_ = 0;  // columns recorded so far
};

}  // namespace depaint::algo
