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
// mpi_mode = "async" (MpiOptions::async, mpi_async.cpp): no round waits for
// every neighbour. Per link and round at most one message is in flight; a rank
// sends whenever a link is free, also while it waits, so waiting ranks never
// starve each other. Messages are float32, [iteration, flags, payload]. The
// tracking round sends mass, not states: the share W_kj z_j owed to neighbour k
// (kept here while the link is busy), as the float32 delta of a double pending
// sum whose rounding residual stays at the sender, so no mass is lost to
// rounding; a message the link model loses stays pending and leaves with the
// next. The parameters round sends the newest message; the receiver mixes each
// value once. A rank waits only while a neighbour's newest value is more than
// `max_staleness` iterations older than its own; a neighbour silent for
// `timeout_seconds` is then dropped (warning on stderr) instead of aborting, and
// a rank that has finished says so in a final message (finish_async), so it is
// neither waited for nor dropped. Not bit-reproducible (docs/mpi.md).
//
// delay_seconds (link_delay_seconds): each learning message is held that long
// at the sender before it is handed to MPI (sync: every round then takes at
// least that long; async: it is sent when its time has come).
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
  double delay_seconds = 0;      // link_delay_seconds: hold each learning message this long before sending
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
  // Async: neighbours dropped after a timeout so far, and neighbours that said they finished.
  int neighbours_dropped() const;
  int neighbours_finished() const;
  // Async: this process has given up on another rank (rank 0 missed its final policy, the final
  // messages did not leave, or the end barrier timed out: a rank never reached the end). MPI_Finalize would then wait for the lost rank for ever (a
  // fence over every process), so the caller should exit without it (docs/mpi.md).
  static bool lost_a_rank();
  // Async: this rank has done its last iteration. Sends every neighbour a final message in each
  // round (its pending tracking mass and its newest parameters, flagged final, never lost), waits
  // up to timeout_seconds for them to leave, and sends no learning message after. Idempotent;
  // a no-op in sync mode.
  void finish_async();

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
  void wait_all(std::vector<MPI_Request>& requests, const std::vector<int>& peer_of, const char* what,
                const char* what2 = "");
  void audit(int dest, const char* kind, std::size_t len);
  int agree(int value, MPI_Op op, const char* kind, const char* what);
  void hold_for_delay() const;  // sync: link_delay_seconds before a round's sends
  void lossy_sync_mix(Round round, const float* msg, float* out, std::size_t len);
  void prepare_link_buffers(std::size_t len);  // once, for the first round's length (mix checks the rest)
  void sync_close();  // sync with the link model: take in late messages, complete every send (destructor)
  // async (mpi_async.cpp)
  using Clock = std::chrono::steady_clock;
  void prepare_async(std::size_t len);  // once, as prepare_link_buffers
  void async_mix(Round round, const float* msg, float* out, std::size_t len);
  void async_drain();                     // take in every message that has arrived, re-post the receives
  void async_offer();                      // tracking: give this iteration's kept shares to links now free
  void async_send_ready();                 // send what is due on every free link (both rounds)
  bool async_idle(int r, std::size_t k);   // no message of round r in flight to neighbour k
  bool async_silent(std::size_t k) const { return gone_[k] || final_[0][k] || final_[1][k]; }
  void async_gather_to_root(const float* mine, std::size_t len, float* all);
  void async_close();                      // complete or cancel every outstanding request (destructor)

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
  // Per-round scratch, sized once (the mix loops allocate nothing).
  std::vector<MPI_Request> requests_;
  std::vector<MPI_Request> recvs_;
  std::vector<int> peer_of_, peers_, arrived_, wait_done_;
  std::vector<SumTerm> terms_;
  std::vector<const float*> view_;

  // Link model, synchronous ([r]: 0 tracking, 1 parameters; [slot]: iteration mod (delay + 1)).
  LinkModel link_;
  std::size_t link_len_ = 0;
  std::vector<std::vector<double>> sums_;          // [slot] own running sums of tracking messages
  std::vector<std::vector<float>> own_[2];         // [r][slot] own messages (params and naive tracking)
  std::vector<std::vector<MPI_Request>> sends_[2];  // [r][slot] per neighbour
  std::vector<std::vector<double>> inbox_sum_;     // per neighbour: arriving running sum
  std::vector<std::vector<double>> last_sum_;      // per neighbour: running sum last taken in

  // Async ([r][k]: round, neighbour). Messages: len + 3 floats, [iteration, flags, weight, payload].
  std::vector<std::vector<float>> send_buf_[2], recv_buf_[2];
  std::vector<MPI_Request> send_req_[2], recv_req_[2];
  std::vector<char> queued_[2];          // a message waits in send_buf_ for its release time
  std::vector<Clock::time_point> release_at_[2];
  std::vector<int> sent_iter_[2];        // iteration of the newest message handed to MPI (-1: none)
  std::vector<int> attempts_[2];         // sends tried on the link (the link model's loss draws)
  std::vector<int> latest_iter_[2];      // iteration of the newest message received (-1: none)
  std::vector<char> final_[2];           // the neighbour's final message of round r has arrived
  std::vector<char> gone_;               // [k] dropped after a timeout
  std::vector<double> column_weights_;   // [k] W_(nbr k, this rank)
  std::vector<std::vector<double>> pending_;  // [k] tracking mass owed to k, not yet handed to MPI
  std::vector<char> has_pending_;        // [k]
  std::vector<int> pending_iter_;        // [k] iteration whose share pending_ holds
  std::vector<int> drop_iter_;           // [k] iteration of the last tracking send the link model dropped
  std::vector<int> drop_param_iter_;     // [k] iteration of the last parameters message it dropped
  std::vector<char> share_kept_;         // [k] this iteration's share for k stayed here (link busy)
  std::vector<std::vector<double>> arrived_mass_;  // [k] tracking mass arrived, not yet mixed
  std::vector<double> pending_w_, arrived_w_;      // [k] the same for the push-sum weight
  double weight_ = 1.0;                  // this rank's push-sum weight w (x = m / w)
  std::vector<float> last_x_;            // x the learner was given last
  std::vector<double> mass_;             // this iteration's m = z + (w - 1) x
  std::vector<std::vector<float>> latest_params_;  // [k] newest parameters message received (len + 3)
  std::vector<int> mixed_iter_;          // [k] iteration of the parameters last mixed
  std::vector<float> own_params_;        // this rank's newest parameters message (len + 3)
  double keep_ = 0;                      // tracking: weight of this rank's own message this iteration
  const float* own_msg_ = nullptr;       // tracking: this iteration's own message (during the round)
  bool finished_ = false;               // finish_async has run
  bool waiting_ = false;                 // in the staleness wait
};

}  // namespace depaint::comm
