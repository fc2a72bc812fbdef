// One agent per OS process: rank i of the MPI job is agent i, so
// local_agents() = {rank}. Learning messages travel only along the graph's
// edges (point-to-point Isend/Irecv on an MPI distributed-graph communicator
// built from the topology). Two modes share these links (this class) and
// differ in how a round is mixed:
//   mpi_mode = "sync"  (SyncMpiCommunicator, mpi_sync.hpp): every round waits
//                      for every neighbour; bit-identical to the in-process backend.
//   mpi_mode = "async" (AsyncMpiCommunicator, mpi_async.hpp): bounded staleness,
//                      push-sum tracking; not bit-reproducible (docs/mpi.md).
// make_mpi_communicator builds the one MpiOptions::async asks for.
//
// Every wait is a poll against a deadline (`timeout_seconds`): if a neighbour
// dies or hangs, this rank prints
//   error: rank i: no message from neighbour j for T s (round R, iteration t)
// and calls MPI_Abort, instead of blocking forever (async drops the neighbour instead).
// Between polls a wait yields the core (sched_yield) for its first `spin_seconds`,
// then sleeps, 20 us doubling to 1 ms. Yielding, not sleeping, is what lets 3 ranks
// share 2 cores at the in-process speed: a rank whose neighbour is descheduled on
// its core hands the core over at once and sees the message at the next poll
// (sleeps made each of an iteration's five waits up to 1 ms late; docs/performance.md,
// "MPI waits"). The sleeps keep long waits (rank 0 writing files, many ranks per
// core) from taking the cores of the ranks that compute. MPI_Waitsome would not
// block either: Open MPI 4.1 spins in it, yielding only when oversubscribed.
//
// Link model (comm/link_model.hpp): the same events as in-process, drawn from
// the same hash on both ends of each link.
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
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "comm/communicator.hpp"
#include "comm/link_model.hpp"
#include "graph/topology.hpp"

namespace depaint::comm {

struct MpiOptions {
  double timeout_seconds = 60;   // longest wait for any one message before aborting
  double spin_seconds = 0.01;    // a wait yields the core between polls this long, then sleeps between them
  bool private_metrics = false;  // gather_for_logging sends nothing
  std::string audit_path;        // non-empty: append one line per message sent to this file
  LinkOptions link;              // unreliable links (inactive by default)
  bool async = false;            // mpi_mode = "async"
  int max_staleness = 10;        // async: newest neighbour value mixed is at most this many iterations old
  double delay_seconds = 0;      // link_delay_seconds: hold each learning message this long before sending
  // Called with the error message just before this rank calls MPI_Abort (a timeout): the trainer
  // leaves it in the run folder, since `mpirun --enable-recovery` exits 0 after an abort.
  std::function<void(const std::string&)> before_abort;
};

// The links of one rank (its graph communicator, neighbours, mixing weights,
// deadlines, audit file) and what both modes do alike: argument and
// round-order checks, logging, coordination.
class MpiCommunicator : public Communicator {
 public:
  ~MpiCommunicator() override;
  MpiCommunicator(const MpiCommunicator&) = delete;
  MpiCommunicator& operator=(const MpiCommunicator&) = delete;

  int num_agents() const override { return size_; }
  const std::vector<int>& local_agents() const override { return local_; }
  // Checks the buffers and the round order, then mixes the round the mode's way.
  void mix(Round round, std::span<const float* const> msgs, std::span<float* const> outs, std::size_t len) final;
  void gather_for_logging(std::span<const double* const> local, std::size_t len, double* all) override;
  std::size_t floats_sent() const override { return floats_sent_; }
  bool skips_iteration(int agent) const override { return link_.straggles(iteration_, agent); }

