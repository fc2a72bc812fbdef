#include "algo/advantages.hpp"

#include <cstddef>

namespace depaint::algo {

namespace {
std::size_t at(BatchShape s, int h, int b) { return static_cast<std::size_t>(h) * s.batch + b; }
}  // namespace

void reinforce_advantages(BatchShape shape, double gamma, std::span<const double> x, std::span<const double> values,
                          std::span<const std::uint8_t> alive, std::span<double> advantages) {
  for (int b = 0; b < shape.batch; ++b) {
    double to_go = 0.0;
    for (int h = shape.horizon - 1; h >= 0; --h) {
      const std::size_t k = at(shape, h, b);
      if (!alive[k]) {
        to_go = 0.0;
        advantages[k] = 0.0;
        continue;
      }
      to_go = x[k] + gamma * to_go;
      advantages[k] = to_go - values[k];
    }
  }
}

void gae_advantages(BatchShape shape, double gamma, double lambda, std::span<const double> x,
                    std::span<const double> values, std::span<const std::uint8_t> alive,
                    std::span<const std::uint8_t> terminal, std::span<double> advantages) {
  for (int b = 0; b < shape.batch; ++b) {
    double next_advantage = 0.0;
    for (int h = shape.horizon - 1; h >= 0; --h) {
      const std::size_t k = at(shape, h, b);
      if (!alive[k]) {
        next_advantage = 0.0;
        advantages[k] = 0.0;
        continue;
      }
      const double continues = terminal[k] ? 0.0 : 1.0;
      const double delta = x[k] + gamma * values[at(shape, h + 1, b)] * continues - values[k];
      next_advantage = delta + gamma * lambda * continues * next_advantage;
      advantages[k] = next_advantage;
    }
  }
}

void td0_targets(BatchShape shape, double gamma, std::span<const double> x, std::span<const double> values,
                 std::span<const std::uint8_t> terminal, bool bootstrap_horizon, std::span<double> targets) {
  for (int h = 0; h < shape.horizon; ++h) {
    const bool last = h == shape.horizon - 1;
    for (int b = 0; b < shape.batch; ++b) {
      const std::size_t k = at(shape, h, b);
      const double continues = terminal[k] || (last && !bootstrap_horizon) ? 0.0 : 1.0;
      targets[k] = x[k] + gamma * values[at(shape, h + 1, b)] * continues;
    }
  }
}

void discounted_returns(BatchShape shape, double gamma, std::span<const double> x, std::span<const std::uint8_t> alive,
                        std::span<double> returns) {
  for (int b = 0; b < shape.batch; ++b) {
    double sum = 0.0, discount = 1.0;
    for (int h = 0; h < shape.horizon; ++h) {
      const std::size_t k = at(shape, h, b);
      if (alive[k]) sum += discount * x[k];
      discount *= gamma;
    }
    returns[b] = sum;
  }
}

}  // namespace depaint::algo
