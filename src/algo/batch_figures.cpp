// Moved verbatim from depaint.cpp's anonymous namespace so CMIX logs the same figures.
#include "algo/batch_figures.hpp"

namespace depaint::algo {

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

BatchFigures batch_figures(const RolloutBuffer& batch, int agent,
                           const env::AgentConstraint& constraint, double gamma,
                           std::span<const double> chat) {
  BatchFigures f;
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
  return f;
}

}  // namespace depaint::algo
