#include "nn/rmsprop.hpp"

#include <stdexcept>

namespace depaint::nn {

template <typename T>
RmsProp<T>::RmsProp(Eigen::Index num_params, Options options)
    : options_(options), v_(Eigen::Matrix<T, -1, 1>::Zero(num_params)) {
  if (num_params < 0) throw std::invalid_argument("RmsProp: negative parameter count");
}

template <typename T>
void RmsProp<T>::step(T* params, const T* grad) {
  const Eigen::Index size = v_.size();
  Eigen::Map<Eigen::Matrix<T, -1, 1>> p(params, size);
  Eigen::Map<const Eigen::Matrix<T, -1, 1>> g(grad, size);
  ++t_;
  const T alpha = static_cast<T>(options_.alpha);
  const T lr = static_cast<T>(options_.lr);
  const T eps = static_cast<T>(options_.eps);
  v_ = alpha * v_ + (T(1) - alpha) * g.cwiseAbs2();
  p.array() -= lr * g.array() / (v_.array().sqrt() + eps);
}

template class RmsProp<float>;
template class RmsProp<double>;

}  // namespace depaint::nn
