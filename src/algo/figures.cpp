#include "algo/figures.hpp"

#include <algorithm>
#include <cmath>
#include <map>

namespace depaint::algo {

NonFiniteError::NonFiniteError(int agent_, int iteration_, const std::string& quantity_)
    : std::runtime_error("non-finite " + quantity_ + " at agent " + std::to_string(agent_) + ", iteration " +
                         std::to_string(iteration_) +
                         " (the update was not applied; lower the learning rates or tighten "
                         "the clipping)"),
      agent(agent_),
      iteration(iteration_),
      quantity(quantity_) {}

void penalised_utility(const RolloutBuffer& batch, int agent, const env::AgentConstraint& constraint,
                       double peak_penalty, std::vector<double>& chat, double ramp) {
  const int n = batch.num_agents;
  for (std::size_t k = 0; k < chat.size(); ++k) {
    const std::size_t idx = k * n + agent;
    const double c = constraint.has_average ? batch.utility[idx] : 0.0;
    const double margin = batch.peak_margin[idx];
    const double penalty = ramp > 0
                               ? peak_penalty * std::clamp((constraint.peak_threshold + ramp - margin) / ramp, 0.0, 1.0)
                               : (margin < constraint.peak_threshold ? peak_penalty : 0.0);
    chat[k] = batch.alive[k] ? c - penalty : 0.0;
  }
}

AgentFigures agent_figures(const RolloutBuffer& batch, int agent, const env::AgentConstraint& constraint, double gamma,
                           std::span<const double> chat) {
  AgentFigures f;
  const int n = batch.num_agents, nf = batch.num_figures;
  f.figures.assign(static_cast<std::size_t>(nf), 0.0);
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
      for (int g = 0; g < nf; ++g) f.figures[g] += batch.figures[k * nf + g];  // of the copy, not of the agent
      if (batch.peak_margin[idx] < constraint.peak_threshold) f.peak_violations += 1;
    }
    discount *= gamma;
  }
  f.objective /= batch.batch;
  f.utility /= batch.batch;
  f.discounted_c /= batch.batch;
  for (double& g : f.figures) g /= batch.batch;
  const double threshold = constraint.has_average ? constraint.average_threshold : 0.0;
  f.constraint_violation = std::max(0.0, threshold - f.discounted_c);
  return f;
}

TeamFigures combine_team_figures(std::span<const AgentFigures> agents, std::span<const std::string> types,
                                 std::span<const env::StepFigure> figures, bool shared_environment) {
  TeamFigures t;
  const int n = static_cast<int>(agents.size());
  std::map<std::string, double> by_type;
  std::vector<std::string> type_order;
  double peak = 0;
  std::vector<double> step_figures(figures.size(), 0.0);
  for (int i = 0; i < n; ++i) {
    const AgentFigures& f = agents[i];
    t.objective_return += f.objective;
    t.utility_return += f.utility;
    t.constraint_violation += f.constraint_violation / n;
    peak += f.peak_violations;
    t.alive_steps += f.alive_steps;
    t.lambda_mean += f.lambda / n;
    if (f.figures.size() != figures.size())
      throw std::logic_error("combine_team_figures: agent " + std::to_string(i) + " has " +
                             std::to_string(f.figures.size()) + " step figures, the task " +
                             std::to_string(figures.size()));
    for (std::size_t g = 0; g < figures.size(); ++g) {
      if (shared_environment) {
        if (i == 0) step_figures[g] = f.figures[g];
      } else {
        step_figures[g] += f.figures[g] / n;  // each agent's own copies, averaged
      }
    }
    const std::string& type = types[i];
    if (!by_type.count(type)) type_order.push_back(type);
    by_type[type] += f.objective;
  }
  t.peak_violation_rate = t.alive_steps > 0 ? peak / t.alive_steps : 0.0;
  if (type_order.size() > 1)
    for (const auto& name : type_order) t.per_type.emplace_back(name + "_return", by_type[name]);
  for (std::size_t g = 0; g < figures.size(); ++g) t.per_type.emplace_back(figures[g].column, step_figures[g]);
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
  return combine_team_figures(agents, types, task.step_figures(), true);
}

