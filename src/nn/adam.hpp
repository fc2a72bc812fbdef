// Adam on one flat parameter vector (Kingma & Ba; PyTorch defaults).
#pragma once

#include <Eigen/Core>

namespace depaint::nn {

template <typename T>
class Adam {
 public:
  struct Options {
    double lr = 1e-3;
    double beta1 = 0.9;
    double beta2 = 0.999;
    double eps = 1e-8;
  };
  Adam(Eigen::Index num_params, Options options);
  // Gradient DESCENT step: params -= lr * mhat / (sqrt(vhat) + eps).
  void step(T* params, const T* grad);
  long steps_taken() const { return t_; }
  // State, for checkpoints.
  Eigen::Matrix<T, -1, 1>& first_moment() { return m_; }
  Eigen::Matrix<T, -1, 1>& second_moment() { return v_; }
  void set_steps_taken(long t) { t_ = t; }

 private:
  Options options_;
  Eigen::Matrix<T, -1, 1> m_, v_;
  long t_ = 0;
};

extern template class Adam<float>;
extern template class Adam<double>;

}  // namespace depaint::nn
