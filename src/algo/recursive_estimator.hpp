// The weight a_t of the fresh estimate in DePAint's recursive estimator
//   uhat^t = a_t u^t + (1 - a_t) (uhat^(t-1) + u^t - ubar^t)   (and vhat^t alike),
// ubar^t being the estimate at theta^(t-1) on the new batch with the importance weights omega.
// With a constant a_t = beta this is the paper's momentum (eq. momentum_obj_grad), which is
// STORM's recursion with a constant weight; recursive_estimator = storm takes STORM's decaying weight
// a_t = min(1, storm_c * t^(-2/3)) instead (docs/algorithm.md, "recursive_estimator = storm").
#pragma once

#include <algorithm>
#include <cmath>

#include "algo/depaint_options.hpp"

namespace depaint::algo {

// a_t at iteration t >= 1 (a_t = 1: uhat^t = u^t, the pass at theta^(t-1) is skipped).
inline double estimator_weight(const DepaintOptions& options, int t) {
  if (options.recursive_estimator == Estimator::kMomentum) return options.beta;
  return std::min(1.0, options.storm_c * std::pow(static_cast<double>(std::max(t, 1)), -2.0 / 3.0));
}

}  // namespace depaint::algo
