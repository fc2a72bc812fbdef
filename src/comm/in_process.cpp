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


InProcessCommunicator::InProcessCommunicator(graph::Graph graph, Eigen::MatrixXd weights,
                                             int num_threads)
    : graph_(std::move(graph)), weights_(std::move(weights)), num_threads_(num_threads) {
  const int n = graph_.num_nodes;
  if (weights_.rows() != n || weights_.cols() != n) {
    throw std::invalid_argument("communicator: mixing matrix is " + std::to_string(weights_.rows()) +
                                "x" + std::to_string(weights_.cols()) + " but the graph has " +
                                std::to_string(n) + " agents");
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
                                    std::to_string(i) + "," + std::to_string(j) + ") != 0 but " +
                                    std::to_string(i) + "--" + std::to_string(j) + " is not an edge");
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

void InProcessCommunicator::mix(Round /*round*/, std::span<const float* const> msgs,
                                std::span<float* const> outs, std::size_t len) {
  const int n = graph_.num_nodes;
  if (msgs.size() != static_cast<std::size_t>(n) || outs.size() != static_cast<std::size_t>(n)) {
    throw std::invalid_argument("communicator mix: expected " + std::to_string(n) +
                                " message and output buffers, got " + std::to_string(msgs.size()) +
                                " and " + std::to_string(outs.size()));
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
                                      " overlaps a message or output buffer of agent " +
                                      std::to_string(b));
        }
      }
    }
  }
  const int threads = std::min(n, num_threads_ > 0 ? num_threads_
                                                  : static_cast<int>(std::thread::hardware_concurrency()));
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

void InProcessCommunicator::gather_for_logging(std::span<const double* const> local,
                                               std::size_t len, double* all) {
  const int n = graph_.num_nodes;
  if (local.size() != static_cast<std::size_t>(n)) {
    throw std::invalid_argument("communicator gather: expected " + std::to_string(n) +
                                " local buffers, got " + std::to_string(local.size()));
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
