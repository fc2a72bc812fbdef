// All agents in one process: messages are read straight from the senders'
// buffers. Counts what *would* cross the network, so bytes per iteration can
// be compared with the MPI backend. mix() runs in parallel over receiving
// agents (joined std::threads, num_threads 0 = all cores); each
// output is one weighted_sum() in ascending sender order, so the result is
// bit-identical for any thread count. Buffers must not overlap (checked).
// The constructor rejects a W whose size differs from the graph's or that has
// weight off the graph's edges; the rest of Assumption 2 is validate_mixing's job.
#pragma once

#include <Eigen/Core>

#include "comm/communicator.hpp"
#include "graph/topology.hpp"

namespace depaint::comm {

class InProcessCommunicator final : public Communicator {
 public:
  InProcessCommunicator(graph::Graph graph, Eigen::MatrixXd weights, int num_threads);

  int num_agents() const override { return graph_.num_nodes; }
  const std::vector<int>& local_agents() const override { return local_; }
  void mix(Round round, std::span<const float* const> msgs, std::span<float* const> outs,
           std::size_t len) override;
  void gather_for_logging(std::span<const double* const> local, std::size_t len,
                          double* all) override;
  int min_over_processes(int value) override { return value; }
  std::size_t floats_sent() const override { return floats_sent_; }

 private:
  graph::Graph graph_;
  Eigen::MatrixXd weights_;
  std::vector<int> local_;
  // Per agent: the senders {i} + N_i in ascending order and their weights W_ij.
  std::vector<std::vector<int>> sources_;
  std::vector<std::vector<double>> source_weights_;
  int num_threads_;
  std::size_t floats_sent_ = 0;
};

}  // namespace depaint::comm
