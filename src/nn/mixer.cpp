#include "nn/mixer.hpp"

#include <cmath>
#include <stdexcept>

namespace depaint::nn {

namespace {
template <typename T>
T elu(T x) {
  return x > T(0) ? x : std::expm1(x);
}
template <typename T>
T elu_grad(T x) {
  return x > T(0) ? T(1) : std::exp(x);
}
template <typename T>
T sign(T x) {
  return x > T(0) ? T(1) : (x < T(0) ? T(-1) : T(0));
}
}  // namespace

template <typename T>
Mixer<T>::Mixer(int num_agents, int state_dim, int num_components, int embed, int hyper_hidden)
    : n_(num_agents),
      s_(state_dim),
      k_(num_components),
      e_(embed),
      hw1_({state_dim, hyper_hidden, num_agents * embed}),
      hb1_({state_dim, embed}),
      hw2_({state_dim, hyper_hidden, embed}),
      v_({state_dim, embed, 1}) {
  if (num_agents < 1 || num_components < 1 || embed < 1)
    throw std::invalid_argument("Mixer: agents, components and embedding must be positive");
  per_comp_ = hw1_.num_params() + hb1_.num_params() + hw2_.num_params() + v_.num_params();
}

template <typename T>
void Mixer<T>::init(T* flat, std::mt19937_64& rng) const {
  for (int k = 0; k < k_; ++k) {
    T* c = flat + k * per_comp_;
    hw1_.init(c + off_hw1(), rng);
    hb1_.init(c + off_hb1(), rng);
    hw2_.init(c + off_hw2(), rng);
    v_.init(c + off_v(), rng);
  }
}

template <typename T>
void Mixer<T>::prepare(MixerWorkspace<T>& ws, Eigen::Index capacity) const {
  ws.comp.resize(k_);
  for (auto& c : ws.comp) {
    hw1_.prepare(c.hw1, capacity);
    hb1_.prepare(c.hb1, capacity);
    hw2_.prepare(c.hw2, capacity);
    v_.prepare(c.v, capacity);
    c.g_w1.resize(Eigen::Index{n_} * e_, capacity);
    c.g_b1.resize(e_, capacity);
    c.g_w2.resize(e_, capacity);
    c.g_v.resize(1, capacity);
  }
  ws.capacity = capacity;
  ws.cols = 0;
}

template <typename T>
void Mixer<T>::prepare(MixEval<T>& ev, Eigen::Index capacity) const {
  ev.pre.assign(k_, Matrix<T>(e_, capacity));
  ev.q.resize(Eigen::Index{k_} * n_, capacity);
  ev.qtot.resize(k_, capacity);
}

template <typename T>
void Mixer<T>::hyper_forward(const T* flat, const Eigen::Ref<const Matrix<T>>& state, MixerWorkspace<T>& ws) const {
  const Eigen::Index cols = state.cols();
  if (state.rows() != s_) throw std::invalid_argument("Mixer: state rows != state_dim");
  if (cols > ws.capacity || static_cast<int>(ws.comp.size()) != k_)
    throw std::invalid_argument("Mixer: workspace not prepared for this batch");
  for (int k = 0; k < k_; ++k) {
    const T* c = flat + k * per_comp_;
    auto& w = ws.comp[k];
    hw1_.forward(c + off_hw1(), state, w.hw1);
    hb1_.forward(c + off_hb1(), state, w.hb1);
    hw2_.forward(c + off_hw2(), state, w.hw2);
    v_.forward(c + off_v(), state, w.v);
    w.g_w1.leftCols(cols).setZero();
    w.g_b1.leftCols(cols).setZero();
    w.g_w2.leftCols(cols).setZero();
    w.g_v.leftCols(cols).setZero();
  }
  ws.cols = cols;
}

template <typename T>
void Mixer<T>::mix(const MixerWorkspace<T>& ws, const Eigen::Ref<const Matrix<T>>& q, MixEval<T>& ev) const {
  const Eigen::Index cols = ws.cols;
  if (q.rows() != Eigen::Index{k_} * n_ || q.cols() != cols)
    throw std::invalid_argument("Mixer::mix: q must be (K*n x cols of the last hyper_forward)");
  if (ev.q.cols() < cols) throw std::invalid_argument("Mixer::mix: evaluation not prepared for this batch");
  ev.q.leftCols(cols) = q;
  for (int k = 0; k < k_; ++k) {
    const auto& w = ws.comp[k];
    const auto raw_w1 = hw1_.output(w.hw1);  // (n*E x N): column c viewed as E x n
    const auto b1 = hb1_.output(w.hb1);
    const auto raw_w2 = hw2_.output(w.hw2);
    const auto v = v_.output(w.v);
    for (Eigen::Index c = 0; c < cols; ++c) {
      T total = v(0, c);
      for (int e = 0; e < e_; ++e) {
        T pre = b1(e, c);
        for (int i = 0; i < n_; ++i) pre += std::abs(raw_w1(Eigen::Index{i} * e_ + e, c)) * q(k * n_ + i, c);
        ev.pre[k](e, c) = pre;
        total += std::abs(raw_w2(e, c)) * elu(pre);
      }
      ev.qtot(k, c) = total;
    }
  }
}

template <typename T>
void Mixer<T>::mix_backward(MixerWorkspace<T>& ws, const MixEval<T>& ev, const Eigen::Ref<const Matrix<T>>& qtot_grad,
                            Eigen::Ref<Matrix<T>> q_grad) const {
  const Eigen::Index cols = ws.cols;
  if (qtot_grad.rows() != k_ || qtot_grad.cols() != cols || q_grad.rows() != Eigen::Index{k_} * n_ ||
      q_grad.cols() != cols)
    throw std::invalid_argument("Mixer::mix_backward: gradient shapes do not match the last hyper_forward");
  for (int k = 0; k < k_; ++k) {
    auto& w = ws.comp[k];
    const auto raw_w1 = hw1_.output(w.hw1);
    const auto raw_w2 = hw2_.output(w.hw2);
    for (Eigen::Index c = 0; c < cols; ++c) {
      const T g = qtot_grad(k, c);
      w.g_v(0, c) += g;
      for (int i = 0; i < n_; ++i) q_grad(k * n_ + i, c) = T(0);
      if (g == T(0)) continue;
      for (int e = 0; e < e_; ++e) {
        const T pre = ev.pre[k](e, c);
        const T r2 = raw_w2(e, c);
        w.g_w2(e, c) += g * elu(pre) * sign(r2);
        const T dpre = g * std::abs(r2) * elu_grad(pre);
        w.g_b1(e, c) += dpre;
        for (int i = 0; i < n_; ++i) {
          const Eigen::Index row = Eigen::Index{i} * e_ + e;
          const T r1 = raw_w1(row, c);
          w.g_w1(row, c) += dpre * ev.q(k * n_ + i, c) * sign(r1);
          q_grad(k * n_ + i, c) += dpre * std::abs(r1);
        }
      }
    }
  }
}

template <typename T>
void Mixer<T>::hyper_backward(const T* flat, const Eigen::Ref<const Matrix<T>>& state, MixerWorkspace<T>& ws,
                              T* grad_flat) const {
  const Eigen::Index cols = ws.cols;
  for (int k = 0; k < k_; ++k) {
    const T* c = flat + k * per_comp_;
    T* g = grad_flat + k * per_comp_;
    auto& w = ws.comp[k];
    hw1_.backward(c + off_hw1(), state, w.g_w1.leftCols(cols), w.hw1, g + off_hw1());
    hb1_.backward(c + off_hb1(), state, w.g_b1.leftCols(cols), w.hb1, g + off_hb1());
    hw2_.backward(c + off_hw2(), state, w.g_w2.leftCols(cols), w.hw2, g + off_hw2());
    v_.backward(c + off_v(), state, w.g_v.leftCols(cols), w.v, g + off_v());
  }
}

template class Mixer<float>;
template class Mixer<double>;

}  // namespace depaint::nn
