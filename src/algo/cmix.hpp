// CMIX (Liu et al. 2021), the centralized baseline: per-agent Q networks over
// K objective components, a monotone multi-objective mixer conditioned on the
// global state, max-min action choice, replay, target networks, optimistically
// weighted TD loss and the gap loss for the peak constraint
// (the CMIX spec and the choices made here: docs/cmix.md).
//
// One iteration: `episodes` parallel epsilon-greedy episodes of horizon H in one
// BatchedTask, their transitions into the replay buffer, then
// `updates_per_iteration` gradient updates. Metrics use the same definitions as
// DePAint's (IterationStats), measured on the iteration's episodes.
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "algo/cmix_options.hpp"
#include "algo/figures.hpp"
#include "algo/learner.hpp"
#include "algo/problem.hpp"
#include "algo/rollout.hpp"
#include "env/task.hpp"
#include "nn/adam.hpp"
#include "nn/mixer.hpp"
#include "nn/mlp.hpp"
#include "nn/rmsprop.hpp"

namespace depaint::algo {

// Agent i's Q network reads its own slice of the global state, as the task
// declares it (env::TaskShape::local_observation); the agents' networks share
// one layer layout, so every slice has the same size.

int cmix_num_components(const CmixOptions& options, int num_agents);  // K
// {|o_i|, hidden, K*|A|}; a task without local observations, or with slices of
// different sizes, is a std::invalid_argument naming the agent and the sizes.
std::vector<int> cmix_agent_layer_sizes(const CmixOptions& options, const env::TaskShape& shape);

// Exponential decay from epsilon_start to epsilon_end over the first
// epsilon_fraction of total_iterations, then constant.
double cmix_epsilon(const CmixOptions& options, int iteration, int total_iterations);

// argmax_a min_k q[k * |A| + a] for one agent's output column (ties: lowest a).
template <typename T>
int cmix_greedy_action(const T* q, int num_components, int num_actions);

// Per-step reward vector of one transition (K entries). `v` = peak violations this step,
// `per_step_threshold[i]` = c_i / sum_{h<H} gamma^h (0 without an average constraint).
// The objective entry uses `delta` as given; the caller updates delta afterwards.
void cmix_reward_vector(const CmixOptions& options, int num_agents, double team_reward, const double* utility,
                        const double* per_step_threshold, int peak_violations, double delta, float* out);

// Fixed-capacity ring of transitions (s, a, r vector, s', not-done); o and o' are rows of s, s'.
class ReplayBuffer {
 public:
  ReplayBuffer(int capacity, int state_dim, int num_agents, int num_components);
  void push(const float* state, const float* next_state, const int* actions, const float* rewards, bool not_done);
  int size() const { return size_; }
  int capacity() const { return capacity_; }
  long long pushed() const { return pushed_; }
  // Slot `slot` (0 .. size-1; the oldest entry is overwritten first when full).
  Eigen::MatrixXf states, next_states, rewards;  // (S x C), (S x C), (K x C)
  std::vector<int> actions;                      // C x n, slot-major
  std::vector<std::uint8_t> not_done;            // C

 private:
  int capacity_, num_agents_, next_ = 0, size_ = 0;
  long long pushed_ = 0;
};

// One minibatch for the loss: states, taken actions, random actions a~ (gap loss), targets y.
template <typename T>
struct CmixBatch {
  nn::Matrix<T> states;             // S x N
  std::vector<int> actions;         // N x n, sample-major (c * n + i)
  std::vector<int> random_actions;  // N x n
  nn::Matrix<T> targets;            // K x N
};

template <typename T>
struct CmixScratch {
  std::vector<nn::MlpWorkspace<T>> agent_ws;
  std::vector<nn::Matrix<T>> agent_grad;  // per agent (K*|A| x N)
  nn::MixerWorkspace<T> mixer_ws;
  nn::MixEval<T> eval_taken, eval_random, eval_min;
  nn::Matrix<T> q_taken, q_random, q_min, dq_taken, dq_random, dq_min;  // K*n x N
  std::vector<int> argmin_k;  // N x n: component of the minimum for a~ (gap loss)
  std::vector<int> greedy;    // N x n
  Eigen::Index capacity = 0;
};

struct CmixLoss {
  double total = 0, td = 0, gap = 0;
};

// The networks; parameters in one flat vector: agent 0's Q network, ..., agent n-1's, then the mixer.
template <typename T>
class CmixModel {
 public:
  CmixModel(const env::TaskShape& shape, const CmixOptions& options);
  int num_agents() const { return n_; }
  int num_components() const { return k_; }
  int num_actions() const { return a_; }
  // Agent i's own rows of the state (its Q network's input).
  Eigen::Ref<const nn::Matrix<T>> observation(const Eigen::Ref<const nn::Matrix<T>>& states, int i) const {
    return states.middleRows(obs_[static_cast<std::size_t>(i)].offset, obs_[static_cast<std::size_t>(i)].size);
  }
  const nn::Mlp<T>& agent_net() const { return agent_; }
  const nn::Mixer<T>& mixer() const { return mixer_; }
  Eigen::Index agent_params() const { return agent_.num_params(); }
  Eigen::Index mixer_offset() const { return agent_.num_params() * n_; }
  Eigen::Index num_params() const { return mixer_offset() + mixer_.num_params(); }

