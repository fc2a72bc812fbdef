#include "nn/adam.hpp"

#include <cmath>
#include <stdexcept>

namespace depaint::nn {

template <typename T>
Adam<T>::Adam(Eigen::Index num_params, Options options)
    : options_(options), m_(Eigen::Matrix<T, -1, 1>::Zero(num_params)), v_(Eigen::Matrix<T, -1, 1>::Zero(num_params)) {
  if (num_params < 0) throw std::invalid_argument("Adam: negative parameter count");
}

template <typename T>
void Adam<T>::step(T* params, const T* grad) {
  const Eigen::Index size = m_.size();
  Eigen::Map<Eigen::Matrix<T, -1, 1>> p(params, size);
  Eigen::Map<const Eigen::Matrix<T, -1, 1>> g(grad, size);
  ++t_;
  const T b1 = static_cast<T>(options_.beta1);
  const T b2 = static_cast<T>(options_.beta2);
  // Bias corrections in double: beta^t for large t loses little either way,
  // but double keeps float and double runs closer to the same formula.
  const double bc1 = 1.0 - std::pow(options_.beta1, static_cast<double>(t_));
  const double bc2 = 1.0 - std::pow(options_.beta2, static_cast<double>(t_));
  // PyTorch order: denom = sqrt(v)/sqrt(bc2) + eps; p -= (lr/bc1) * m / denom.
  const T step_size = static_cast<T>(options_.lr / bc1);
  const T sqrt_bc2 = static_cast<T>(std::sqrt(bc2));
  const T eps = static_cast<T>(options_.eps);
  m_ = b1 * m_ + (T(1) - b1) * g;
  v_ = b2 * v_ + (T(1) - b2) * g.cwiseAbs2();
  p.array() -= step_size * m_.array() / (v_.array().sqrt() / sqrt_bc2 + eps);
}

template class Adam<float>;
template class Adam<double>;

}  // namespace depaint::nn
