// Portable per-copy randomness for the tasks. Everything here is specified bit
// for bit by the C++ standard or by the code itself (std::mt19937_64's output
// is fixed by the standard; std::uniform_real_distribution's is not), so the
// same seed gives the same episode with any standard library.
#pragma once

#include <cstdint>
#include <random>

namespace depaint::env {

// splitmix64 finaliser: spreads every input bit over the whole word, so
// neighbouring (seed, stream, copy) triples get unrelated generator states.
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// Seed of copy `copy` of agent-environment `stream`. Chained mixing (not a sum)
// so that (seed, stream + 1, b) and (seed, stream, b + 1) do not coincide.
inline std::uint64_t copy_seed(std::uint64_t seed, std::uint64_t stream, std::uint64_t copy) {
  return splitmix64(splitmix64(splitmix64(seed) ^ stream) ^ copy);
}

// Uniform in [0, 1) on the 2^-53 grid: the top 53 bits scaled exactly.
inline double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

// Uniform in [lo, hi). For [-1, 1) the result is exact (no rounding).
inline double uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * uniform01(rng);
}

}  // namespace depaint::env
