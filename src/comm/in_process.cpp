#include "comm/in_process.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>

#include <thread>
#include <vector>

namespace depaint::comm {

namespace {

// Below this many output floats per call, waking threads costs more than it saves.
constexpr std::size_t kParallelThreshold = 8192;

bool overlaps(const float* a, const float* b, std::size_t len) {
  const std::less<const float*> lt;
  return lt(a, b + len) && lt(b, a + len);
}

}  // namespace

InProcessCommunicator::InProcessCommunicator(graph::Graph graph, Eigen::MatrixXd weights, int num_threads,
                                             LinkOptions link)
    : graph_(std::move(graph)), weights_(std::move(weights)), num_threads_(num_threads), link_(link) {
  const int n = graph_.num_nodes;
  if (weights_.rows() != n || weights_.cols() != n) {
    throw std::invalid_argument("communicator: mixing matrix is " + std::to_string(weights_.rows()) + "x" +
                                std::to_string(weights_.cols()) + " but the graph has " + std::to_string(n) +
                                " agents");
  }
  if (num_threads_ < 0) {
    throw std::invalid_argument("communicator: num_threads must be >= 0 (0 = all cores), got " +
                                std::to_string(num_threads_));
  }
  // Messages only travel along edges; a weight elsewhere would be silently lost.
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      if (i != j && weights_(i, j) != 0.0 && !graph_.has_edge(i, j)) {
        throw std::invalid_argument("communicator: mixing matrix has weight outside the graph's edges: W(" +
                                    std::to_string(i) + "," + std::to_string(j) + ") != 0 but " + std::to_string(i) +
                                    "--" + std::to_string(j) + " is not an edge");
      }
    }
  }
  local_.resize(static_cast<std::size_t>(n));
  sources_.resize(static_cast<std::size_t>(n));
  source_weights_.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    local_[i] = i;
    auto& src = sources_[i];
    src = graph_.neighbours[i];
    src.insert(std::lower_bound(src.begin(), src.end(), i), i);  // self at its own index
    for (int j : src) source_weights_[i].push_back(weights_(i, j));
  }
}

void InProcessCommunicator::mix(Round round, std::span<const float* const> msgs, std::span<float* const> outs,
                                std::size_t len) {
  const int n = graph_.num_nodes;
  if (msgs.size() != static_cast<std::size_t>(n) || outs.size() != static_cast<std::size_t>(n)) {
    throw std::invalid_argument("communicator mix: expected " + std::to_string(n) +
                                " message and output buffers, got " + std::to_string(msgs.size()) + " and " +
                                std::to_string(outs.size()));
  }
  if (len > 0) {
    for (int k = 0; k < n; ++k) {
      if (msgs[k] == nullptr || outs[k] == nullptr) {
        throw std::invalid_argument("communicator mix: null buffer for agent " + std::to_string(k));
      }
    }
    // Outputs are written while other agents still read the inputs.
    for (int a = 0; a < n; ++a) {
      for (int b = 0; b < n; ++b) {
        if (overlaps(outs[a], msgs[b], len) || (a < b && overlaps(outs[a], outs[b], len))) {
          throw std::invalid_argument("communicator mix: output buffer of agent " + std::to_string(a) +
                                      " overlaps a message or output buffer of agent " + std::to_string(b));
        }
      }
    }
  }
  if (link_.active()) {
    lossy_mix(round, msgs, outs, len);
    return;
  }
  const int threads =
      std::min(n, num_threads_ > 0 ? num_threads_ : static_cast<int>(std::thread::hardware_concurrency()));
  const bool parallel = threads > 1 && len * static_cast<std::size_t>(n) >= kParallelThreshold;
  // Each output is computed by exactly one thread in a fixed order, so the
  // thread count cannot change the bits. Joined std::threads rather than an
  // OpenMP team, whose spinning workers would steal the cores the agents'
  // next phase needs.
  auto mix_share = [&](int worker, int stride) {
    std::vector<const float*> view;
    for (int i = worker; i < n; i += stride) {
      const auto& src = sources_[i];
      view.resize(src.size());
      for (std::size_t s = 0; s < src.size(); ++s) view[s] = msgs[src[s]];
      weighted_sum(source_weights_[i], view, outs[i], len);
    }
  };
  if (!parallel) {
    mix_share(0, 1);
  } else {
    std::vector<std::thread> workers;
    for (int w = 1; w < threads; ++w) workers.emplace_back(mix_share, w, threads);
    mix_share(0, threads);
    for (auto& t : workers) t.join();
  }
  std::size_t degree_sum = 0;
  for (int i = 0; i < n; ++i) degree_sum += static_cast<std::size_t>(graph_.degree(i));
  floats_sent_ += len * degree_sum;
}

