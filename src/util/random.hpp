// Portable randomness shared by every room. Everything here is specified bit
// for bit by the C++ standard or by the code itself (std::mt19937_64's output
// is fixed by the standard; std::uniform_real_distribution's is not), so the
// same seed gives the same run with any standard library.
#pragma once

#include <cstdint>
#include <random>

namespace depaint::util {

// splitmix64 finaliser: spreads every input bit over the whole word.
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// Several words into one seed. Chained mixing (not a sum), so that
// (a, b + 1, c) and (a, b, c + 1) do not coincide. The tasks seed copy c of
// agent-environment stream b with mix_seed(seed, b, c); the learners derive
// their generators with mix_seed(seed, purpose) and mix_seed(seed, agent, purpose).
inline std::uint64_t mix_seed(std::uint64_t a, std::uint64_t b = 0, std::uint64_t c = 0) {
  return splitmix64(splitmix64(splitmix64(a) ^ b) ^ c);
}

// A 64-bit word as a uniform in [0, 1) on the 2^-53 grid: its top 53 bits scaled exactly.
inline double unit_interval(std::uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1.0p-53; }

// Uniform in [0, 1) on the 2^-53 grid.
inline double uniform01(std::mt19937_64& rng) { return unit_interval(rng()); }

// Uniform in [lo, hi). For [-1, 1) the result is exact (no rounding).
inline double uniform(std::mt19937_64& rng, double lo, double hi) { return lo + (hi - lo) * uniform01(rng); }

}  // namespace depaint::util
