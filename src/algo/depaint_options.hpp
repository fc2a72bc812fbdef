// Every hyper-parameter of DePAint (docs/algorithm.md). Defaults are
// the paper's values, and the public reference code's where the paper gives none.
#pragma once

#include <cstdint>
#include <string>

namespace depaint::algo {

enum class Advantage { kReinforce, kGae };
// How theta moves along the (clipped) tracked direction x^(t+1) in round (b).
enum class StepRule { kSgd, kAdam, kNatural };
// How the primal and dual estimates are made from this batch and the last estimate
// (docs/algorithm.md, "recursive_estimator = storm" and "= page"; algo/recursive_estimator.hpp).
enum class Estimator { kMomentum, kStorm, kPage };
// How a rate changes over the run: kConstant, or kLinear from its value at
// iteration 1 down to 1/T of it at iteration T (factor 1 - (t - 1) / T).
enum class Schedule { kConstant, kLinear };
// Which members' blocks of agent i's policy-gradient estimate carry its advantages: kTeam, every
// member's (the paper's: the gradient of L_i in the whole team's parameters), or kOwn, member i's
// only (docs/algorithm.md, "credit = own").
enum class Credit { kTeam, kOwn };

struct DepaintOptions {
  // T, H, gamma, M, the seed and the threads are the problem's (algo/problem.hpp).
  int batch = 10;           // B trajectories per agent per iteration
  double eta1 = 3e-4;       // primal (policy) learning rate, ascent
  double eta2 = 1e-3;       // dual learning rate, descent
  double eta1_init = 3e-5;  // first-step primal learning rate (Algorithm 1 initialisation)
  double critic_lr = 1e-3;  // Adam
  int critic_epochs = 1;    // full-batch Adam steps per iteration for each critic
  double beta = 0.2;        // momentum, primal and dual; 1 = no momentum (ablation)
  Advantage advantage = Advantage::kReinforce;
  double gae_lambda = 0.95;
  double omega_min = 0.2;  // importance-weight clip (applied in log space)
  double omega_max = 5.0;
  double primal_clip = 1.0;   // element-wise clip of the tracked primal step x (<= 0: off); see docs/algorithm.md
  double dual_clip = 100.0;   // clip of the tracked dual step y (<= 0: off)
  bool private_dual = false;  // lambda_i updated locally from vhat_i, never exchanged
  double lambda_init = 0.0;
  double lambda_max = 0.0;  // projection set Lambda = [0, lambda_max]; 0 = [0, inf)
  // The utilities DePAint learns from use peak_penalty_factor x M (Chat = C - factor M 1[K < k]);
  // every figure it logs or reports uses the problem's M, so runs trained with another factor are
  // scored like the others. 1: the paper's (one Chat for both).
  double peak_penalty_factor = 1.0;
  // > 0: what it learns from replaces the indicator 1[K < k] by the ramp clamp((k + ramp - K) / ramp, 0, 1),
  // a denser signal that is 1 wherever the indicator is (algo/figures.hpp); its figures keep the indicator.
  double peak_ramp = 0.0;
  // Options beyond the paper (docs/algorithm.md, "Beyond the paper"). Each
  // default leaves the paper's DePAint bit-identical; each acts only on the agent's
  // own quantities, so nothing new is exchanged.
  StepRule step_rule = StepRule::kSgd;  // kAdam: per-agent Adam moments of the tracked direction
  double adam_beta1 = 0.9, adam_beta2 = 0.999, adam_eps = 1e-8;
  // kNatural: each member's block of the clipped tracked direction preconditioned by its own policy's
  // Fisher on this agent's batch (algo/natural_gradient.hpp), (F + damping I)^(-1) g by conjugate gradient.
  double natural_damping = 0.01;
  int natural_cg_iterations = 10;
  double natural_kl = 0.01;  // > 0: trust-region step length sqrt(2 kl / g^T s); 0: the step is eta1 * s
  // kStorm: the recursive estimator's weight of the fresh estimate decays, a_t = min(1, storm_c * t^(-2/3)),
  // in place of the constant beta (STORM's a_t ~ eta_t^2 with eta_t ~ t^(-1/3)).
  Estimator recursive_estimator = Estimator::kMomentum;
  double storm_c = 1.0;
  // kPage: at each iteration the fresh estimate replaces the recursion (a_t = 1) with probability
  // page_probability, else the recursion runs alone (a_t = 0); one coin per iteration for the whole team,
  // drawn from the run's seed. Its mean weight equals the momentum's at page_probability = beta.
  double page_probability = 0.2;
  // kOwn: agent i's estimates at theta^t and theta^(t-1) keep member i's block only, the others' zero
  // (not computed): each member then ascends its own agent's Lagrangian, with less noise from the others'.
  Credit credit = Credit::kTeam;
  bool normalize_advantages = false;                // A^R and A^C each to mean 0, std 1 over the batch's alive steps
  double entropy_coef = 0.0;                        // + coef * grad of the policies' mean entropy in u (and ubar)
  Schedule eta1_schedule = Schedule::kConstant;     // of eta1 (the initialisation's eta1_init is not scheduled)
  Schedule entropy_schedule = Schedule::kConstant;  // of entropy_coef
  Schedule eta2_schedule = Schedule::kConstant;     // of eta2, the dual step (the initialisation's too)
  bool eval_mode_actions = false;  // the final evaluation takes each policy's most probable action (no draw)
  bool diagnostics = false;        // extra diag_* columns in metrics.csv (docs/formats.md)
  // Logging only: the consensus error (its n^2/2 passes over d floats; under MPI a gather of every
  // copy) at iterations 0, k, 2k, ... and the last; NaN in metrics.csv in between. 1: every iteration.
  int consensus_error_every = 1;
};

}  // namespace depaint::algo
