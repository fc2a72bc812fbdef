#include "nn/categorical.hpp"

#include <cmath>
#include <stdexcept>

namespace depaint::nn {

template <typename T>
void log_softmax(const Eigen::Ref<const Eigen::Matrix<T, -1, -1>>& logits,
                 Eigen::Ref<Eigen::Matrix<T, -1, -1>> log_probs) {
  if (logits.rows() != log_probs.rows() || logits.cols() != log_probs.cols()) {
    throw std::invalid_argument("log_softmax: shape mismatch");
  }
  // One column at a time with scalar reductions: no temporaries, and safe
  // even when log_probs aliases logits (all reads of a column precede its writes).
  for (Eigen::Index n = 0; n < logits.cols(); ++n) {
    const auto x = logits.col(n);
    // Shift by the max so exp() never overflows; the max term contributes
    // exp(0) = 1, so the log argument is >= 1 and never log(0).
    const T m = x.maxCoeff();
    const T log_s = std::log((x.array() - m).exp().sum());
    // (x - m) - log_s, not x - (m + log_s): m + log_s would round log_s
    // away at ulp(m) when |m| is large (float at 1e4: ulp ~ 1e-3).
    log_probs.col(n).array() = (x.array() - m) - log_s;
  }
}

template <typename T>
void weighted_log_prob_grad(const Eigen::Ref<const Eigen::Matrix<T, -1, -1>>& log_probs, const int* actions,
                            int action_stride, const T* weight, Eigen::Ref<Eigen::Matrix<T, -1, -1>> logits_grad) {
  if (log_probs.rows() != logits_grad.rows() || log_probs.cols() != logits_grad.cols()) {
    throw std::invalid_argument("weighted_log_prob_grad: shape mismatch");
  }
  const Eigen::Index A = log_probs.rows();
  for (Eigen::Index n = 0; n < log_probs.cols(); ++n) {
    const int a = actions[n * static_cast<Eigen::Index>(action_stride)];
    if (a < 0 || a >= A) throw std::out_of_range("weighted_log_prob_grad: action out of range");
    const T w = weight[n];
    // d/dz log softmax(z)_a = onehot(a) - softmax(z).
    logits_grad.col(n).array() = -w * log_probs.col(n).array().exp();
    logits_grad(a, n) += w;
  }
}

template <typename T>
void add_weighted_entropy_grad(const Eigen::Ref<const Eigen::Matrix<T, -1, -1>>& log_probs, const T* weight,
                               Eigen::Ref<Eigen::Matrix<T, -1, -1>> logits_grad) {
  if (logits_grad.rows() != log_probs.rows() || logits_grad.cols() != log_probs.cols())
    throw std::invalid_argument("add_weighted_entropy_grad: logits_grad must have the shape of log_probs");
  for (Eigen::Index n = 0; n < log_probs.cols(); ++n) {
    const T w = weight[n];
    if (w == T(0)) continue;
    T entropy = 0;
    for (Eigen::Index a = 0; a < log_probs.rows(); ++a) entropy -= std::exp(log_probs(a, n)) * log_probs(a, n);
    for (Eigen::Index a = 0; a < log_probs.rows(); ++a)
      logits_grad(a, n) -= w * std::exp(log_probs(a, n)) * (log_probs(a, n) + entropy);
  }
}

template void add_weighted_entropy_grad<float>(const Eigen::Ref<const Eigen::Matrix<float, -1, -1>>&, const float*,
                                               Eigen::Ref<Eigen::Matrix<float, -1, -1>>);
template void add_weighted_entropy_grad<double>(const Eigen::Ref<const Eigen::Matrix<double, -1, -1>>&, const double*,
                                                Eigen::Ref<Eigen::Matrix<double, -1, -1>>);

template void log_softmax<float>(const Eigen::Ref<const Eigen::Matrix<float, -1, -1>>&,
                                 Eigen::Ref<Eigen::Matrix<float, -1, -1>>);
template void log_softmax<double>(const Eigen::Ref<const Eigen::Matrix<double, -1, -1>>&,
                                  Eigen::Ref<Eigen::Matrix<double, -1, -1>>);
template void weighted_log_prob_grad<float>(const Eigen::Ref<const Eigen::Matrix<float, -1, -1>>&, const int*, int,
                                            const float*, Eigen::Ref<Eigen::Matrix<float, -1, -1>>);
template void weighted_log_prob_grad<double>(const Eigen::Ref<const Eigen::Matrix<double, -1, -1>>&, const int*, int,
                                             const double*, Eigen::Ref<Eigen::Matrix<double, -1, -1>>);

}  // namespace depaint::nn
