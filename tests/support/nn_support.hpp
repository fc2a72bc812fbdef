// Test helpers for the network tests (nn_*): random inputs.
#pragma once

#include <random>

#include "nn/mlp.hpp"

namespace depaint::testing {

// r x c matrix of N(0, scale^2) draws, filled in storage (column-major) order.
template <typename T = double>
nn::Matrix<T> random_matrix(Eigen::Index r, Eigen::Index c, std::mt19937_64& rng, double scale = 1.0) {
  std::normal_distribution<double> nd(0.0, scale);
  nn::Matrix<T> m(r, c);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<T>(nd(rng));
  return m;
}

}  // namespace depaint::testing
