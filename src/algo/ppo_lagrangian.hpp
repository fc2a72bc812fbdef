// PPO-Lagrangian for teams with per-agent constraints: the core that MAPPO-L
// (centralized critics on the global state) and IPPO-L (each agent's critics on
// its own observation) share (the update as implemented: docs/baselines.md).
//
// One iteration: E parallel episodes of horizon H in one BatchedTask, every
// agent sampling from its own actor on its own observation slice; per agent
// reward and cost advantages by GAE(gamma, lambda) from its critics; `epochs`
// passes of `minibatches` minibatches, each an Adam step of every actor on the
// clipped surrogate of A^R_i - lambda_i A^cost_i (cost = -Chat_i, so this is
// A^R_i + lambda_i A^C_i) and of every critic on its squared error; then dual
// ascent lambda_i <- clip(lambda_i + eta_lambda (c_i - Jhat^C_i), 0, lambda_max).
// Centralized training (one process holds every agent), decentralized execution.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "algo/figures.hpp"
#include "algo/learner.hpp"
#include "algo/ppo_lagrangian_options.hpp"
#include "algo/problem.hpp"
#include "algo/rollout.hpp"
#include "env/task.hpp"
#include "nn/adam.hpp"
#include "nn/mlp.hpp"

namespace depaint::algo {

class WorkPool;
class TeamPolicy;

// What the critics read: MAPPO-L's see the global state (one network per
// quantity, one head per agent), IPPO-L's each agent's own observation (one
// network per agent and quantity, one head).
enum class CriticView { kGlobalState, kOwnObservation };

// {|o_i|, hidden, hidden, |A|}; a task without local observations, or with slices
// of different sizes, is a std::invalid_argument naming the agent and the sizes.
std::vector<int> ppo_actor_layer_sizes(const PpoLagrangianOptions& options, const env::TaskShape& shape);
std::vector<int> ppo_critic_layer_sizes(const PpoLagrangianOptions& options, const env::TaskShape& shape,
                                        CriticView view);

// The parts of one minibatch's actor loss
//   L = -(1/N) sum_n min(r_n A_n, clip(r_n, 1 - eps, 1 + eps) A_n) - w (1/N) sum_n H_n,
//   r_n = exp(log pi(a_n|o_n) - log pi_old(a_n|o_n)), H_n the entropy of column n.
struct PpoActorLoss {
  double total = 0, surrogate = 0, entropy = 0;  // surrogate = (1/N) sum min(...), entropy = (1/N) sum H
  double clipped_fraction = 0;                   // share of samples whose gradient the clip removed
};
// L and dL/dlogits (A x N, overwritten) for log_probs (A x N) of the current
// policy, taken actions (N), old log-probabilities and advantages (N).
// `weight` and `entropy_weight` are scratch of N entries. The gradient of the
// min is r_n A_n dlog pi where the unclipped term is the smaller (or r is inside
// the interval) and 0 where the clipped, constant term is chosen.
template <typename T>
PpoActorLoss ppo_actor_loss(const Eigen::Ref<const nn::Matrix<T>>& log_probs, const int* actions, const T* old_log_prob,
                            const T* advantage, double clip, double entropy_weight, T* weight, T* entropy_scratch,
                            Eigen::Ref<nn::Matrix<T>> logits_grad);

// L = (1/N) sum_n sum_k (V_kn - y_kn)^2 over N columns of K heads; dL/dV into values_grad.
template <typename T>
double ppo_value_loss(const Eigen::Ref<const nn::Matrix<T>>& values, const Eigen::Ref<const nn::Matrix<T>>& targets,
                      Eigen::Ref<nn::Matrix<T>> values_grad);

// Dual ascent on the average constraint Jhat >= c, projected onto [0, lambda_max] (0: unbounded).
double ppo_multiplier_step(double lambda, double threshold, double estimate, const PpoLagrangianOptions& options);

// The actors as the learner initialises them for this seed: agent 0's, ..., agent n-1's (n x P floats).
std::vector<float> ppo_initial_actors(const PpoLagrangianOptions& options, const env::TaskConfig& task,
                                      std::uint64_t seed);

// Member j of the team acts from its own parameters on its own observation
// slice: one batched forward per member, then one draw per copy, member by member.
class LocalSoftmaxChooser final : public ActionChooser {
 public:
  LocalSoftmaxChooser(const nn::Mlp<float>& net, std::vector<env::ObservationSlice> observations, std::mt19937_64& rng)
      : net_(net), obs_(std::move(observations)), rng_(rng) {}
  void set_members(std::span<const float* const> member_params) {
    members_.assign(member_params.begin(), member_params.end());
  }
  void set_mode_actions(bool on) { mode_actions_ = on; }
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& states, std::span<int> actions) override;
  const Eigen::MatrixXf& log_probs(int member) const { return log_probs_[static_cast<std::size_t>(member)]; }

