#include "nn/stepwise_forward.hpp"

#include <stdexcept>

namespace depaint::nn {

using Eigen::Index;

GemmColumnPath gemm_column_path(Index col, Index cols) {
  if (cols == 1) return GemmColumnPath::kVector;
  return col < cols - cols % 4 ? GemmColumnPath::kPanel : GemmColumnPath::kSingle;
}

template <typename T>
void StepwiseForward<T>::prepare(const Mlp<T>& net, Index block, Index steps) {
  if (block < 1 || steps < 1) throw std::invalid_argument("StepwiseForward::prepare: block and steps must be >= 1");
  cols_ = block * steps;
  std::vector<Index> panel, single;  // columns to recompute, by the path the one-call pass takes
  for (Index c = 0; c < cols_; ++c) {
    const GemmColumnPath whole = gemm_column_path(c, cols_);
    if (whole == gemm_column_path(c % block, block)) continue;
    (whole == GemmColumnPath::kPanel ? panel : single).push_back(c);
  }
  // Gathered call: the panel columns padded to whole panels, then the single ones
  // as its own cols % 4 tail (behind at least one panel, so it is a GEMM, not a GEMV).
  Index panel_slots = (static_cast<Index>(panel.size()) + 3) / 4 * 4;
  if (!single.empty() && panel_slots == 0) panel_slots = 4;
  slots_.assign(static_cast<std::size_t>(panel_slots), 0);
  recomputed_.clear();
  slot_of_.clear();
  for (std::size_t k = 0; k < panel.size(); ++k) {
    slots_[k] = panel[k];
    recomputed_.push_back(panel[k]);
    slot_of_.push_back(static_cast<Index>(k));
  }
  for (Index c : single) {
    recomputed_.push_back(c);
    slot_of_.push_back(static_cast<Index>(slots_.size()));
    slots_.push_back(c);
  }
  const Index gathered = static_cast<Index>(slots_.size());
  gathered_.resize(net.input_dim(), gathered);
  net.prepare(gathered_ws_, gathered);
}

template <typename T>
void StepwiseForward<T>::complete(const Mlp<T>& net, const T* flat, const Eigen::Ref<const Matrix<T>>& input,
                                  MlpWorkspace<T>& ws) {
  if (input.cols() != cols_ || ws.cols != cols_)
    throw std::invalid_argument("StepwiseForward::complete: input or workspace does not have the prepared columns");
  if (slots_.empty()) return;
  for (std::size_t s = 0; s < slots_.size(); ++s) gathered_.col(static_cast<Index>(s)) = input.col(slots_[s]);
  net.forward(flat, gathered_, gathered_ws_);
  for (std::size_t k = 0; k < recomputed_.size(); ++k)
    for (std::size_t l = 0; l < ws.act.size(); ++l)
      ws.act[l].col(recomputed_[k]) = gathered_ws_.act[l].col(slot_of_[k]);
  ws.cols = cols_;
}

template class StepwiseForward<float>;
template class StepwiseForward<double>;

}  // namespace depaint::nn
