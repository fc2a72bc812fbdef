#include "nn/mlp.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "util/random.hpp"

namespace depaint::nn {

using util::uniform01;  // portable: std::uniform_real_distribution is implementation-defined

template <typename T>
Mlp<T>::Mlp(std::vector<int> sizes) : sizes_(std::move(sizes)) {
  if (sizes_.size() < 2) throw std::invalid_argument("Mlp: need at least {in, out} sizes");
  for (int s : sizes_) {
    if (s <= 0) throw std::invalid_argument("Mlp: layer sizes must be positive, got " + std::to_string(s));
  }
  offsets_.resize(sizes_.size() - 1);
  Eigen::Index off = 0;
  for (int l = 0; l < num_layers(); ++l) {
    offsets_[l] = off;
    off += static_cast<Eigen::Index>(sizes_[l + 1]) * sizes_[l] + sizes_[l + 1];
  }
  num_params_ = off;
}

template <typename T>
Eigen::Map<Matrix<T>> Mlp<T>::weight(T* flat, int layer) const {
  return {flat + offsets_[layer], sizes_[layer + 1], sizes_[layer]};
}
template <typename T>
Eigen::Map<const Matrix<T>> Mlp<T>::weight(const T* flat, int layer) const {
  return {flat + offsets_[layer], sizes_[layer + 1], sizes_[layer]};
}
template <typename T>
Eigen::Map<Vector<T>> Mlp<T>::bias(T* flat, int layer) const {
  return {flat + offsets_[layer] + Eigen::Index{sizes_[layer + 1]} * sizes_[layer], sizes_[layer + 1]};
}
template <typename T>
Eigen::Map<const Vector<T>> Mlp<T>::bias(const T* flat, int layer) const {
  return {flat + offsets_[layer] + Eigen::Index{sizes_[layer + 1]} * sizes_[layer], sizes_[layer + 1]};
}

template <typename T>
void Mlp<T>::init(T* flat, std::mt19937_64& rng) const {
  // Draws follow the flat layout (W_0 column-major, b_0, W_1, ...), so the
  // same seed gives the same bits for a given architecture.
  for (int l = 0; l < num_layers(); ++l) {
    const double bound = 1.0 / std::sqrt(static_cast<double>(sizes_[l]));
    const Eigen::Index count = Eigen::Index{sizes_[l + 1]} * sizes_[l] + sizes_[l + 1];
    T* p = flat + offsets_[l];
    for (Eigen::Index i = 0; i < count; ++i) {
      p[i] = static_cast<T>(bound * (2.0 * uniform01(rng) - 1.0));
    }
  }
}

template <typename T>
void Mlp<T>::prepare(MlpWorkspace<T>& ws, Eigen::Index capacity) const {
  if (capacity < 0) throw std::invalid_argument("Mlp::prepare: negative capacity");
  const int L = num_layers();
  ws.act.resize(L);
  ws.delta.resize(L);
  for (int l = 0; l < L; ++l) {
    ws.act[l].resize(sizes_[l + 1], capacity);
    ws.delta[l].resize(sizes_[l + 1], capacity);
  }
  ws.input_grad.resize(sizes_.front(), capacity);
  ws.capacity = capacity;
  ws.cols = 0;
}

template <typename T>
void Mlp<T>::forward(const T* flat, const Eigen::Ref<const Matrix<T>>& input, MlpWorkspace<T>& ws,
                     Eigen::Index first) const {
  const Eigen::Index n = input.cols();
  if (input.rows() != input_dim()) throw std::invalid_argument("Mlp::forward: input rows != input_dim");
  if (first < 0 || first + n > ws.capacity || static_cast<int>(ws.act.size()) != num_layers()) {
    throw std::invalid_argument("Mlp::forward: workspace not prepared for this batch");
  }
  const int L = num_layers();
  for (int l = 0; l < L; ++l) {
    auto out = ws.act[l].middleCols(first, n);
    // noalias(): the product writes straight into the preallocated block
    // instead of a temporary.
    if (l == 0) {
      out.noalias() = weight(flat, 0) * input;
    } else {
      out.noalias() = weight(flat, l) * ws.act[l - 1].middleCols(first, n);
    }
    if (l + 1 < L)
      out = (out.colwise() + bias(flat, l)).cwiseMax(T(0));  // bias and ReLU in one pass over the block
    else
      out.colwise() += bias(flat, l);
  }
  ws.cols = first + n;
}

template <typename T>
void Mlp<T>::backward(const T* flat, const Eigen::Ref<const Matrix<T>>& input,
                      const Eigen::Ref<const Matrix<T>>& output_grad, MlpWorkspace<T>& ws, T* grad_flat,
                      bool want_input_grad) const {
  const Eigen::Index n = ws.cols;
  if (input.rows() != input_dim() || input.cols() != n) {
    throw std::invalid_argument("Mlp::backward: input does not match the last forward call");
  }
  if (output_grad.rows() != output_dim() || output_grad.cols() != n) {
    throw std::invalid_argument("Mlp::backward: output_grad must be (output_dim x cols of last forward)");
  }
  const int L = num_layers();
  ws.delta[L - 1].leftCols(n) = output_grad;  // output layer is linear
  for (int l = L - 1; l >= 0; --l) {
    auto d = ws.delta[l].leftCols(n);
    // dW += delta * in^T, db += row sums of delta (accumulate: callers sum
    // several losses into one gradient).
    if (l == 0) {
      weight(grad_flat, 0).noalias() += d * input.transpose();
    } else {
      weight(grad_flat, l).noalias() += d * ws.act[l - 1].leftCols(n).transpose();
    }
    bias(grad_flat, l) += d.rowwise().sum();
    if (l > 0) {
      auto dprev = ws.delta[l - 1].leftCols(n);
      dprev.noalias() = weight(flat, l).transpose() * d;
      // ReLU'(z) = [z > 0] = [relu(z) > 0]: the post-activation suffices.
      dprev = (ws.act[l - 1].leftCols(n).array() > T(0)).select(dprev, T(0));
    } else if (want_input_grad) {
      ws.input_grad.leftCols(n).noalias() = weight(flat, 0).transpose() * d;
    }
  }
}

template <typename T>
double Mlp<T>::forward_macs_per_sample() const {
  // Weight multiply-adds only (sum of in*out); bias adds and ReLU are
  // excluded so that 2x this compares directly with a GEMM's FLOP count.
  double macs = 0.0;
  for (int l = 0; l < num_layers(); ++l) macs += static_cast<double>(sizes_[l]) * sizes_[l + 1];
  return macs;
}

template class Mlp<float>;
template class Mlp<double>;

}  // namespace depaint::nn