void InProcessCommunicator::lossy_mix(Round round, std::span<const float* const> msgs, std::span<float* const> outs,
                                      std::size_t len) {
  const int n = graph_.num_nodes;
  const bool tracking = round == Round::kTracking;
  if (tracking != in_tracking_)
    throw std::logic_error(std::string("communicator mix: expected the ") + (in_tracking_ ? "tracking" : "parameters") +
                           " round, got " + round_name(round));
  const int delay = link_.options().delay;
  const std::size_t slots = static_cast<std::size_t>(delay) + 1;
  if (lossy_len_ == 0) {
    lossy_len_ = len;
    for (auto& h : history_) h.assign(slots, std::vector<float>(static_cast<std::size_t>(n) * len));
    sums_.assign(slots, std::vector<double>(static_cast<std::size_t>(n) * len, 0.0));
    last_sum_.resize(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) last_sum_[i].assign(sources_[i].size(), std::vector<double>(len, 0.0));
  } else if (len != lossy_len_) {
    throw std::invalid_argument("communicator mix: message length changed from " + std::to_string(lossy_len_) + " to " +
                                std::to_string(len) + " under the link model");
  }
  const int t = iteration_;
  const std::size_t slot = static_cast<std::size_t>(t) % slots;
  auto& history = history_[tracking ? 0 : 1];
  for (int j = 0; j < n; ++j) std::copy(msgs[j], msgs[j] + len, history[slot].data() + j * len);
  const bool naive = link_.options().naive_tracking;
  if (tracking && !naive) {
    // Running sums: an agent that sends adds its message; a straggler sends nothing.
    const std::vector<double>& before = sums_[(slot + slots - 1) % slots];
    std::vector<double>& now = sums_[slot];
    for (int j = 0; j < n; ++j) {
      const double* b = before.data() + j * len;
      double* s = now.data() + j * len;
      const bool sends = !link_.straggles(t, j);
      for (std::size_t k = 0; k < len; ++k) s[k] = t == 0 ? 0.0 : b[k];
      if (sends)
        for (std::size_t k = 0; k < len; ++k) s[k] += static_cast<double>(msgs[j][k]);
    }
  }
  std::vector<const float*> view;
  std::vector<SumTerm> terms;
  for (int i = 0; i < n; ++i) {
    const auto& src = sources_[i];
    if (link_.straggles(t, i)) {  // keeps its own message whole, mixes nothing
      std::copy(msgs[i], msgs[i] + len, outs[i]);
      continue;
    }
    if (tracking && !naive) {
      terms.clear();
      for (std::size_t s = 0; s < src.size(); ++s) {
        const int j = src[s];
        SumTerm term;
        term.weight = source_weights_[i][s];
        if (j == i) {
          term.own = msgs[i];
        } else {
          const int sent = link_.arriving(t, round, j, i);
          if (sent < 0) continue;  // nothing new from j: its mass waits in its running sum
          term.sum = sums_[static_cast<std::size_t>(sent) % slots].data() + j * len;
          term.last = last_sum_[i][s].data();
        }
        terms.push_back(term);
      }
      running_sum_mix(terms, outs[i], len);
    } else {
      view.resize(src.size());
      for (std::size_t s = 0; s < src.size(); ++s) {
        const int j = src[s];
        const int sent = j == i ? -1 : link_.arriving(t, round, j, i);
        view[s] = sent < 0 ? msgs[i] : history[static_cast<std::size_t>(sent) % slots].data() + j * len;
      }
      weighted_sum(source_weights_[i], view, outs[i], len);
    }
  }
  std::size_t degree_sum = 0;
  for (int i = 0; i < n; ++i)
    if (!link_.straggles(t, i)) degree_sum += static_cast<std::size_t>(graph_.degree(i));
  floats_sent_ += len * degree_sum;
  in_tracking_ = !tracking;
  if (!tracking) ++iteration_;
}

std::vector<double> InProcessCommunicator::tracking_in_flight() const {
  if (lossy_len_ == 0 || sums_.empty()) return {};
  const std::size_t len = lossy_len_, slots = sums_.size();
  // The running sums after the last tracking round.
  const int last_round = in_tracking_ ? iteration_ - 1 : iteration_;
  std::vector<double> total(len, 0.0);
  if (last_round < 0) return total;
  const std::vector<double>& now = sums_[static_cast<std::size_t>(last_round) % slots];
  for (int i = 0; i < graph_.num_nodes; ++i)
    for (std::size_t s = 0; s < sources_[i].size(); ++s) {
      const int j = sources_[i][s];
      if (j == i) continue;
      for (std::size_t k = 0; k < len; ++k) total[k] += source_weights_[i][s] * (now[j * len + k] - last_sum_[i][s][k]);
    }
  return total;
}

void InProcessCommunicator::gather_for_logging(std::span<const double* const> local, std::size_t len, double* all) {
  const int n = graph_.num_nodes;
  if (local.size() != static_cast<std::size_t>(n)) {
    throw std::invalid_argument("communicator gather: expected " + std::to_string(n) + " local buffers, got " +
                                std::to_string(local.size()));
  }
  if (len == 0) return;
  if (all == nullptr) throw std::invalid_argument("communicator gather: null output buffer");
  for (int k = 0; k < n; ++k) {
    if (local[k] == nullptr) {
      throw std::invalid_argument("communicator gather: null buffer for agent " + std::to_string(k));
    }
    std::copy(local[k], local[k] + len, all + static_cast<std::size_t>(k) * len);
  }
}

}  // namespace depaint::comm
