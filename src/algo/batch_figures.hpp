// Per-agent figures of one sampled batch that the team metrics combine (logging
// only). Shared by DePAint and CMIX so both report the same quantities.
#pragma once

#include <span>
#include <vector>

#include "algo/rollout.hpp"
#include "env/task.hpp"

namespace depaint::algo {

// Figures of one agent's batch that the team metrics combine (logging only).
struct BatchFigures {
  double objective = 0;      // mean over trajectories of sum_h R_i
  double utility = 0;        // mean over trajectories of sum_h C_i (before the peak penalty)
  double discounted_c = 0;   // Jhat_i^C with the peak penalty (eq. lagrange_grad_lambda_est)
  double peak_violations = 0, alive_steps = 0;
  double captures = 0;       // mean over trajectories of the captures (predator-prey)
};

// Chat_i = C_i - M * 1[K_i < k_i] (eq. new_peak); C_i = 0 for an agent without average constraint.
void penalised_utility(const RolloutBuffer& batch, int agent, const env::AgentConstraint& constraint,
                       double peak_penalty, std::vector<double>& chat);

BatchFigures batch_figures(const RolloutBuffer& batch, int agent,
                           const env::AgentConstraint& constraint, double gamma,
                           std::span<const double> chat);

}  // namespace depaint::algo
