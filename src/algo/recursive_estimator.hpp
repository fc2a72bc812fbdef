// The weight a_t of the fresh estimate in DePAint's recursive estimator
//   uhat^t = a_t u^t + (1 - a_t) (uhat^(t-1) + u^t - ubar^t)   (and vhat^t alike),
// ubar^t being the estimate at theta^(t-1) on the new batch with the importance weights omega.
// With a constant a_t = beta this is the paper's momentum (eq. momentum_obj_grad), which is
// STORM's recursion with a constant weight; recursive_estimator = storm takes STORM's decaying weight
// a_t = min(1, storm_c * t^(-2/3)) instead (docs/algorithm.md, "recursive_estimator = storm");
// recursive_estimator = page takes PAGE's coin: a_t = 1 with probability page_probability, else 0
// (docs/algorithm.md, "recursive_estimator = page").
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "algo/depaint_options.hpp"
#include "util/random.hpp"

namespace depaint::algo {

// PAGE's coin at iteration t: a function of the run's seed and t alone, so every agent (and every MPI
// rank) draws the same one without a message, and a resumed run draws what the direct run drew.
inline bool page_refreshes(std::uint64_t seed, int t, double probability) {
  constexpr std::uint64_t kPageStream = 0x9a6e;
  return util::unit_interval(util::mix_seed(seed, kPageStream, static_cast<std::uint64_t>(t))) < probability;
}

// a_t at iteration t >= 1 of the run with this seed (a_t = 1: uhat^t = u^t, the pass at theta^(t-1)
// is skipped).
inline double estimator_weight(const DepaintOptions& options, std::uint64_t seed, int t) {
  switch (options.recursive_estimator) {
    case Estimator::kMomentum: return options.beta;
    case Estimator::kStorm:
      return std::min(1.0, options.storm_c * std::pow(static_cast<double>(std::max(t, 1)), -2.0 / 3.0));
    case Estimator::kPage: return page_refreshes(seed, t, options.page_probability) ? 1.0 : 0.0;
  }
  return options.beta;
}

}  // namespace depaint::algo
