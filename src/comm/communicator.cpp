// The arithmetic every backend shares, beside its declaration (communicator.hpp).
#include "comm/communicator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace depaint::comm {

const char* round_name(Round round) {
  switch (round) {
    case Round::kTracking: return "tracking";
    case Round::kParameters: return "parameters";
  }
  return "unknown";
}

namespace {

inline double multiply_add(double w, double x, double acc) {
#if defined(FP_FAST_FMA)
  // Explicit fma: one rounding, by definition, whatever the optimiser does.
  return std::fma(w, x, acc);
#else
  // No hardware fma on this target, so the compiler cannot contract this.
  return acc + w * x;
#endif
}

}  // namespace

void weighted_sum(std::span<const double> weights, std::span<const float* const> vectors, float* out, std::size_t len) {
  if (weights.size() != vectors.size()) {
    throw std::invalid_argument("weighted_sum: " + std::to_string(weights.size()) + " weights for " +
                                std::to_string(vectors.size()) + " vectors");
  }
  // Chunked so the double accumulators stay in L1 and the inner loops vectorise;
  // every element still sees the terms in the given order.
  constexpr std::size_t kChunk = 512;
  double acc[kChunk];
  for (std::size_t base = 0; base < len; base += kChunk) {
    const std::size_t m = std::min(kChunk, len - base);
    std::fill(acc, acc + m, 0.0);
    for (std::size_t s = 0; s < vectors.size(); ++s) {
      const double w = weights[s];
      const float* x = vectors[s] + base;
      for (std::size_t t = 0; t < m; ++t) acc[t] = multiply_add(w, static_cast<double>(x[t]), acc[t]);
    }
    for (std::size_t t = 0; t < m; ++t) out[base + t] = static_cast<float>(acc[t]);
  }
}

void running_sum_mix(std::span<const SumTerm> terms, float* out, std::size_t len) {
  constexpr std::size_t kChunk = 512;
  double acc[kChunk];
  for (std::size_t base = 0; base < len; base += kChunk) {
    const std::size_t m = std::min(kChunk, len - base);
    std::fill(acc, acc + m, 0.0);
    for (const SumTerm& term : terms) {
      const double w = term.weight;
      if (term.own != nullptr) {
        const float* x = term.own + base;
        for (std::size_t t = 0; t < m; ++t) acc[t] = multiply_add(w, static_cast<double>(x[t]), acc[t]);
      } else {
        const double* sum = term.sum + base;
        double* last = term.last + base;
        for (std::size_t t = 0; t < m; ++t) {
          acc[t] = multiply_add(w, sum[t] - last[t], acc[t]);
          last[t] = sum[t];
        }
      }
    }
    for (std::size_t t = 0; t < m; ++t) out[base + t] = static_cast<float>(acc[t]);
  }
}

}  // namespace depaint::comm
