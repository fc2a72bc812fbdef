// Natural-gradient steps (docs/algorithm.md, "step_rule = natural"): the Fisher information of
// one team member's softmax policy on a batch of states, its products with a vector (one
// forward-mode and one backward pass, no matrix formed), and the damped conjugate-gradient solve
// that preconditions the member's block of the tracked direction.
//
// The team's joint policy is a product of the members' policies, each on its own parameter
// block, so its Fisher is block-diagonal (a cross block is E[grad log pi_j] E[grad log pi_k]^T
// = 0): each member's block is solved alone.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "nn/mlp.hpp"

namespace depaint::algo {

// F = (1/N) sum_(k alive) J_k^T (diag p_k - p_k p_k^T) J_k: the Fisher of pi(.|s; theta) averaged
// over the N alive states of a batch, with J_k = d logits(s_k) / d theta and p_k = softmax(logits).
// Buffers are sized once by the constructor; linearise() and product() never allocate.
template <typename T>
class MemberFisher {
 public:
  using Matrix = nn::Matrix<T>;
  MemberFisher(const nn::Mlp<T>& net, Eigen::Index capacity);

  // Fix the point: the forward pass at theta on states (in x cols), the probabilities, and the
  // weight 1/N of every alive column (0 for the others; alive may be null: all alive).
  void linearise(const T* theta, const Eigen::Ref<const Matrix>& states, const std::uint8_t* alive);
  // out = F v (P = num_params values each). theta and states must be linearise()'s.
  void product(const T* theta, const Eigen::Ref<const Matrix>& states, const T* v, T* out);
  // The logits' directional derivative J v of the last product() (out x cols).
  auto logits_tangent() const { return tangent_.back().leftCols(cols_); }

 private:
  const nn::Mlp<T>& net_;
  nn::MlpWorkspace<T> ws_;
  std::vector<Matrix> tangent_;  // per layer [out_l x cols]: d(activation of layer l) along v
  Matrix probs_;                 // [A x cols] softmax of the logits at theta
  Matrix out_grad_;              // [A x cols] w_k (diag p_k - p_k p_k^T) J_k v
  std::vector<T> weight_;        // [cols] 1/N alive, 0 otherwise
  Eigen::Index cols_ = 0;
};

// Reused vectors of one solve (P each).
template <typename T>
struct ConjugateGradientScratch {
  nn::Vector<T> r, p, fp;
  explicit ConjugateGradientScratch(Eigen::Index size) : r(size), p(size), fp(size) {}
};

// s ~ (F + damping I)^(-1) g by `iterations` steps of conjugate gradient from s = 0 (fewer if the
// residual vanishes). F is linearised already. Returns g^T s (in double), the squared length
// g^T (F + damping I)^(-1) g of the natural step that a trust region scales.
template <typename T>
double damped_fisher_solve(MemberFisher<T>& fisher, const T* theta, const Eigen::Ref<const nn::Matrix<T>>& states,
                           const T* g, T* s, double damping, int iterations, ConjugateGradientScratch<T>& scratch);

extern template class MemberFisher<float>;
extern template class MemberFisher<double>;

}  // namespace depaint::algo
