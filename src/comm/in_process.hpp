// All agents in one process: messages are read straight from the senders'
// buffers. Counts what *would* cross the network, so bytes per iteration can
// be compared with the MPI backend. mix() runs in parallel over receiving
// agents (joined std::threads, num_threads 0 = all cores); each
// output is one weighted_sum() in ascending sender order, so the result is
// bit-identical for any thread count. Buffers must not overlap (checked).
// The constructor rejects a W whose size differs from the graph's or that has
// weight off the graph's edges; the rest of Assumption 2 is validate_mixing's job.
//
// With an active link model (comm/link_model.hpp) messages can be lost or late
// and agents can straggle. The parameter round then mixes, in place of each
// missing message, the receiver's own (the missing weight goes to the agent
// itself: rows stay stochastic); the tracking round uses running sums
// (comm::running_sum_mix), so that the tracking invariant survives losses.
// Without a link model mix() is exactly the lossless path above.
#pragma once

#include <Eigen/Core>

#include "comm/communicator.hpp"
#include "comm/link_model.hpp"
#include "graph/topology.hpp"

namespace depaint::comm {

class InProcessCommunicator final : public Communicator {
 public:
  InProcessCommunicator(graph::Graph graph, Eigen::MatrixXd weights, int num_threads, LinkOptions link = {});

  int num_agents() const override { return graph_.num_nodes; }
  const std::vector<int>& local_agents() const override { return local_; }
  void mix(Round round, std::span<const float* const> msgs, std::span<float* const> outs, std::size_t len) override;
  void gather_for_logging(std::span<const double* const> local, std::size_t len, double* all) override;
  int min_over_processes(int value) override { return value; }
  std::size_t floats_sent() const override { return floats_sent_; }
  bool skips_iteration(int agent) const override { return link_.straggles(iteration_, agent); }
  // The iteration the next mix belongs to (the first mix is iteration 0).
  int iteration() const { return iteration_; }
  // Tests: the tracking mass sent but not yet taken in under the running-sum rule,
  // sum over receivers i and neighbours j of W_ij (S_j - R_ij), per element (len
  // doubles; empty before the first lossy mix). With it, sum_i x_i + in flight =
  // sum_i uhat_i at every iteration, whatever is lost or late.
  std::vector<double> tracking_in_flight() const;

 private:
  void lossy_mix(Round round, std::span<const float* const> msgs, std::span<float* const> outs, std::size_t len);

  graph::Graph graph_;
  Eigen::MatrixXd weights_;
  std::vector<int> local_;
  // Per agent: the senders {i} + N_i in ascending order and their weights W_ij.
  std::vector<std::vector<int>> sources_;
  std::vector<std::vector<double>> source_weights_;
  int num_threads_;
  std::size_t floats_sent_ = 0;
  // Link model state: the rounds alternate, tracking first; messages kept for
  // `delay` iterations ([round][slot] -> n x len floats, slot = iteration mod
  // (delay + 1)); running sums of the tracking messages per slot (n x len
  // doubles); per receiver and neighbour the running sum last received.
  LinkModel link_;
  int iteration_ = 0;
  bool in_tracking_ = true;
  std::size_t lossy_len_ = 0;
  std::vector<std::vector<float>> history_[2];
  std::vector<std::vector<double>> sums_;
  std::vector<std::vector<std::vector<double>>> last_sum_;  // [i][position of j in sources_[i]]
};

}  // namespace depaint::comm
