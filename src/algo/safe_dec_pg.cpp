// Safe Dec-PG as DePAint's engine configured (algo/safe_dec_pg.hpp). At agent i, iteration t:
//   u_i^t = (1/B) sum_b sum_h grad log pi(a_h|s_h; theta_i^t) (A^R_h + lambda_i^t A^C_h)
//   v_i^t = Jhat_i^C(theta_i^t) - c_i + delta lambda_i^t
//   x_i^(t+1) = sum_j W_ij (x_j^t + u_j^t - u_j^(t-1)),  y_i^(t+1) = sum_j W_ij (y_j^t + v_j^t - v_j^(t-1))
//   theta_i^(t+1) = sum_j W_ij (theta_j^t + eta1 clip(x_j^(t+1)))
//   lambda_i^(t+1) = P_[0, lambda_max](sum_j W_ij (lambda_j^t - eta2 clip(y_j^(t+1))))
#include "algo/safe_dec_pg.hpp"

namespace depaint::algo {

DepaintOptions safe_dec_pg_engine_options(const SafeDecPgOptions& o) {
  DepaintOptions e;
  e.batch = o.trajectories;
  e.eta1 = o.primal_rate;
  e.eta1_init = o.primal_rate;  // no separate first step: the paper's one step size throughout
  e.eta2 = o.dual_rate;
  e.critic_lr = o.value_rate;
  e.critic_epochs = o.value_epochs;
  e.beta = 1.0;  // no momentum: uhat = u, vhat = v, so no importance-weighted estimate at theta^(t-1)
  e.advantage = o.estimator;
  e.gae_lambda = o.trace_decay;
  e.primal_clip = o.step_clip;
  e.dual_clip = o.dual_step_clip;
  e.private_dual = false;  // lambda_i is a local copy of the team's multiplier, mixed and tracked like theta_i
  e.lambda_init = o.multiplier_init;
  e.lambda_max = o.multiplier_max;
  e.eval_mode_actions = o.eval_mode_actions;
  return e;
}

PrimalDualVariant safe_dec_pg_variant(const SafeDecPgOptions& o) {
  PrimalDualVariant v;
  v.dual_perturbation = o.dual_perturbation;
  v.fold_peak = o.fold_peak;
  return v;
}

SafeDecPg::SafeDecPg(const ProblemSettings& problem, const SafeDecPgOptions& options,
                     const env::TaskConfig& task_config, comm::Communicator& comm)
    : engine_(problem, safe_dec_pg_engine_options(options), task_config, comm, safe_dec_pg_variant(options)) {}

}  // namespace depaint::algo
