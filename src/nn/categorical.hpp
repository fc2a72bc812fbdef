// Softmax policies over discrete actions: numerically safe log-softmax and the
// gradient of a weighted sum of log-probabilities with respect to the logits.
#pragma once

#include <Eigen/Core>

namespace depaint::nn {

// logits (A x N) -> log_probs (A x N), column-wise log-softmax (max-shifted).
template <typename T>
void log_softmax(const Eigen::Ref<const Eigen::Matrix<T, -1, -1>>& logits,
                 Eigen::Ref<Eigen::Matrix<T, -1, -1>> log_probs);

// For L = sum_n weight[n] * log p(action[n] | column n), write dL/dlogits:
// column n = weight[n] * (onehot(action[n]) - p_n), p_n = exp(log_probs column n).
template <typename T>
void weighted_log_prob_grad(const Eigen::Ref<const Eigen::Matrix<T, -1, -1>>& log_probs, const int* actions,
                            int action_stride, const T* weight, Eigen::Ref<Eigen::Matrix<T, -1, -1>> logits_grad);

// For L = sum_n weight[n] * H_n, H_n = -sum_a p_a log p_a the entropy of column n, ADD
// dL/dlogits to logits_grad: column n += weight[n] * (-p_n * (log p_n + H_n)). Columns with
// weight 0 are skipped.
template <typename T>
void add_weighted_entropy_grad(const Eigen::Ref<const Eigen::Matrix<T, -1, -1>>& log_probs, const T* weight,
                               Eigen::Ref<Eigen::Matrix<T, -1, -1>> logits_grad);

}  // namespace depaint::nn
