// RMSprop on one flat parameter vector (PyTorch's formulation, no momentum,
// not centered): v = alpha * v + (1 - alpha) * g^2; p -= lr * g / (sqrt(v) + eps).
#pragma once

#include <Eigen/Core>

namespace depaint::nn {

template <typename T>
class RmsProp {
 public:
  struct Options {
    double lr = 5e-4;
    double alpha = 0.99;
    double eps = 1e-5;
  };
  RmsProp(Eigen::Index num_params, Options options);
  // Gradient DESCENT step.
  void step(T* params, const T* grad);
  long steps_taken() const { return t_; }

 private:
  Options options_;
  Eigen::Matrix<T, -1, 1> v_;
  long t_ = 0;
};

extern template class RmsProp<float>;
extern template class RmsProp<double>;

}  // namespace depaint::nn
