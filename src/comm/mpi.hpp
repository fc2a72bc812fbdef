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
// Link model (comm/link_model.hpp): the same events as in-process, drawn from
// the same hash on both ends of each link, so the synchronous mode stays
// bit-identical to the in-process backend with the same link options: the
// sender does not send a lost message, the receiver does not wait for it, a
// late message is received `delay` iterations after it was sent, and the
// tracking round sends running sums (doubles).
//
// mpi_mode = "async" (MpiOptions::async): no round waits for every neighbour.
// Each round sends the newest value without blocking (skipped while the
// previous send to that neighbour is still in progress) and mixes the newest
// value received from each neighbour (parameters: once, when new; otherwise
// the weight goes to this rank), waiting only when that value is older
// than `max_staleness` iterations; a neighbour silent for `timeout_seconds` is
// then dropped from the mix for good (warning on stderr) instead of aborting.
// Tracking always uses running sums here, one per link, weighted at the sender;
// a busy link's share stays with the sender. Not bit-reproducible (docs/mpi.md).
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
#include "comm/link_model.hpp"
#include "graph/topology.hpp"

namespace depaint::comm {

struct MpiOptions {
  double timeout_seconds = 60;  // longest wait for any one message before aborting
  bool private_metrics = false;  // gather_for_logging sends nothing
  std::string audit_path;        // non-empty: append one line per message sent to this file
  LinkOptions link;              // unreliable links (inactive by default)
  bool async = false;            // mpi_mode = "async"
  int max_staleness = 10;        // async: newest neighbour value mixed is at most this many iterations old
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
  bool skips_iteration(int agent) const override { return link_.straggles(iteration_, agent); }
  // Async: neighbours dropped after a timeout so far.
  int neighbours_dropped() const;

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
  void lossy_sync_mix(Round round, const float* msg, float* out, std::size_t len);
  void async_mix(Round round, const float* msg, float* out, std::size_t len);
  void prepare_link_buffers(std::size_t len);
  void async_drain(int r);          // take in every message that has arrived (round r), re-post the receives
  void async_close();               // complete or cancel every outstanding request (destructor)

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

  // Link model and async state ([r]: 0 tracking, 1 parameters; [slot]: iteration mod (delay + 1)).
  LinkModel link_;
  std::size_t link_len_ = 0;
  std::vector<std::vector<double>> sums_;          // [slot] own running sums of tracking messages
  std::vector<std::vector<float>> own_[2];         // [r][slot] own messages (sync: params and naive tracking)
  std::vector<std::vector<MPI_Request>> sends_[2];  // [r][slot] per neighbour (sync)
  std::vector<std::vector<double>> inbox_sum_;     // per neighbour: arriving running sum
  std::vector<std::vector<double>> last_sum_;      // per neighbour: running sum last taken in
  // async
  std::vector<std::vector<double>> own_async_[2];  // [r][slot] [iteration, payload...] to send
  std::vector<std::vector<double>> recv_buf_[2], latest_[2], send_buf_[2];  // [r][k], len + 1 doubles
  std::vector<std::vector<float>> latest_f_;       // [k] newest parameters message as floats
  std::vector<MPI_Request> recv_req_[2], send_req_[2];  // [r][k]
  std::vector<int> latest_iter_[2];                // [r][k], -1: nothing yet
  std::vector<char> gone_;                         // [k] dropped after a timeout
  std::vector<int> mixed_iter_;                    // [k] iteration of the parameters last mixed
  std::vector<double> column_weights_;             // [k] W_(nbr k, this rank)
  std::vector<std::vector<double>> link_sum_;      // [k] tracking mass sent towards neighbour k so far (weighted)
  std::vector<int> queued_release_;                // [k] iteration the queued tracking message leaves (-1: none)
  std::vector<double> running_sum_;                // async: own running sum
};

}  // namespace depaint::comm
