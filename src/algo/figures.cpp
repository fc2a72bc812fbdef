#include "algo/figures.hpp"

#include <algorithm>
#include <map>

namespace depaint::algo {

NonFiniteError::NonFiniteError(int agent_, int iteration_, const std::string& quantity_)
    : std::runtime_error("non-finite " + quantity_ + " at agent " + std::to_string(agent_) +
                         ", iteration " + std::to_string(iteration_) +
                         " (the update was not applied; lower the learning rates or tighten "
                         "the clipping)"),
      agent(agent_), iteration(iteration_), quantity(quantity_) {}

void penalised_utility(const RolloutBuffer& batch, int agent, const env::AgentConstraint& constraint,
                       double peak_penalty, std::vector<double>& chat) {
  const int n = batch.num_agents;
  for (std::size_t k = 0; k < chat.size(); ++k) {
    const std::size_t idx = k * n + agent;
    const double c = constraint.has_average ? batch.utility[idx] : 0.0;
    const bool peak_broken = batch.peak_margin[idx] < constraint.peak_threshold;
    chat[k] = batch.alive[k] ? c - (peak_broken ? peak_penalty : 0.0) : 0.0;
  }
}

AgentFigures agent_figures(const RolloutBuffer& batch, int agent, const env::AgentConstraint& constraint,
                           double gamma, std::span<const double> chat) {
  AgentFigures f;
  const int n = batch.num_agents;
  double discount = 1.0;
  for (int h = 0; h < batch.horizon; ++h) {
    for (int b = 0; b < batch.batch; ++b) {
      const std::size_t k = batch.index(h, b);
      if (!batch.alive[k]) continue;
      const std::size_t idx = k * n + agent;
      f.objective += batch.reward[idx];
      f.utility += constraint.has_average ? batch.utility[idx] : 0.0;
      f.discounted_c += discount * chat[k];
      f.alive_steps += 1;
      f.captures += batch.capture_count[k];  // a property of the copy, not of the agent
      if (batch.peak_margin[idx] < constraint.peak_threshold) f.peak_violations += 1;
    }
    discount *= gamma;
  }
  f.objective /= batch.batch;
  f.utility /= batch.batch;
  f.discounted_c /= batch.batch;
  f.captures /= batch.batch;
  const double threshold = constraint.has_average ? constraint.average_threshold : 0.0;
  f.constraint_violation = std::max(0.0, threshold - f.discounted_c);
  return f;
}

TeamFigures combine_team_figures(std::span<const AgentFigures> agents, std::span<const std::string> types,
                                 bool has_captures, bool shared_environment) {
  TeamFigures t;
  const int n = static_cast<int>(agents.size());
  std::map<std::string, double> by_type;
  std::vector<std::string> type_order;
  double peak = 0, captures = 0;
  for (int i = 0; i < n; ++i) {
    const AgentFigures& f = agents[i];
    t.objective_return += f.objective;
    t.utility_return += f.utility;
    t.constraint_violation += f.constraint_violation / n;
    peak += f.peak_violations;
    t.alive_steps += f.alive_steps;
    t.lambda_mean += f.lambda / n;
    if (shared_environment) {
      if (i == 0) captures = f.captures;
    } else {
      captures += f.captures / n;  // each agent's own copies, averaged
    }
    const std::string& type = types[i];
    if (!by_type.count(type)) type_order.push_back(type);
    by_type[type] += f.objective;
  }
  t.peak_violation_rate = t.alive_steps > 0 ? peak / t.alive_steps : 0.0;
  if (type_order.size() > 1)
    for (const auto& name : type_order) t.per_type.emplace_back(name + "_return", by_type[name]);
  if (has_captures) t.per_type.emplace_back("capture_rate", captures);
  return t;
}

TeamFigures team_figures_of_batch(const RolloutBuffer& batch, const env::BatchedTask& task, double peak_penalty,
                                  double gamma) {
  const int n = batch.num_agents;
  std::vector<double> chat(static_cast<std::size_t>(batch.horizon) * batch.batch);
  std::vector<AgentFigures> agents;
  std::vector<std::string> types;
  for (int i = 0; i < n; ++i) {
    const auto& constraint = task.constraint(i);
    penalised_utility(batch, i, constraint, peak_penalty, chat);
    agents.push_back(agent_figures(batch, i, constraint, gamma, chat));
    types.push_back(task.agent_type(i));
  }
  return combine_team_figures(agents, types, task.has_captures(), true);
}

EvaluationResult evaluation_result(const TeamFigures& team, int episodes) {
  EvaluationResult r;
  r.episodes = episodes;
  r.objective_return = team.objective_return;
  r.utility_return = team.utility_return;
  r.constraint_violation = team.constraint_violation;
  r.peak_violation_rate = team.peak_violation_rate;
  r.per_type = team.per_type;
  return r;
}

}  // namespace depaint::algo
