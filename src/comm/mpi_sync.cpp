#include "comm/mpi_sync.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>

namespace depaint::comm {

namespace {

// Tags carry (iteration mod 2^14, round): a message from another iteration can
// never be matched by mistake (it would show up as a timeout instead).
int tag_of(int iteration, Round round) { return (iteration % 16384) * 2 + (round == Round::kTracking ? 0 : 1); }

}  // namespace

SyncMpiCommunicator::SyncMpiCommunicator(const graph::Graph& graph, const Eigen::MatrixXd& weights, MPI_Comm world,
                                         MpiOptions options)
    : MpiCommunicator(graph, weights, world, std::move(options)) {
  inbox_.resize(nbrs_.size());
  const std::size_t degree = nbrs_.size();
  requests_.assign(2 * degree, MPI_REQUEST_NULL);
  peer_of_.assign(2 * degree, -1);
  for (std::size_t k = 0; k < degree; ++k) peer_of_[k] = nbrs_[k];
  peers_ = nbrs_;
  recvs_.assign(degree, MPI_REQUEST_NULL);
  arrived_.assign(degree, -1);
  terms_.reserve(sources_.size());
  view_.reserve(sources_.size());
}

SyncMpiCommunicator::~SyncMpiCommunicator() {
  if (link_len_ == 0) return;
  const std::vector<int>& peers = peers_;
  // Take in the late messages still on their way to this rank, then complete every send.
  {
    const int delay = link_.options().delay;
    const int count = int_count(link_len_, "mix");
    std::vector<double> sink_d(link_len_);
    std::vector<float> sink_f(link_len_);
    for (int sent = std::max(0, iteration_ - delay); sent < iteration_; ++sent)
      for (Round round : {Round::kTracking, Round::kParameters}) {
        const bool running = round == Round::kTracking && !link_.options().naive_tracking;
        std::vector<MPI_Request> recvs(nbrs_.size(), MPI_REQUEST_NULL);
        for (std::size_t k = 0; k < nbrs_.size(); ++k) {
          if (link_.lost(sent, round, nbrs_[k], rank_)) continue;
          if (running)
            MPI_Irecv(sink_d.data(), count, MPI_DOUBLE, nbrs_[k], tag_of(sent, round), neighbours_, &recvs[k]);
          else
            MPI_Irecv(sink_f.data(), count, MPI_FLOAT, nbrs_[k], tag_of(sent, round), neighbours_, &recvs[k]);
          wait_all(recvs, peers, "late messages at the end");
        }
      }
    for (auto& per_round : sends_)
      for (auto& slot : per_round) wait_all(slot, peers, "sends at the end");
  }
}

void SyncMpiCommunicator::mix_round(Round round, const float* msg, float* out, std::size_t len) {
  if (!link_.active()) {
    reliable_mix(round, msg, out, len);
    return;
  }
  if (first_link_length(len)) prepare_link_buffers(len);
  lossy_mix(round, msg, out, len);
}

void SyncMpiCommunicator::reliable_mix(Round round, const float* msg, float* out, std::size_t len) {
  const int count = int_count(len, "mix");
  const int tag = tag_of(iteration_, round);
  const std::size_t deg = nbrs_.size();
  for (std::size_t k = 0; k < deg; ++k) {
    inbox_[k].resize(len);  // allocates at the first round only
    MPI_Irecv(inbox_[k].data(), count, MPI_FLOAT, nbrs_[k], tag, neighbours_, &requests_[k]);
  }
  hold_for_delay();
  for (std::size_t k = 0; k < deg; ++k) {
    // The same vector goes to every neighbour, and nowhere else.
    MPI_Isend(msg, count, MPI_FLOAT, nbrs_[k], tag, neighbours_, &requests_[deg + k]);
    audit(nbrs_[k], round_name(round), len);
  }
  wait_all(requests_, peer_of_, "round ", round_name(round));
  floats_sent_ += len * deg;

  view_.clear();
  std::size_t next = 0;
  for (int j : sources_) view_.push_back(j == rank_ ? msg : inbox_[next++].data());
  weighted_sum(weights_, view_, out, len);
}

void SyncMpiCommunicator::gather_to_root(const float* mine, std::size_t len, float* all) {
  const int count = int_count(len, "gather");
  std::vector<MPI_Request> request(1, MPI_REQUEST_NULL);
  MPI_Igather(mine, count, MPI_FLOAT, rank_ == 0 ? all : nullptr, count, MPI_FLOAT, 0, world_, &request[0]);
  if (rank_ != 0) audit(0, "final_policy", len);
  wait_all(request, {-1}, "final policy gather to rank 0");
  if (audit_ != nullptr) std::fflush(audit_);
}

int SyncMpiCommunicator::min_over_processes(int value) {
  return agree(value, MPI_MIN, "failure_agreement", "non-finite update agreement");
}

bool SyncMpiCommunicator::any_rank(bool stop) {
  return agree(stop ? 1 : 0, MPI_MAX, "stop_agreement", "stop agreement") != 0;
}

void SyncMpiCommunicator::hold_for_delay() const {
  if (options_.delay_seconds > 0) std::this_thread::sleep_for(std::chrono::duration<double>(options_.delay_seconds));
}

void SyncMpiCommunicator::prepare_link_buffers(std::size_t len) {
  const std::size_t slots = static_cast<std::size_t>(link_.options().delay) + 1, deg = nbrs_.size();
  sums_.assign(slots, std::vector<double>(len, 0.0));
  inbox_sum_.assign(deg, std::vector<double>(len));
  last_sum_.assign(deg, std::vector<double>(len, 0.0));
  for (auto& box : inbox_) box.resize(len);
  for (int r = 0; r < 2; ++r) {
    own_[r].assign(slots, std::vector<float>(len));
    sends_[r].assign(slots, std::vector<MPI_Request>(deg, MPI_REQUEST_NULL));
  }
}

void SyncMpiCommunicator::lossy_mix(Round round, const float* msg, float* out, std::size_t len) {
  const int r = round == Round::kTracking ? 0 : 1;
  const bool running = r == 0 && !link_.options().naive_tracking;
  const int t = iteration_;
  const std::size_t slots = sums_.size(), slot = static_cast<std::size_t>(t) % slots, deg = nbrs_.size();
  const int count = int_count(len, "mix");
  // The sends that last used this slot were taken in one iteration ago at the latest.
  wait_all(sends_[r][slot], peers_, "sends of round ", round_name(round));
  const bool straggling = link_.straggles(t, rank_);
  if (running) {  // the same arithmetic as the in-process backend's running sums
    const std::vector<double>& before = sums_[(slot + slots - 1) % slots];
    std::vector<double>& now = sums_[slot];
    for (std::size_t k = 0; k < len; ++k) now[k] = t == 0 ? 0.0 : before[k];
    if (!straggling)
      for (std::size_t k = 0; k < len; ++k) now[k] += static_cast<double>(msg[k]);
  } else {
    std::copy(msg, msg + len, own_[r][slot].data());
  }
  std::vector<MPI_Request>& recvs = recvs_;
  std::vector<int>& arrived = arrived_;
  for (std::size_t k = 0; k < deg; ++k) {
    recvs[k] = MPI_REQUEST_NULL;
    arrived[k] = link_.arriving(t, round, nbrs_[k], rank_);
    if (arrived[k] < 0) continue;  // lost or too early: the sender knows and does not send it
    const int tag = tag_of(arrived[k], round);
    if (running)
      MPI_Irecv(inbox_sum_[k].data(), count, MPI_DOUBLE, nbrs_[k], tag, neighbours_, &recvs[k]);
    else
      MPI_Irecv(inbox_[k].data(), count, MPI_FLOAT, nbrs_[k], tag, neighbours_, &recvs[k]);
  }
  hold_for_delay();
  for (std::size_t k = 0; k < deg; ++k) {
    if (link_.lost(t, round, rank_, nbrs_[k])) continue;  // injected at the sender
    const int tag = tag_of(t, round);
    if (running)
      MPI_Isend(sums_[slot].data(), count, MPI_DOUBLE, nbrs_[k], tag, neighbours_, &sends_[r][slot][k]);
    else
      MPI_Isend(own_[r][slot].data(), count, MPI_FLOAT, nbrs_[k], tag, neighbours_, &sends_[r][slot][k]);
    audit(nbrs_[k], round_name(round), len);
    floats_sent_ += len;
  }
  wait_all(recvs, peers_, "round ", round_name(round));
  if (straggling) {
    std::copy(msg, msg + len, out);
    return;
  }
  if (running) {
    std::vector<SumTerm>& terms = terms_;
    terms.clear();
    std::size_t next = 0;
    for (std::size_t s = 0; s < sources_.size(); ++s) {
      const int j = sources_[s];
      SumTerm term;
      term.weight = weights_[s];
      if (j == rank_) {
        term.own = msg;
      } else {
        const std::size_t k = static_cast<std::size_t>(next++);
        if (arrived[k] < 0) continue;
        term.sum = inbox_sum_[k].data();
        term.last = last_sum_[k].data();
      }
      terms.push_back(term);
    }
    running_sum_mix(terms, out, len);
  } else {
    std::vector<const float*>& view = view_;
    view.clear();
    std::size_t next = 0;
    for (int j : sources_) {
      if (j == rank_) {
        view.push_back(msg);
      } else {
        const std::size_t k = next++;
        view.push_back(arrived[k] < 0 ? msg : inbox_[k].data());
      }
    }
    weighted_sum(weights_, view, out, len);
  }
}

}  // namespace depaint::comm
