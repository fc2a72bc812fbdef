// Advantage estimators on a batch laid out time-major: index h * B + b for
// step h of trajectory b. `alive[h*B+b]` says step h of trajectory b happened
// (0 after its episode ended); `terminal[h*B+b]` says the episode ended AT step h.
// `values` holds V(s_h) for h = 0..H (the extra row H is the state after the
// last step, used to bootstrap a truncated trajectory).
#pragma once

#include <cstdint>
#include <span>

namespace depaint::algo {

struct BatchShape {
  int horizon = 0;  // H
  int batch = 0;    // B
};

// Reward-to-go minus baseline (the paper's REINFORCE with a critic baseline):
// A_h = sum_{h' >= h, alive} gamma^(h'-h) x_h' - V(s_h). No bootstrap: the
// paper's estimator is the finite-horizon sum.
void reinforce_advantages(BatchShape shape, double gamma, std::span<const double> x, std::span<const double> values,
                          std::span<const std::uint8_t> alive, std::span<double> advantages);

// GAE(gamma, lambda) on TD residuals delta_h = x_h + gamma * V(s_{h+1}) * (1 - terminal_h) - V(s_h);
// a trajectory cut by the horizon bootstraps from V(s_H).
void gae_advantages(BatchShape shape, double gamma, double lambda, std::span<const double> x,
                    std::span<const double> values, std::span<const std::uint8_t> alive,
                    std::span<const std::uint8_t> terminal, std::span<double> advantages);

// TD(0) regression targets y_h = x_h + gamma * V(s_{h+1}) * (1 - terminal_h).
// At the last step h = H - 1 a trajectory that did not terminate bootstraps
// from V(s_H) only if `bootstrap_horizon`: false makes the horizon an end, so
// V estimates the finite-horizon return-to-go that REINFORCE subtracts it from.
void td0_targets(BatchShape shape, double gamma, std::span<const double> x, std::span<const double> values,
                 std::span<const std::uint8_t> terminal, bool bootstrap_horizon, std::span<double> targets);

// Per-trajectory discounted sum  sum_{h alive} gamma^h x_h  (length B).
void discounted_returns(BatchShape shape, double gamma, std::span<const double> x, std::span<const std::uint8_t> alive,
                        std::span<double> returns);

}  // namespace depaint::algo