namespace {

// Standard error of the mean of `values`.
double standard_error(const std::vector<double>& values) {
  const double n = static_cast<double>(values.size());
  if (values.size() < 2) return 0.0;
  double mean = 0;
  for (double v : values) mean += v / n;
  double ss = 0;
  for (double v : values) ss += (v - mean) * (v - mean);
  return std::sqrt(ss / (n - 1) / n);
}

}  // namespace

EvaluationResult evaluate_batch(const RolloutBuffer& batch, const env::BatchedTask& task, double peak_penalty,
                                double gamma) {
  const TeamFigures team = team_figures_of_batch(batch, task, peak_penalty, gamma);
  EvaluationResult r;
  r.episodes = batch.batch;
  assign_team_figures(team, r);

  // Per-episode values whose means are the figures (or their linearisation).
  const int n = batch.num_agents, episodes = batch.batch, nf = batch.num_figures;
  std::vector<double> objective(episodes, 0.0), utility(episodes, 0.0), violation(episodes, 0.0);
  std::vector<double> peak(episodes, 0.0), steps(episodes, 0.0);
  std::vector<std::vector<double>> step_figures(static_cast<std::size_t>(nf), std::vector<double>(episodes, 0.0));
  std::map<std::string, std::vector<double>> by_type;
  std::vector<double> chat(static_cast<std::size_t>(batch.horizon) * episodes);
  for (int i = 0; i < n; ++i) {
    const auto& constraint = task.constraint(i);
    penalised_utility(batch, i, constraint, peak_penalty, chat);
    const AgentFigures f = agent_figures(batch, i, constraint, gamma, chat);
    const double threshold = constraint.has_average ? constraint.average_threshold : 0.0;
    const bool binding = threshold > f.discounted_c;  // d violation / d Jhat^C_i = -1/n here, 0 elsewhere
    auto& type_returns = by_type[task.agent_type(i)];
    type_returns.resize(episodes, 0.0);
    double discount = 1.0;
    for (int h = 0; h < batch.horizon; ++h) {
      for (int b = 0; b < episodes; ++b) {
        const std::size_t k = batch.index(h, b);
        if (!batch.alive[k]) continue;
        const std::size_t idx = k * n + i;
        objective[b] += batch.reward[idx];
        type_returns[b] += batch.reward[idx];
        utility[b] += constraint.has_average ? batch.utility[idx] : 0.0;
        if (binding) violation[b] -= discount * chat[k] / n;
        steps[b] += 1;
        if (batch.peak_margin[idx] < constraint.peak_threshold) peak[b] += 1;
        if (i == 0)
          for (int g = 0; g < nf; ++g) step_figures[g][b] += batch.figures[k * nf + g];
      }
      discount *= gamma;
    }
  }
  r.standard_error.objective_return = standard_error(objective);
  r.standard_error.utility_return = standard_error(utility);
  r.standard_error.constraint_violation = standard_error(violation);
  // Ratio of sums: residuals V_b - rate * S_b over the mean S.
  double mean_steps = 0;
  for (double s : steps) mean_steps += s / episodes;
  std::vector<double> residual(episodes);
  for (int b = 0; b < episodes; ++b)
    residual[b] = mean_steps > 0 ? (peak[b] - r.peak_violation_rate * steps[b]) / mean_steps : 0.0;
  r.standard_error.peak_violation_rate = standard_error(residual);
  // In per_type's order: the type returns, then the step figures.
  const std::vector<env::StepFigure>& figures = task.step_figures();
  for (const auto& [name, value] : r.per_type) {
    const std::string type = name.size() > 7 ? name.substr(0, name.size() - 7) : "";  // "<type>_return"
    std::size_t g = 0;
    while (g < figures.size() && figures[g].column != name) ++g;
    if (g < figures.size())
      r.standard_error.per_type.emplace_back(name, standard_error(step_figures[g]));
    else if (by_type.count(type))
      r.standard_error.per_type.emplace_back(name, standard_error(by_type[type]));
  }
  return r;
}

}  // namespace depaint::algo