  // Output, not learning: every rank's `len` floats to rank 0 (`all`, rank-major,
  // is written on rank 0 only). Used once, for the final policy file.
  virtual void gather_to_root(const float* mine, std::size_t len, float* all) = 0;
  // Coordination, not learning: the smallest `value` over all ranks (resume agreement).
  int min_over_ranks(int value);
  // Coordination, not learning: true when `stop` is true on any rank (sync: one int per rank
  // after each iteration, so that a signal stops every rank after the same iteration).
  virtual bool any_rank(bool stop) = 0;
  // Async: neighbours dropped after a timeout so far, and neighbours that said they finished (sync: 0).
  virtual int neighbours_dropped() const { return 0; }
  virtual int neighbours_finished() const { return 0; }
  // Async: this process has given up on another rank (rank 0 missed its final policy, the final
  // messages did not leave, or the end barrier timed out: a rank never reached the end). MPI_Finalize
  // would then wait for the lost rank for ever (a fence over every process), so the caller should
  // exit without it (docs/mpi.md).
  static bool lost_a_rank();

  // The iteration the next mix belongs to (for messages); the first mix is iteration 0.
  void set_iteration(int iteration) { iteration_ = iteration; }
  int rank() const { return rank_; }
  // Doubles this rank sent for logging (gather_for_logging), and floats of output.
  std::size_t logging_doubles_sent() const { return logging_doubles_sent_; }

 protected:
  // `world` must have exactly graph.num_nodes ranks (checked). Collective over `world`.
  MpiCommunicator(const graph::Graph& graph, const Eigen::MatrixXd& weights, MPI_Comm world, MpiOptions options);
  // One round of this rank's single agent: `msg` in, `out` (both `len` floats).
  virtual void mix_round(Round round, const float* msg, float* out, std::size_t len) = 0;
  // The first round's length sizes the per-link buffers (true: size them now); every
  // later message must have that length (a std::invalid_argument otherwise).
  bool first_link_length(std::size_t len);
  using Clock = std::chrono::steady_clock;
  // Between two polls of a wait that has lasted `waited`: yield the core while waited < spin_seconds,
  // else sleep `sleep` and double it (up to kLongestSleep). Numbers never depend on it.
  void pause_between_polls(Clock::duration waited, std::chrono::microseconds& sleep) const;
  static constexpr std::chrono::microseconds kFirstSleep{20}, kLongestSleep{1000};
  // Poll `requests` until all complete; on timeout report and abort. `peer_of[k]`
  // names the rank request k waits for (-1: unknown, e.g. a collective).
  void wait_all(std::vector<MPI_Request>& requests, const std::vector<int>& peer_of, const char* what,
                const char* what2 = "");
  void audit(int dest, const char* kind, std::size_t len);
  // "error: rank r: MESSAGE" on stderr, options_.before_abort, then MPI_Abort of the job.
  void abort_with(const std::string& message);
  int agree(int value, MPI_Op op, const char* kind, const char* what);
  static int int_count(std::size_t len, const char* what);  // len as an MPI count; too long throws
  static void note_lost_rank();                             // lost_a_rank() is true from now on

  MPI_Comm world_ = MPI_COMM_NULL;       // logging, output, coordination (a duplicate)
  MPI_Comm neighbours_ = MPI_COMM_NULL;  // distributed graph: learning messages only
  int rank_ = 0, size_ = 0;
  std::vector<int> local_;       // {rank_}
  std::vector<int> nbrs_;        // N_i, ascending
  std::vector<int> sources_;     // {i} + N_i, ascending
  std::vector<double> weights_;  // W_ij for sources_
  MpiOptions options_;
  std::FILE* audit_ = nullptr;
  int iteration_ = 0;
  std::size_t floats_sent_ = 0, logging_doubles_sent_ = 0;
  LinkModel link_;
  std::size_t link_len_ = 0;              // message length the per-link buffers hold (0: not sized yet)
  std::chrono::duration<double> spin_{};  // options_.spin_seconds

 private:
  bool in_tracking_ = true;     // tracking comes first in every iteration
  std::vector<int> wait_done_;  // wait_all's scratch
};

// The communicator MpiOptions::async names. Collective over `world`.
std::unique_ptr<MpiCommunicator> make_mpi_communicator(const graph::Graph& graph, const Eigen::MatrixXd& weights,
                                                       MPI_Comm world, MpiOptions options);

}  // namespace depaint::comm
