#include "algo/natural_gradient.hpp"

#include <stdexcept>

namespace depaint::algo {

using Eigen::Index;

template <typename T>
MemberFisher<T>::MemberFisher(const nn::Mlp<T>& net, Index capacity) : net_(net) {
  net_.prepare(ws_, capacity);
  tangent_.resize(net_.num_layers());
  for (int l = 0; l < net_.num_layers(); ++l) tangent_[l].resize(net_.sizes()[l + 1], capacity);
  probs_.resize(net_.output_dim(), capacity);
  out_grad_.resize(net_.output_dim(), capacity);
  weight_.assign(static_cast<std::size_t>(capacity), T(0));
}

template <typename T>
void MemberFisher<T>::linearise(const T* theta, const Eigen::Ref<const Matrix>& states, const std::uint8_t* alive) {
  cols_ = states.cols();
  if (cols_ > ws_.capacity) throw std::invalid_argument("MemberFisher: more states than prepared");
  net_.forward(theta, states, ws_);
  const auto logits = net_.output(ws_);
  Index alive_count = 0;
  for (Index k = 0; k < cols_; ++k) alive_count += (alive == nullptr || alive[k]) ? 1 : 0;
  const T w = alive_count > 0 ? T(1) / static_cast<T>(alive_count) : T(0);
  for (Index k = 0; k < cols_; ++k) {
    weight_[static_cast<std::size_t>(k)] = (alive == nullptr || alive[k]) ? w : T(0);
    auto p = probs_.col(k);
    p = (logits.col(k).array() - logits.col(k).maxCoeff()).exp().matrix();
    p /= p.sum();
  }
}

template <typename T>
void MemberFisher<T>::product(const T* theta, const Eigen::Ref<const Matrix>& states, const T* v, T* out) {
  const Index n = cols_;
  const int layers = net_.num_layers();
  // Forward mode (J v): the tangent of layer l is dW_l in_l + db_l + W_l (tangent of its input),
  // through ReLU's mask [activation > 0] on hidden layers; the input states do not move.
  for (int l = 0; l < layers; ++l) {
    auto t = tangent_[l].leftCols(n);
    if (l == 0) {
      t.noalias() = net_.weight(v, 0) * states;
    } else {
      t.noalias() = net_.weight(v, l) * ws_.act[l - 1].leftCols(n);
      t.noalias() += net_.weight(theta, l) * tangent_[l - 1].leftCols(n);
    }
    t.colwise() += net_.bias(v, l);
    if (l + 1 < layers) t = (ws_.act[l].leftCols(n).array() > T(0)).select(t, T(0));
  }
  // The softmax's Hessian of -log pi in the logits, diag p - p p^T, per state, weighted by 1/N.
  const auto& tangent = tangent_.back();
  for (Index k = 0; k < n; ++k) {
    const auto p = probs_.col(k);
    const T pt = p.dot(tangent.col(k));
    out_grad_.col(k) = weight_[static_cast<std::size_t>(k)] * (p.cwiseProduct(tangent.col(k)) - pt * p);
  }
  // Reverse mode (J^T of that): the network's backward pass, accumulating into a zeroed out.
  Eigen::Map<nn::Vector<T>>(out, net_.num_params()).setZero();
  net_.backward(theta, states, out_grad_.leftCols(n), ws_, out);
}

template <typename T>
double damped_fisher_solve(MemberFisher<T>& fisher, const T* theta, const Eigen::Ref<const nn::Matrix<T>>& states,
                           const T* g, T* s, double damping, int iterations, ConjugateGradientScratch<T>& scratch) {
  const Index size = scratch.r.size();
  Eigen::Map<const nn::Vector<T>> gv(g, size);
  Eigen::Map<nn::Vector<T>> sv(s, size);
  auto& r = scratch.r;
  auto& p = scratch.p;
  auto& fp = scratch.fp;
  auto dot = [](const nn::Vector<T>& a, const nn::Vector<T>& b) {
    return a.template cast<double>().dot(b.template cast<double>());
  };
  sv.setZero();
  r = gv;
  p = r;
  double rr = dot(r, r);
  for (int i = 0; i < iterations && rr > 0; ++i) {
    fisher.product(theta, states, p.data(), fp.data());
    fp += static_cast<T>(damping) * p;
    const double curvature = dot(p, fp);
    if (!(curvature > 0)) break;  // only at p = 0 for damping > 0 (or a non-finite value)
    const double alpha = rr / curvature;
    sv += static_cast<T>(alpha) * p;
    r -= static_cast<T>(alpha) * fp;
    const double rr_next = dot(r, r);
    p = r + static_cast<T>(rr_next / rr) * p;
    rr = rr_next;
  }
  return gv.template cast<double>().dot(sv.template cast<double>());
}

template class MemberFisher<float>;
template class MemberFisher<double>;
template double damped_fisher_solve<float>(MemberFisher<float>&, const float*,
                                           const Eigen::Ref<const nn::Matrix<float>>&, const float*, float*, double,
                                           int, ConjugateGradientScratch<float>&);
template double damped_fisher_solve<double>(MemberFisher<double>&, const double*,
                                            const Eigen::Ref<const nn::Matrix<double>>&, const double*, double*, double,
                                            int, ConjugateGradientScratch<double>&);

}  // namespace depaint::algo
