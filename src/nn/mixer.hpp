// CMIX's multi-objective monotone mixer (QMIX mixer, one per objective component k),
// with hand-derived backward passes. For component k and state s (hyper-networks):
//   w1_k = |Hw1_k(s)| (n x E), b1_k = Hb1_k(s) (E), w2_k = |Hw2_k(s)| (E), V_k(s) (scalar);
//   hidden_k = elu(w1_k^T q_k + b1_k),  Qtot_k = w2_k . hidden_k + V_k(s).
// The absolute values make Qtot_k non-decreasing in every q_{i,k}.
//
// Hyper-networks: Hw1 = Mlp{S, hyper_hidden, n*E}, Hb1 = Mlp{S, E},
// Hw2 = Mlp{S, hyper_hidden, E}, V = Mlp{S, E, 1} (QMIX's two-layer hyper-nets).
// Flat parameters: component 0's [Hw1 | Hb1 | Hw2 | V], then component 1's, ...
//
// The hyper-network outputs depend on s only, so one hyper_forward serves several
// mix() calls on the same states (CMIX evaluates three joint actions per state);
// mix_backward accumulates into the workspace and one hyper_backward finishes.
//
// Samples are columns. q and dq are (K*n x N) with row k*n + i = q_{i,k}; Qtot is (K x N).
#pragma once

#include <random>
#include <vector>

#include "nn/mlp.hpp"

namespace depaint::nn {

template <typename T>
struct MixerWorkspace {
  struct Component {
    MlpWorkspace<T> hw1, hb1, hw2, v;
    // dLoss/d(raw hyper-network outputs), accumulated by mix_backward.
    Matrix<T> g_w1, g_b1, g_w2, g_v;
  };
  std::vector<Component> comp;
  Eigen::Index capacity = 0, cols = 0;
};

// One mix() evaluation: what its backward needs.
template <typename T>
struct MixEval {
  std::vector<Matrix<T>> pre;  // per component: w1^T q + b1 (E x N)
  Matrix<T> q;                 // the input (K*n x N)
  Matrix<T> qtot;              // (K x N)
};

template <typename T>
class Mixer {
 public:
  Mixer(int num_agents, int state_dim, int num_components, int embed = 32, int hyper_hidden = 64);

  int num_agents() const { return n_; }
  int state_dim() const { return s_; }
  int num_components() const { return k_; }
  int embed() const { return e_; }
  Eigen::Index params_per_component() const { return per_comp_; }
  Eigen::Index num_params() const { return per_comp_ * k_; }

  void init(T* flat, std::mt19937_64& rng) const;  // nn.Linear default, per hyper-network
  void prepare(MixerWorkspace<T>& ws, Eigen::Index capacity) const;
  void prepare(MixEval<T>& ev, Eigen::Index capacity) const;

  // Hyper-network outputs for the states (S x N); zeroes the gradient accumulators.
  void hyper_forward(const T* flat, const Eigen::Ref<const Matrix<T>>& state, MixerWorkspace<T>& ws) const;
  // Qtot for agent utilities q (K*n x N), states as in the last hyper_forward. Result in ev.qtot.
  void mix(const MixerWorkspace<T>& ws, const Eigen::Ref<const Matrix<T>>& q, MixEval<T>& ev) const;
  // Given dLoss/dQtot (K x N) for the evaluation `ev`, add to the workspace's hyper-output
  // gradients and WRITE dLoss/dq (K*n x N) into q_grad.
  void mix_backward(MixerWorkspace<T>& ws, const MixEval<T>& ev, const Eigen::Ref<const Matrix<T>>& qtot_grad,
                    Eigen::Ref<Matrix<T>> q_grad) const;
  // Backward through the hyper-networks: ACCUMULATE dLoss/dParams into grad_flat (+=).
  void hyper_backward(const T* flat, const Eigen::Ref<const Matrix<T>>& state, MixerWorkspace<T>& ws,
                      T* grad_flat) const;

 private:
  // Offsets of the four hyper-networks inside one component's block.
  Eigen::Index off_hw1() const { return 0; }
  Eigen::Index off_hb1() const { return hw1_.num_params(); }
  Eigen::Index off_hw2() const { return off_hb1() + hb1_.num_params(); }
  Eigen::Index off_v() const { return off_hw2() + hw2_.num_params(); }

  int n_, s_, k_, e_;
  Mlp<T> hw1_, hb1_, hw2_, v_;
  Eigen::Index per_comp_ = 0;
};

extern template class Mixer<float>;
extern template class Mixer<double>;

}  // namespace depaint::nn
