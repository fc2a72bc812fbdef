// mpi_mode = "sync" (the default): every round waits for every neighbour's
// message, then mixes with comm::weighted_sum over {i} + N_i in ascending j,
// the same kernel and order as the in-process backend, so results agree bit
// for bit.
//
// With the link model active the events are drawn from the same hash on both
// ends of each link, so this mode stays bit-identical to the in-process
// backend with the same link options: the sender does not send a lost
// message, the receiver does not wait for it, a late message is received
// `delay` iterations after it was sent, and the tracking round sends running
// sums (doubles).
#pragma once

#include <vector>

#include "comm/mpi.hpp"

namespace depaint::comm {

class SyncMpiCommunicator final : public MpiCommunicator {
 public:
  SyncMpiCommunicator(const graph::Graph& graph, const Eigen::MatrixXd& weights, MPI_Comm world, MpiOptions options);
  ~SyncMpiCommunicator() override;  // takes in late messages, completes every send

  int min_over_processes(int value) override;  // one MPI_MIN all-reduce of one int ("failure_agreement")
  void gather_to_root(const float* mine, std::size_t len, float* all) override;  // one MPI_Igather
  bool any_rank(bool stop) override;  // one MPI_MAX all-reduce of one int ("stop_agreement")

 private:
  void mix_round(Round round, const float* msg, float* out, std::size_t len) override;
  void reliable_mix(Round round, const float* msg, float* out, std::size_t len);
  void lossy_mix(Round round, const float* msg, float* out, std::size_t len);
  void hold_for_delay() const;                 // link_delay_seconds before a round's sends
  void prepare_link_buffers(std::size_t len);  // once, for the first round's length

  // Per-round scratch, sized once (the mix loops allocate nothing).
  std::vector<std::vector<float>> inbox_;  // one buffer per neighbour
  std::vector<MPI_Request> requests_;      // receives then sends, per neighbour
  std::vector<MPI_Request> recvs_;
  std::vector<int> peer_of_, peers_, arrived_;
  std::vector<SumTerm> terms_;
  std::vector<const float*> view_;

  // Link model ([r]: 0 tracking, 1 parameters; [slot]: iteration mod (delay + 1)).
  std::vector<std::vector<double>> sums_;           // [slot] own running sums of tracking messages
  std::vector<std::vector<float>> own_[2];          // [r][slot] own messages (params and naive tracking)
  std::vector<std::vector<MPI_Request>> sends_[2];  // [r][slot] per neighbour
  std::vector<std::vector<double>> inbox_sum_;      // per neighbour: arriving running sum
  std::vector<std::vector<double>> last_sum_;       // per neighbour: running sum last taken in
};

}  // namespace depaint::comm
