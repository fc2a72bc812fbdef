// DePAint's agent record (private to src/algo/depaint*.cpp): what an agent
// carries between iterations (AgentState, the one field list checkpoints walk),
// its per-iteration work buffers (AgentScratch), and the names of the failures
// and diagnostics an iteration reports. depaint.cpp is the algorithm;
// depaint_checkpoint.cpp the checkpoint field I/O.
#pragma once

#include <array>
#include <cstddef>
#include <memory>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "algo/depaint.hpp"
#include "algo/figures.hpp"
#include "algo/natural_gradient.hpp"
#include "algo/rollout.hpp"
#include "env/task.hpp"
#include "nn/adam.hpp"
#include "nn/mlp.hpp"
#include "nn/stepwise_forward.hpp"

namespace depaint::algo {

using Eigen::VectorXf;

// The quantities an iteration checks, in the order it computes them.
constexpr int kFailureKinds = 5;
constexpr const char* kFailureNames[kFailureKinds] = {"policy gradient u", "momentum estimate uhat",
                                                      "dual gradient vhat", "tracking variable x",
                                                      "policy parameters theta"};

// diagnostics = true: the extra metrics.csv columns, team means of each agent's own figure
// (definitions in docs/formats.md). Logging only: never fed back into learning.
enum Diag : std::size_t {
  kDiagConstraintShare,
  kDiagAdvRStd,
  kDiagAdvCStd,
  kDiagUNorm,
  kDiagUhatNorm,
  kDiagXNorm,
  kDiagTrackingGap,
  kDiagClipRate,
  kDiagStepRms,
  kDiagEntropy,
  kDiagCriticRMse,
  kDiagCriticCMse,
  kDiagPeakCost,
  kDiagOmegaClipRate,
  kDiagnostics
};
constexpr const char* kDiagNames[kDiagnostics] = {
    "diag_constraint_share", "diag_adv_r_std",    "diag_adv_c_std", "diag_u_norm",         "diag_uhat_norm",
    "diag_x_norm",           "diag_tracking_gap", "diag_clip_rate", "diag_step_rms",       "diag_entropy",
    "diag_critic_r_mse",     "diag_critic_c_mse", "diag_peak_cost", "diag_omega_clip_rate"};

// What agent i carries from one iteration to the next: the state its messages
// are built from and everything a checkpoint must restore. d = n * P (the whole
// team's policy parameters), C = one critic's parameters. Like MuJoCo's mjData
// beside mjModel: the fixed parts (id, thresholds, networks' shapes) live elsewhere.
struct Depaint::AgentState {
  VectorXf theta;                      // [d] theta_i^t: local copy of the whole team's policy (sent in round b)
  VectorXf theta_prev;                 // [d] theta_i^(t-1): the momentum's importance-weighted estimate
  VectorXf x;                          // [d] x_i^t: tracking variable (sent in round a)
  VectorXf uhat_prev;                  // [d] uhat_i^(t-1): momentum estimate of the last iteration
  double lambda = 0, lambda_prev = 0;  // lambda_i^t, lambda_i^(t-1) (sent in round b unless private_dual)
  double y = 0;                        // y_i^t: dual tracking variable (sent in round a)
  double vhat_prev = 0;                // vhat_i^(t-1)
  VectorXf critic_r, critic_c;         // [C] each: V^R_i, V^C_i (private)
  std::unique_ptr<nn::Adam<float>> adam_r, adam_c;  // their optimisers (moments [C] each, step count)
  std::mt19937_64 action_rng;                       // agent i's action draws
  std::unique_ptr<env::BatchedTask> task;           // agent i's own B environment copies (streams and world)
  // step_rule = adam only (empty otherwise; checkpointed after the fields below when used):
  VectorXf step_m, step_v;  // [d] Adam moments of the agent's own tracked direction
  long step_count = 0;

  // The one list of fields that checkpoints save and load, in file order.
  template <class Self, class Visit>
  static void for_each_field(Self& s, Visit&& visit) {
    visit(s.theta), visit(s.theta_prev), visit(s.x), visit(s.uhat_prev);
    visit(s.lambda), visit(s.lambda_prev), visit(s.y), visit(s.vhat_prev);
    visit(s.critic_r), visit(s.critic_c), visit(s.adam_r), visit(s.adam_c);
    visit(s.action_rng), visit(s.task);
  }
};

// Agent i's work buffers of one iteration, sized once: recomputed every
// iteration, never exchanged, never checkpointed.
struct Depaint::AgentScratch {
  VectorXf uhat, u, ubar;            // [d] momentum estimate, raw estimates at theta^t and theta^(t-1)
  double vhat = 0, v = 0, vbar = 0;  // their dual counterparts
  VectorXf critic_grad;              // [C]
  nn::MlpWorkspace<float> critic_ws;
  Eigen::MatrixXf critic_out_grad;  // [1 x (H+1)B]
  RolloutBuffer batch;              // the B trajectories, time-major
  EpisodeScratch episodes;
  std::unique_ptr<SoftmaxPolicyChooser> chooser;                    // every member acting from this agent's theta
  std::vector<double> reward, chat, values, targets, adv_r, adv_c;  // [H*B] ([(H+1)B] for values)
  std::vector<double> logp_new, logp_old;   // [H*B] joint log-probabilities at theta^t, theta^(t-1)
  std::vector<double> log_omega, return_c;  // [B] per trajectory
  // Per team member (so members run on any thread): one workspace, reused at
  // theta^(t-1) once the gradient at theta^t is done; log-probs; logits' gradient.
  std::vector<nn::MlpWorkspace<float>> ws;
  std::vector<nn::StepwiseForward<float>> stepwise;  // per member: completes the sampling's pass at theta^t in ws
  std::vector<Eigen::MatrixXf> lp_new, lp_old;       // per member [A x H*B] log-probs
  std::vector<Eigen::MatrixXf> logits_grad;          // per member [A x H*B]
  std::vector<float> weight;                         // [H*B] per-sample policy-gradient weight
  VectorXf message, mixed, x_next;                   // [d (+1)] the rounds' message and mix; x^(t+1) before the commit
  double y_next = 0;
  int failure = -1;                   // this iteration's first non-finite quantity (kFailureNames), -1 if none
  VectorXf step_m_next, step_v_next;  // [d] step_rule = adam: the moments before the commit
  std::vector<float> entropy_weight;  // [H*B] entropy_coef > 0: per-sample weight of the entropy term
  // step_rule = natural (empty otherwise): per member the Fisher on this batch and a CG solve's vectors;
  // the clipped tracked direction g, the step theta moves by in round (b), and each member's g_j^T s_j.
  std::vector<MemberFisher<float>> fisher;
  std::vector<ConjugateGradientScratch<float>> cg;
  VectorXf natural_g, natural_step;         // [d]
  std::vector<double> natural_gs;           // [n]
  std::vector<double> peak_cost;            // [H*B] diagnostics: M * 1[K < k], its per-trajectory sums [B]
  std::array<double, kDiagnostics> diag{};  // diagnostics = true: this agent's diag_* figures
  AgentFigures figures;                     // logging only
};

struct Depaint::Agent : AgentState, AgentScratch {
  int id = 0;
  bool skipping = false;            // a straggler this iteration (link model): computes nothing, keeps its state
  env::AgentConstraint constraint;  // private thresholds c_i, k_i
};

}  // namespace depaint::algo
