// mpi_mode = "async" (MpiOptions::async; docs/mpi.md, "Asynchronous mode"): no
// round waits for every neighbour. Per link and round at most one message is
// in flight; a rank sends whenever a link is free, also while it waits, so
// waiting ranks never starve each other. Messages are float32, [iteration,
// flags, push-sum weight, payload]. The tracking round sends mass, not states:
// the share W_kj z_j owed to neighbour k (kept here while the link is busy), as
// the float32 delta of a double pending sum whose rounding residual stays at
// the sender, so no mass is lost to rounding; a message the link model loses
// stays pending and leaves with the next. The parameters round sends the
// newest message; the receiver mixes each value once. A rank waits only while
// a neighbour's newest value is more than `max_staleness` iterations older
// than its own; a neighbour silent for `timeout_seconds` is then dropped
// (warning on stderr) instead of aborting, and a rank that has finished says
// so in a final message (finish), so it is neither waited for nor dropped.
// Not bit-reproducible.
#pragma once

#include <chrono>
#include <vector>

#include "comm/mpi.hpp"

namespace depaint::comm {

class AsyncMpiCommunicator final : public MpiCommunicator {
 public:
  // Also one small blocking exchange with every neighbour (connections exist before the bulk traffic).
  AsyncMpiCommunicator(const graph::Graph& graph, const Eigen::MatrixXd& weights, MPI_Comm world, MpiOptions options);
  ~AsyncMpiCommunicator() override;  // completes or cancels every outstanding request

  // No per-iteration agreements (they would make every rank wait for the slowest): a rank that
  // fails stops alone and its neighbours drop it after the timeout; mpirun forwards a signal to
  // every rank, and each stops on its own.
  int min_over_processes(int value) override { return value; }
  bool any_rank(bool stop) override { return stop; }
  // Point to point with a deadline, not a collective: a rank that is gone cannot hold up the others.
  void gather_to_root(const float* mine, std::size_t len, float* all) override;
  int neighbours_dropped() const override;
  int neighbours_finished() const override;
  // This rank has done its last iteration. Sends every neighbour a final message in each round
  // (its pending tracking mass and its newest parameters, flagged final, never lost), waits up to
  // timeout_seconds for them to leave, and sends no learning message after. Idempotent.
  void finish();

 private:
  void mix_round(Round round, const float* msg, float* out, std::size_t len) override;
  void prepare(std::size_t len);    // once, for the first round's length
  void drain();                     // take in every message that has arrived, re-post the receives
  void offer();                     // tracking: give this iteration's kept shares to links now free
  void send_ready();                // send what is due on every free link (both rounds)
  bool idle(int r, std::size_t k);  // no message of round r in flight to neighbour k
  bool silent(std::size_t k) const { return gone_[k] || final_[0][k] || final_[1][k]; }

  // [r][k]: round (0 tracking, 1 parameters), neighbour. Messages: len + 3 floats.
  std::vector<std::vector<float>> send_buf_[2], recv_buf_[2];
  std::vector<MPI_Request> send_req_[2], recv_req_[2];
  std::vector<char> queued_[2];  // a message waits in send_buf_ for its release time
  std::vector<Clock::time_point> release_at_[2];
  std::vector<int> sent_iter_[2];                  // iteration of the newest message handed to MPI (-1: none)
  std::vector<int> attempts_[2];                   // sends tried on the link (the link model's loss draws)
  std::vector<int> latest_iter_[2];                // iteration of the newest message received (-1: none)
  std::vector<char> final_[2];                     // the neighbour's final message of round r has arrived
  std::vector<char> gone_;                         // [k] dropped after a timeout
  std::vector<double> column_weights_;             // [k] W_(nbr k, this rank)
  std::vector<std::vector<double>> pending_;       // [k] tracking mass owed to k, not yet handed to MPI
  std::vector<char> has_pending_;                  // [k]
  std::vector<int> pending_iter_;                  // [k] iteration whose share pending_ holds
  std::vector<int> drop_iter_;                     // [k] iteration of the last tracking send the link model dropped
  std::vector<int> drop_param_iter_;               // [k] iteration of the last parameters message it dropped
  std::vector<char> share_kept_;                   // [k] this iteration's share for k stayed here (link busy)
  std::vector<std::vector<double>> arrived_mass_;  // [k] tracking mass arrived, not yet mixed
  std::vector<double> pending_w_, arrived_w_;      // [k] the same for the push-sum weight
  double weight_ = 1.0;                            // this rank's push-sum weight w (x = m / w)
  std::vector<float> last_x_;                      // x the learner was given last
  std::vector<double> mass_;                       // this iteration's m = z + (w - 1) x
  std::vector<std::vector<float>> latest_params_;  // [k] newest parameters message received (len + 3)
  std::vector<int> mixed_iter_;                    // [k] iteration of the parameters last mixed
  std::vector<float> own_params_;                  // this rank's newest parameters message (len + 3)
  std::vector<const float*> view_;                 // the parameters round's sources, in sources_ order
  double keep_ = 0;                                // tracking: weight of this rank's own message this iteration
  bool finished_ = false;                          // finish has run
  bool waiting_ = false;                           // in the staleness wait
};

}  // namespace depaint::comm
