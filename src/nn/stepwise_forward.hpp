// A forward pass assembled from per-step calls, made exact.
//
// The sampling loop runs a policy's forward pass step by step (B columns per
// call); the gradient at the same parameters needs the forward pass of all
// H * B columns at once. Writing the steps' activations into one workspace
// (Mlp::forward with `first`) gives the same numbers except in the columns that
// Eigen's GEMM computes by another code path in the two calls, whose sums are
// rounded in another order (measured: in a 10-column call, columns 8 and 9 of
// the first and last layer differ in their last bits from the same columns of a
// 200-column call). StepwiseForward recomputes exactly those columns, taking in
// its gathered call the path the one-call pass takes, so the workspace then holds
// bit for bit what forward(all columns) gives. The rest of the pass is not repeated.
#pragma once

#include <span>
#include <vector>

#include <Eigen/Core>

#include "nn/mlp.hpp"

namespace depaint::nn {

// Which code path of Eigen 3.4's matrix product computes output column `col` of
// a product with `cols` columns: the GEMM kernel's panels of nr = 4 columns, the
// last cols % 4 columns one at a time, or a matrix-vector product (cols == 1).
// Within one path a column's bits depend on nothing else (tests/nn_mlp_test.cpp
// checks the assembled pass against the one-call pass over many shapes).
enum class GemmColumnPath { kPanel, kSingle, kVector };
GemmColumnPath gemm_column_path(Eigen::Index col, Eigen::Index cols);

template <typename T>
class StepwiseForward {
 public:
  // For passes of `steps` calls of `block` columns each (block * steps columns in all).
  void prepare(const Mlp<T>& net, Eigen::Index block, Eigen::Index steps);
  // ws holds columns [0, block * steps) from the steps' forward calls at `flat` on the
  // same `input` (in x block * steps); recompute the columns whose path differs, so ws
  // equals forward(flat, input, ws). Allocation-free.
  void complete(const Mlp<T>& net, const T* flat, const Eigen::Ref<const Matrix<T>>& input, MlpWorkspace<T>& ws);
  // The columns complete() rewrites (ascending within each path), e.g. to redo what
  // the caller derived from them.
  std::span<const Eigen::Index> recomputed() const { return recomputed_; }

 private:
  Eigen::Index cols_ = 0;
  std::vector<Eigen::Index> slots_;       // source column of each gathered column (pads repeat column 0)
  std::vector<Eigen::Index> slot_of_;     // recomputed_[k] is gathered column slot_of_[k]
  std::vector<Eigen::Index> recomputed_;  // the columns complete() rewrites
  Matrix<T> gathered_;                    // [in x slots] their inputs
  MlpWorkspace<T> gathered_ws_;           // their pass
};

extern template class StepwiseForward<float>;
extern template class StepwiseForward<double>;

}  // namespace depaint::nn
