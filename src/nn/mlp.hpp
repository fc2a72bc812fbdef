// Small fully connected networks on Eigen with hand-derived backward passes.
//
// Parameters live in ONE flat vector owned by the caller (llama.cpp-style
// explicit memory); `Mlp` only knows the layout and hands out per-layer views
// (Eigen::Map) into it. Consensus, tracking and Adam are then single vector
// operations on that flat vector, never code per layer.
//
// Samples are columns: an input batch is (in x N), column-major.
// Layout of the flat vector, layer by layer: W_l (out_l x in_l, column-major) then b_l (out_l).
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Core>

namespace depaint::nn {

template <typename T>
using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
template <typename T>
using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;

// Reused buffers for one batch size: activations and deltas of every layer.
// Resize once (or when the batch grows); forward/backward never allocate after that.
template <typename T>
struct MlpWorkspace {
  std::vector<Matrix<T>> act;    // act[l] = output of layer l (after ReLU for hidden layers; logits for the last)
  std::vector<Matrix<T>> delta;  // delta[l] = dLoss/d(pre-activation of layer l)
  Matrix<T> input_grad;          // dLoss/dInput in its leading (in x cols) block, filled only when requested
  Eigen::Index capacity = 0;     // columns prepared
  Eigen::Index cols = 0;         // columns of the last forward call
};

template <typename T>
class Mlp {
 public:
  // sizes = {in, hidden..., out}; hidden layers use ReLU, the output layer is linear.
  explicit Mlp(std::vector<int> sizes);

  const std::vector<int>& sizes() const { return sizes_; }
  int num_layers() const { return static_cast<int>(sizes_.size()) - 1; }
  int input_dim() const { return sizes_.front(); }
  int output_dim() const { return sizes_.back(); }
  Eigen::Index num_params() const { return num_params_; }

  // Per-layer views into a flat parameter (or gradient) vector.
  Eigen::Map<Matrix<T>> weight(T* flat, int layer) const;
  Eigen::Map<const Matrix<T>> weight(const T* flat, int layer) const;
  Eigen::Map<Vector<T>> bias(T* flat, int layer) const;
  Eigen::Map<const Vector<T>> bias(const T* flat, int layer) const;
  Eigen::Index weight_offset(int layer) const { return offsets_[layer]; }

  // PyTorch nn.Linear default: W, b ~ U(-1/sqrt(in), 1/sqrt(in)).
  void init(T* flat, std::mt19937_64& rng) const;

  void prepare(MlpWorkspace<T>& ws, Eigen::Index capacity) const;

  // Forward pass of every column of `input` (in x n, first + n <= ws.capacity;
  // pass a column block for fewer) into columns [first, first + n) of ws, and
  // ws.cols = first + n. Result in output(ws) (out x n from first = 0). Keeps the
  // activations for backward. Blocks written one after another (first = 0, n, 2n, ...)
  // leave the workspace as one call of all the columns would, up to rounding
  // (nn/stepwise_forward.hpp makes it exact).
  void forward(const T* flat, const Eigen::Ref<const Matrix<T>>& input, MlpWorkspace<T>& ws,
               Eigen::Index first = 0) const;
  // Output of the last forward call: the leading (out x n) block of ws.act.back().
  Eigen::Block<const Matrix<T>, Eigen::Dynamic, Eigen::Dynamic, true> output(const MlpWorkspace<T>& ws) const {
    return ws.act.back().leftCols(ws.cols);
  }
  // dLoss/dInput of the last backward(..., want_input_grad = true): the leading
  // (in x n) block of ws.input_grad (the matrix itself has capacity columns).
  Eigen::Block<const Matrix<T>, Eigen::Dynamic, Eigen::Dynamic, true> input_grad(const MlpWorkspace<T>& ws) const {
    return ws.input_grad.leftCols(ws.cols);
  }

  // Backward pass for the last forward call: given dLoss/dOutput (out x ws.cols),
  // ACCUMULATE dLoss/dParams into `grad_flat` (+=). If `want_input_grad`,
  // also fill ws.input_grad. `input` must be the one given to forward.
  void backward(const T* flat, const Eigen::Ref<const Matrix<T>>& input, const Eigen::Ref<const Matrix<T>>& output_grad,
                MlpWorkspace<T>& ws, T* grad_flat, bool want_input_grad = false) const;

  // Multiply-adds of one forward pass per sample, weights only: sum of in*out
  // (bias adds and ReLU not counted). For GFLOP/s reports: 2x this is FLOPs.
  double forward_macs_per_sample() const;

 private:
  std::vector<int> sizes_;
  std::vector<Eigen::Index> offsets_;  // start of W_l; b_l follows W_l
  Eigen::Index num_params_ = 0;
};

extern template class Mlp<float>;
extern template class Mlp<double>;

}  // namespace depaint::nn