  void init(T* flat, std::mt19937_64& rng) const;
  void prepare(CmixScratch<T>& s, Eigen::Index capacity) const;

  // Qtot_k(s', a') with a' every agent's greedy choice under these parameters (K x N into out).
  void greedy_qtot(const T* flat, const Eigen::Ref<const nn::Matrix<T>>& states, CmixScratch<T>& s,
                   nn::Matrix<T>& out) const;
  // L = mean_c sum_k w (Qtot_k(s, a) - y_k)^2 + loss_beta * mean_c gap^2, w = 1 where
  // Qtot - y < 0, td_alpha elsewhere (w held constant). ACCUMULATES dL/dparams into grad.
  CmixLoss loss_and_grad(const T* flat, const CmixBatch<T>& batch, double td_alpha, double loss_beta, CmixScratch<T>& s,
                         T* grad) const;

 private:
  void agents_forward(const T* flat, const Eigen::Ref<const nn::Matrix<T>>& states, CmixScratch<T>& s) const;
  int n_, k_, state_dim_, a_;               // agents, components K, state rows, actions |A|
  std::vector<env::ObservationSlice> obs_;  // n: agent i's rows of the state
  nn::Mlp<T> agent_;
  nn::Mixer<T> mixer_;
};

class Cmix final : public Learner {
 public:
  // `problem`: what every learner shares (iterations, horizon, gamma of the
  // constraints, peak_penalty of the logged violation, seed).
  Cmix(const ProblemSettings& problem, const CmixOptions& options, const env::TaskConfig& task_config);
  ~Cmix();

  IterationStats initialise() override;  // iteration 0 (same row layout as DePAint's)
  IterationStats iterate() override;     // iterations 1..T
  int iterations_done() const override { return iteration_; }

  int num_agents() const override { return num_agents_; }
  // Centralized: this process holds every agent.
  const std::vector<int>& local_agents() const override { return all_agents_; }
  // policy.bin for CMIX: one agent Q network ({|o_i|, hidden, K*|A|}); every "local copy"
  // is the same joint parameters (agent 0's Q network, ..., agent n-1's), since
  // centralized training has one parameter set.
  std::vector<int> member_layer_sizes() const override { return model_.agent_net().sizes(); }
  std::vector<float> policy_copy(int) const override { return agent_params(); }
  // The team's figures (one learner): agent k's share is not kept apart.
  AgentFigures own_figures(int local_index) const override;
  const CmixModel<float>& model() const { return model_; }
  std::span<const float> params() const { return {params_.data(), static_cast<std::size_t>(params_.size())}; }
  // Agent Q networks only, agent 0 first (n * agent_params floats): what policy.bin stores.
  std::vector<float> agent_params() const;
  double epsilon() const { return epsilon_; }
  double delta() const { return delta_; }
  long long updates_done() const { return updates_; }
  const ReplayBuffer& replay() const { return *replay_; }
  const CmixLoss& last_loss() const { return last_loss_; }

 private:
  IterationStats run_iteration();
  void collect();
  void update();

  CmixOptions options_;
  ProblemSettings problem_;
  env::TaskConfig task_config_;
  std::unique_ptr<env::BatchedTask> task_;
  int num_agents_ = 0, state_dim_ = 0, components_ = 0;
  CmixModel<float> model_;
  Eigen::VectorXf params_, target_params_, grad_;
  std::unique_ptr<nn::RmsProp<float>> rmsprop_;
  std::unique_ptr<nn::Adam<float>> adam_;
  std::unique_ptr<ReplayBuffer> replay_;
  CmixScratch<float> scratch_, act_scratch_;
  CmixBatch<float> minibatch_;
  nn::Matrix<float> next_states_, next_qtot_;
  RolloutBuffer batch_;
  EpisodeScratch episode_scratch_;
  std::vector<int> all_agents_;
  std::vector<double> per_step_threshold_;
  std::mt19937_64 explore_rng_, update_rng_;
  double delta_ = 0, epsilon_ = 1;
  long long updates_ = 0, env_steps_ = 0;
  int iteration_ = -1;
  CmixLoss last_loss_;
};

class TeamPolicy;

// A saved CMIX team (policy.bin layout; every copy holds the same joint parameters):
// member j acts greedily (max-min Q) from block j of thetas[j], which must outlive it.
// `episodes`: the copies it will act in (its workspaces' size).
std::unique_ptr<TeamPolicy> cmix_team_policy(const env::TaskConfig& task_config, const CmixOptions& options,
                                             std::span<const std::vector<float>> thetas, int episodes,
                                             std::mt19937_64& rng);

// Greedy decentralized execution of saved CMIX agents: member j acts from block j of
// thetas[j] (policy.bin layout; every copy holds the same joint parameters).
EvaluationResult evaluate_cmix(const env::TaskConfig& task_config, const ProblemSettings& problem,
                               const CmixOptions& options, std::span<const std::vector<float>> thetas, int episodes,
                               std::uint64_t seed);

}  // namespace depaint::algo
