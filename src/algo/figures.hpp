// The figures every learner reports, and the one place they are computed:
// per-agent figures of a sampled batch, combined into team figures for
// training rows (IterationStats), evaluations (EvaluationResult) and CMIX.
// Logging only: nothing here feeds back into learning. Definitions: docs/formats.md.
#pragma once

#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "algo/rollout.hpp"
#include "env/task.hpp"

namespace depaint::algo {

// Extra columns: "<type>_return" when a task has several agent types, then the
// column of each of the task's step figures (env::StepFigure::column, e.g.
// predator-prey's "capture_rate"), in the task's order.
using NamedFigures = std::vector<std::pair<std::string, double>>;

// Team-level numbers of one iteration, measured on the batches sampled in it.
struct IterationStats {
  int iteration = 0;
  long long env_steps = 0;  // cumulative, all agents' environments
  double objective_return = 0, utility_return = 0, constraint_violation = 0;
  double peak_violation_rate = 0, consensus_error = 0, lambda_mean = 0;
  NamedFigures per_type;
};

// Decentralized execution of a saved team: the same figures as training reports,
// each with its standard error over the episodes (the spread of a mean; for the
// violation and the peak rate, of their first-order linearisation).
struct EvaluationResult {
  int episodes = 0;
  double objective_return = 0, utility_return = 0, constraint_violation = 0;
  double peak_violation_rate = 0;
  NamedFigures per_type;
  struct StandardErrors {
    double objective_return = 0, utility_return = 0, constraint_violation = 0, peak_violation_rate = 0;
    NamedFigures per_type;  // same names as per_type
  } standard_error;
};

// A non-finite value appeared; the update that produced it was not applied.
struct NonFiniteError : std::runtime_error {
  NonFiniteError(int agent, int iteration, const std::string& quantity);
  int agent, iteration;
  std::string quantity;
};

// One agent's figures of one batch (private; gathered for logging only).
struct AgentFigures {
  double objective = 0;             // mean over trajectories of sum_h R_i
  double utility = 0;               // mean over trajectories of sum_h C_i (before the peak penalty)
  double constraint_violation = 0;  // max(0, c_i - Jhat_i^C), Jhat^C with the peak penalty
  double peak_violations = 0, alive_steps = 0;
  double lambda = 0;            // the agent's multiplier (0 for learners without one)
  std::vector<double> figures;  // per step figure: mean over trajectories of its sum (a property of the copy)
  double discounted_c = 0;      // Jhat_i^C (eq. lagrange_grad_lambda_est), the violation's input
};

// Chat_i = C_i - M * 1[K_i < k_i] (eq. new_peak); C_i = 0 for an agent without average constraint.
// With `ramp` > 0 the indicator becomes a ramp of that width (a learner's surrogate, never a
// reported figure): Chat_i = C_i - M * clamp((k_i + ramp - K_i) / ramp, 0, 1). The ramp is 1
// wherever the indicator is, so a team that keeps the ramped constraint keeps the peak one too.
void penalised_utility(const RolloutBuffer& batch, int agent, const env::AgentConstraint& constraint,
                       double peak_penalty, std::vector<double>& chat, double ramp = 0.0);

// Figures of agent `agent` in `batch`; `chat` is its penalised utility (penalised_utility).
AgentFigures agent_figures(const RolloutBuffer& batch, int agent, const env::AgentConstraint& constraint, double gamma,
                           std::span<const double> chat);

// Team figures from every agent's figures, agent 0 first.
struct TeamFigures {
  double objective_return = 0, utility_return = 0, constraint_violation = 0;
  double peak_violation_rate = 0, lambda_mean = 0;
  double alive_steps = 0;  // summed over agents
  NamedFigures per_type;
};
// `types[i]` is agent i's type; `figures` the task's step figures (each agent's
// AgentFigures::figures in that order). `shared_environment`: every agent's figures
// come from the same copies (evaluation, CMIX), so a step figure is agent 0's;
// otherwise (DePAint training: each agent its own copies) it is their mean.
TeamFigures combine_team_figures(std::span<const AgentFigures> agents, std::span<const std::string> types,
                                 std::span<const env::StepFigure> figures, bool shared_environment);

// The team figures (TeamFigures, or an EvaluationResult's) into an IterationStats or an
// EvaluationResult (same field names).
template <class In, class Out>
void assign_team_figures(const In& team, Out& out) {
  out.objective_return = team.objective_return;
  out.utility_return = team.utility_return;
  out.constraint_violation = team.constraint_violation;
  out.peak_violation_rate = team.peak_violation_rate;
  out.per_type = team.per_type;
}

// Every agent of `task` scored on one batch that all of them acted in (evaluation, CMIX).
TeamFigures team_figures_of_batch(const RolloutBuffer& batch, const env::BatchedTask& task, double peak_penalty,
                                  double gamma);

// The evaluation of one batch that every agent acted in: figures and their standard errors.
EvaluationResult evaluate_batch(const RolloutBuffer& batch, const env::BatchedTask& task, double peak_penalty,
                                double gamma);

}  // namespace depaint::algo
