// DePAint (Algorithm 1 of the paper, as made precise in docs/algorithm.md).
//
// This object runs the agents that live in this process (all of them with the
// in-process communicator, one per MPI rank). Everything an agent owns stays in
// its `Agent` record; the only data that leaves it goes through
// `comm::Communicator::mix` in the two rounds of the spec.
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "algo/depaint_options.hpp"
#include "algo/figures.hpp"
#include "algo/learner.hpp"
#include "algo/problem.hpp"
#include "algo/rollout.hpp"
#include "comm/communicator.hpp"
#include "env/task.hpp"
#include "nn/adam.hpp"
#include "nn/mlp.hpp"

namespace depaint::algo {

class WorkPool;

// What Safe Dec-PG (algo/safe_dec_pg.hpp), the algorithm DePAint extends, changes in the same
// primal-dual engine. Not [depaint] keys: the defaults are DePAint, bit for bit.
struct PrimalDualVariant {
  // delta >= 0: the dual descends on the perturbed Lagrangian L + (delta/2) lambda^2, so the
  // dual gradient estimate is v + delta * lambda (Safe Dec-PG's quadratic perturbation).
  double dual_perturbation = 0.0;
  // false: the learned utility is C alone (no peak penalty M * 1[K < k]); the logged figures keep M.
  bool fold_peak = true;
};

class Depaint final : public Learner {
 public:
  Depaint(const ProblemSettings& problem, const DepaintOptions& options, const env::TaskConfig& task_config,
          comm::Communicator& comm, PrimalDualVariant variant = {});
  ~Depaint();

  // Algorithm 1, lines 1-5, plus the first parameter update (gives theta^1).
  IterationStats initialise() override;
  // One iteration t = 1, 2, ... of the main loop.
  IterationStats iterate() override;
  int iterations_done() const override { return iteration_; }

  int num_agents() const override { return num_agents_; }
  std::vector<int> member_layer_sizes() const override { return policy_net_.sizes(); }
  std::vector<float> policy_copy(int local_index) const override;
  const nn::Mlp<float>& policy_net() const { return policy_net_; }
  Eigen::Index params_per_member() const { return policy_net_.num_params(); }
  // Local copy theta_i of the whole team's policy (n * params_per_member floats)
  // for the k-th local agent, and its multiplier.
  std::span<const float> theta(int local_index) const;
  double lambda(int local_index) const;
  // Read-only views of the tracking variable x_i and the momentum estimate
  // uhat_i (tests check the gradient-tracking invariant with them).
  std::span<const float> tracking(int local_index) const;
  std::span<const float> momentum_estimate(int local_index) const;
  const std::vector<int>& local_agents() const override { return comm_.local_agents(); }

  // Checkpoints. The complete state of the k-th local agent (parameters, tracking
  // and momentum vectors, multipliers, critics with their Adam state, the action
  // stream, its environment copies) plus the iteration and env-step counters.
  // Restoring every local agent from saves taken after iteration t, then calling
  // iterate(), continues bit for bit as if the run had never stopped.
  std::string save_agent_state(int local_index) const override;
  void load_agent_state(int local_index, std::string_view bytes) override;

  // The k-th local agent's own figures of the last iteration (per-agent logs that
  // need no gather): the same definitions as IterationStats, for this agent alone.
  AgentFigures own_figures(int local_index) const override;

 private:
  struct AgentState;
  struct AgentScratch;
  struct Agent;
  void sample_and_estimate(Agent& agent, double weight);
  void record_gradient_diagnostics(Agent& agent) const;  // depaint_diagnostics.cpp
  bool momentum_and_tracking_message(Agent& agent, double weight) const;
  bool tracking_message(Agent& agent) const;  // round (a)'s message from uhat, vhat; false: uhat not finite
  void exchange_and_update(double primal_lr);
  Eigen::VectorXf adam_direction(Agent& agent, double limit_x) const;
  void prepare_natural_step(Agent& agent) const;  // depaint_natural.cpp (step_rule = natural)
  void natural_steps(double primal_lr);
  IterationStats gather_stats();

  ProblemSettings problem_;
  DepaintOptions options_;
  PrimalDualVariant variant_;
  env::TaskConfig task_config_;
  comm::Communicator& comm_;
  int num_agents_ = 0;
  int state_dim_ = 0;
  nn::Mlp<float> policy_net_;
  nn::Mlp<float> critic_net_;
  std::vector<std::unique_ptr<Agent>> agents_;  // local agents, in comm_.local_agents() order
  int iteration_ = -1;
  long long env_steps_ = 0;
  int threads_ = 1;
  std::unique_ptr<WorkPool> pool_;                   // threads_ threads: agents, and each agent's team members
  std::vector<double> logging_local_, logging_all_;  // consensus-error gather (MPI), reused
};

class TeamPolicy;

// A saved team (policy.bin layout): member j acts from block j of agent j's copy
// (thetas must outlive it), sampling or taking its most probable action.
std::unique_ptr<TeamPolicy> depaint_team_policy(const env::TaskConfig& task_config,
                                                std::span<const std::vector<float>> thetas, bool mode_actions,
                                                std::mt19937_64& rng);

// Decentralized execution of a saved team: member j acts from block j of
// agent j's local copy. Returns the same figures as training reports.
EvaluationResult evaluate_team(const env::TaskConfig& task_config, const ProblemSettings& problem,
                               const DepaintOptions& options, std::span<const std::vector<float>> thetas, int episodes,
                               std::uint64_t seed);

// Layer sizes of one member's policy network, and of each agent's two critics, for a task with this state size.
std::vector<int> policy_layer_sizes(int state_dim, int num_actions);
std::vector<int> critic_layer_sizes(int state_dim);

}  // namespace depaint::algo
