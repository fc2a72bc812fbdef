// One agent per OS process: rank i of the MPI job is agent i, so
// local_agents() = {rank}. Learning messages travel only along the graph's
// edges (point-to-point Isend/Irecv on an MPI distributed-graph communicator
// built from the topology); each rank then mixes with comm::weighted_sum over
// {i} + N_i in ascending j, the same kernel and order as the in-process backend,
// so results agree bit for bit.
//
// Every wait is a poll against a deadline (`timeout_seconds`): if a neighbour
// dies or hangs, this rank prints
//   error: rank i: no message from neighbour j for T s (round R, iteration t)
// and calls MPI_Abort, instead of blocking forever.
//
// Logging and output are separate from learning and use their own communicator:
// gather_for_logging gathers to rank 0 (a collective over all ranks, logging
// only), or, with private_metrics, sends nothing and fills only this rank's
// entry (the others are zero). gather_to_root carries the final policy.
#pragma once

#include <mpi.h>

#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "comm/communicator.hpp"
#include "graph/topology.hpp"

namespace depaint::comm {

struct MpiOptions {
  double timeout_seconds = 60;  // longest wait for any one message before aborting
  bool private_metrics = false;  // gather_for_logging sends nothing
  std::string audit_path;        // non-empty: append one line per message sent to this file
};

class MpiCommunicator final : public Communicator {
 public:
  // `world` must have exactly graph.num_nodes ranks (checked). Collective over `world`.
  MpiCommunicator(const graph::Graph& graph, const Eigen::MatrixXd& weights, MPI_Comm world,
                  MpiOptions options);
  ~MpiCommunicator() override;
  MpiCommunicator(const MpiCommunicator&) = delete;
  MpiCommunicator& operator=(const MpiCommunicator&) = delete;

  int num_agents() const override { return size_; }
  const std::vector<int>& local_agents() const override { return local_; }
  void mix(Round round, std::span<const float* const> msgs, std::span<float* const> outs,
           std::size_t len) override;
  void gather_for_logging(std::span<const double* const> local, std::size_t len,
                          double* all) override;
  // One MPI_MIN all-reduce of one int, audited as "failure_agreement".
  int min_over_processes(int value) override;
  std::size_t floats_sent() const override { return floats_sent_; }

  // Output, not learning: every rank's `len` floats to rank 0 (`all`, rank-major,
  // is written on rank 0 only). Used once, for the final policy file.
  void gather_to_root(const float* mine, std::size_t len, float* all);
  // Coordination, not learning: the smallest `value` over all ranks (resume agreement).
  int min_over_ranks(int value);
  // Coordination, not learning: true when `stop` is true on any rank (one int per rank
  // after each iteration, so that a signal stops every rank after the same iteration).
  bool any_rank(bool stop);
  // The iteration the next mix belongs to (for messages); the first mix is iteration 0.
  void set_iteration(int iteration) { iteration_ = iteration; }
  int rank() const { return rank_; }
  // Doubles this rank sent for logging (gather_for_logging), and floats of output.
  std::size_t logging_doubles_sent() const { return logging_doubles_sent_; }

 private:
  // Poll `requests` until all complete; on timeout report and abort. `peer_of[k]`
  // names the rank request k waits for (-1: unknown, e.g. a collective).
  void wait_all(std::vector<MPI_Request>& requests, const std::vector<int>& peer_of,
                const std::string& what);
  void audit(int dest, const char* kind, std::size_t len);
  int agree(int value, MPI_Op op, const char* kind, const char* what);

  MPI_Comm world_ = MPI_COMM_NULL;    // logging, output, coordination (a duplicate)
  MPI_Comm neighbours_ = MPI_COMM_NULL;  // distributed graph: learning messages only
  int rank_ = 0, size_ = 0;
  std::vector<int> local_;
  std::vector<int> nbrs_;           // N_i, ascending
  std::vector<int> sources_;        // {i} + N_i, ascending
  std::vector<double> weights_;     // W_ij for sources_
  std::vector<std::vector<float>> inbox_;  // one buffer per neighbour
  MpiOptions options_;
  std::FILE* audit_ = nullptr;
  int iteration_ = 0;
  bool in_tracking_ = true;  // tracking comes first in every iteration
  std::size_t floats_sent_ = 0, logging_doubles_sent_ = 0;
};

}  // namespace depaint::comm