 private:
  const nn::Mlp<float>& net_;
  std::vector<env::ObservationSlice> obs_;
  std::mt19937_64& rng_;
  std::vector<const float*> members_;
  std::vector<nn::MlpWorkspace<float>> ws_;
  std::vector<Eigen::MatrixXf> log_probs_;
  bool mode_actions_ = false;
};

class PpoLagrangian final : public Learner {
 public:
  PpoLagrangian(CriticView view, const ProblemSettings& problem, const PpoLagrangianOptions& options,
                const env::TaskConfig& task_config);
  ~PpoLagrangian();

  IterationStats initialise() override;  // iteration 0: the first batch and update
  IterationStats iterate() override;
  int iterations_done() const override { return iteration_; }
  int num_agents() const override { return n_; }
  const std::vector<int>& local_agents() const override { return all_agents_; }
  // policy.bin: every copy is the whole team's actors (agent 0's first), as CMIX's.
  std::vector<int> member_layer_sizes() const override { return actor_net_.sizes(); }
  std::vector<float> policy_copy(int) const override;
  AgentFigures own_figures(int local_index) const override;
  // Agent k's record (its actor, critics of its own, Adam moments, lambda_k);
  // agent 0's also carries the team's (centralized critics, task copies,
  // random streams, counters). Restoring every agent continues bit for bit.
  std::string save_agent_state(int local_index) const override;
  void load_agent_state(int local_index, std::string_view bytes) override;

  double lambda(int agent) const;
  const PpoActorLoss& last_actor_loss(int agent) const;

 private:
  struct Agent;
  template <class Visit>
  void visit_team_fields(Visit& visit);
  template <class Visit>
  void visit_agent_fields(Agent& a, Visit& visit);
  IterationStats run_iteration();
  void collect();
  void estimate_advantages();
  void update_minibatch(std::span<const int> samples);
  void update_agent(int agent);  // agent's actor (and IPPO-L's critics) on minibatch_
  void update_multipliers();

  CriticView view_;
  ProblemSettings problem_;
  PpoLagrangianOptions options_;
  env::TaskConfig task_config_;
  std::unique_ptr<env::BatchedTask> task_;
  int n_ = 0, state_dim_ = 0, num_actions_ = 0;
  std::vector<env::ObservationSlice> obs_;
  nn::Mlp<float> actor_net_, critic_net_;
  std::vector<std::unique_ptr<Agent>> agents_;
  std::vector<int> all_agents_;
  // MAPPO-L's centralized critics (empty for IPPO-L): reward and cost, one head per agent.
  Eigen::VectorXf critic_r_, critic_c_, critic_grad_;  // critic parameters
  std::unique_ptr<nn::Adam<float>> adam_r_, adam_c_;
  nn::MlpWorkspace<float> critic_ws_;                        // over (H+1)E columns, and minibatches
  Eigen::MatrixXf mb_states_, mb_targets_, mb_values_grad_;  // S x cap, n x cap, n x cap
  RolloutBuffer batch_;
  EpisodeScratch episode_scratch_;
  std::unique_ptr<LocalSoftmaxChooser> chooser_;
  std::mt19937_64 action_rng_, shuffle_rng_;
  std::vector<int> alive_samples_;  // sample indices h*E + b of the alive steps, shuffled per epoch
  std::unique_ptr<WorkPool> pool_;
  std::span<const int> minibatch_;         // the samples update_agent reads
  std::function<void(int)> update_agent_;  // the pool's body, built once
  int iteration_ = -1;
  long long env_steps_ = 0;
};

// A saved team (policy.bin layout: every copy the team's actors): member j acts from
// block j of thetas[j] (which must outlive it) on its own observation, sampling or taking the mode.
std::unique_ptr<TeamPolicy> ppo_team_policy(const env::TaskConfig& task_config, const PpoLagrangianOptions& options,
                                            std::span<const std::vector<float>> thetas, bool mode_actions,
                                            std::mt19937_64& rng);

}  // namespace depaint::algo
