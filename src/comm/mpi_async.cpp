// mpi_mode = "async" of the MPI communicator (mpi_async.hpp; docs/mpi.md, "Asynchronous mode").
//
// Per neighbour k and round r at most one message is in flight. A rank sends
// whenever a link is free and it has something new, at the start of a round and
// also while it waits for a neighbour: two ranks that wait for each other
// always send each other their newest values, so the staleness wait cannot
// deadlock (it did when sends happened only at the start of a round).
#include <algorithm>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <thread>

#include "comm/mpi_async.hpp"

namespace depaint::comm {

namespace {

// Every async message: [iteration, flags, push-sum weight (tracking; 0 for parameters), payload].
constexpr std::size_t kHead = 3;

int count_of(std::size_t len) {
  if (len + kHead > static_cast<std::size_t>(INT32_MAX))
    throw std::invalid_argument("mpi async: message of " + std::to_string(len) + " values exceeds MPI's int count");
  return static_cast<int>(len + kHead);
}

constexpr int kPolicyTag = 5;  // the final policy on world_ (async: point to point)
// How many timeouts the end of a run waits for a rank that is slow but not
// dropped (a rank 0 stopped for a while made the others give up, skip MPI_Finalize
// and so end the job without its outputs). Each timeout warns.
constexpr int kEndPatience = 20;
constexpr float kFinal = 1.0f;  // flags word: the sender has finished

}  // namespace

AsyncMpiCommunicator::AsyncMpiCommunicator(const graph::Graph& graph, const Eigen::MatrixXd& weights, MPI_Comm world,
                                           MpiOptions options)
    : MpiCommunicator(graph, weights, world, std::move(options)) {
  for (int j : nbrs_) column_weights_.push_back(weights(j, rank_));  // W_ji: j's weight on this rank
  // A neighbour that dies must not abort this rank from inside MPI: errors come back as codes
  // (ignored: a dead neighbour shows as silence, and is dropped after the timeout).
  MPI_Comm_set_errhandler(neighbours_, MPI_ERRORS_RETURN);
  MPI_Comm_set_errhandler(world_, MPI_ERRORS_RETURN);
  // One small blocking exchange with every neighbour first, so the connections exist before the
  // bulk traffic: over a slow shaped link a connection opened behind queued data can time out.
  std::vector<int> hello_out(nbrs_.size(), rank_), hello_in(nbrs_.size(), -1);
  std::vector<MPI_Request> requests(2 * nbrs_.size(), MPI_REQUEST_NULL);
  std::vector<int> peer_of(2 * nbrs_.size(), -1);
  for (std::size_t k = 0; k < nbrs_.size(); ++k) {
    MPI_Irecv(&hello_in[k], 1, MPI_INT, nbrs_[k], 2, neighbours_, &requests[k]);
    MPI_Isend(&hello_out[k], 1, MPI_INT, nbrs_[k], 2, neighbours_, &requests[nbrs_.size() + k]);
    peer_of[k] = nbrs_[k];
  }
  wait_all(requests, peer_of, "async set-up exchange");
}

void AsyncMpiCommunicator::prepare(std::size_t len) {
  const std::size_t deg = nbrs_.size();
  const int count = count_of(len);
  for (int r = 0; r < 2; ++r) {
    send_buf_[r].assign(deg, std::vector<float>(len + kHead, 0.0f));
    recv_buf_[r].assign(deg, std::vector<float>(len + kHead, 0.0f));
    send_req_[r].assign(deg, MPI_REQUEST_NULL);
    recv_req_[r].assign(deg, MPI_REQUEST_NULL);
    queued_[r].assign(deg, 0);
    release_at_[r].assign(deg, Clock::time_point{});
    sent_iter_[r].assign(deg, -1);
    attempts_[r].assign(deg, 0);
    latest_iter_[r].assign(deg, -1);
    final_[r].assign(deg, 0);
    for (std::size_t k = 0; k < deg; ++k)
      MPI_Irecv(recv_buf_[r][k].data(), count, MPI_FLOAT, nbrs_[k], r, neighbours_, &recv_req_[r][k]);
  }
  gone_.assign(deg, 0);
  pending_.assign(deg, std::vector<double>(len, 0.0));
  has_pending_.assign(deg, 0);
  pending_iter_.assign(deg, -1);
  drop_iter_.assign(deg, -1);
  drop_param_iter_.assign(deg, -1);
  share_kept_.assign(deg, 0);
  arrived_mass_.assign(deg, std::vector<double>(len, 0.0));
  latest_params_.assign(deg, std::vector<float>(len + kHead, 0.0f));
  mixed_iter_.assign(deg, -1);
  pending_w_.assign(deg, 0.0);
  arrived_w_.assign(deg, 0.0);
  weight_ = 1.0;
  last_x_.assign(len, 0.0f);
  mass_.assign(len, 0.0);
  own_params_.assign(len + kHead, 0.0f);
  own_params_[0] = -1.0f;  // no parameters message yet
}

bool AsyncMpiCommunicator::idle(int r, std::size_t k) {
  if (send_req_[r][k] == MPI_REQUEST_NULL) return true;
  int done = 0;
  MPI_Test(&send_req_[r][k], &done, MPI_STATUS_IGNORE);
  return done != 0;
}

void AsyncMpiCommunicator::drain() {
  const int count = count_of(link_len_);
  const std::size_t len = link_len_;
  for (int r = 0; r < 2; ++r)
    for (std::size_t k = 0; k < nbrs_.size(); ++k)
      while (recv_req_[r][k] != MPI_REQUEST_NULL) {
        int flag = 0;
        MPI_Test(&recv_req_[r][k], &flag, MPI_STATUS_IGNORE);
        if (!flag) break;
        const float* m = recv_buf_[r][k].data();
        const int it = static_cast<int>(m[0]);
        const bool last = m[1] == kFinal;
        if (!finished_) {  // after this rank's own end nothing is mixed any more
          if (r == 0) {
            double* mass = arrived_mass_[k].data();
            for (std::size_t e = 0; e < len; ++e) mass[e] += static_cast<double>(m[e + kHead]);
            arrived_w_[k] += static_cast<double>(m[2]);
          } else if (it > latest_iter_[1][k]) {  // MPI keeps one sender's messages in order; a guard
            recv_buf_[1][k].swap(latest_params_[k]);
          }
        }
        latest_iter_[r][k] = std::max(latest_iter_[r][k], it);
        if (last) {
          final_[r][k] = 1;  // nothing follows in this round
          break;
        }
        MPI_Irecv(recv_buf_[r][k].data(), count, MPI_FLOAT, nbrs_[k], r, neighbours_, &recv_req_[r][k]);
      }
}

void AsyncMpiCommunicator::offer() {
  // This iteration's share W_kj (m, w) for each link that is free and has nothing pending leaves the
  // weight this rank keeps for itself and becomes mass owed to k (sent after link_delay_seconds).
  const auto now = Clock::now();
  const std::size_t len = link_len_;
  for (std::size_t k = 0; k < nbrs_.size(); ++k) {
    if (!share_kept_[k] || has_pending_[k] || silent(k) || !idle(0, k)) continue;
    const double w = column_weights_[k];
    double* p = pending_[k].data();
    const double* m = mass_.data();
    for (std::size_t e = 0; e < len; ++e) p[e] += w * m[e];
    pending_w_[k] += w * weight_;
    keep_ -= w;
    share_kept_[k] = 0;
    has_pending_[k] = 1;
    pending_iter_[k] = iteration_;
    queued_[0][k] = 1;
    release_at_[0][k] =
        now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.delay_seconds));
  }
}

void AsyncMpiCommunicator::send_ready() {
  const auto now = Clock::now();
  const auto delay = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.delay_seconds));
  const std::size_t len = link_len_;
  const int count = count_of(len);
  const int own_iter = static_cast<int>(own_params_[0]);
  for (std::size_t k = 0; k < nbrs_.size(); ++k) {
    if (silent(k)) continue;
    // Tracking: the pending mass, once its delay is over; a drawn loss keeps it pending, tried
    // again at the next iteration (or at once while this rank waits for a neighbour).
    if (has_pending_[k] && queued_[0][k] && now >= release_at_[0][k] && (drop_iter_[k] < iteration_ || waiting_) &&
        idle(0, k)) {
      if (link_.dropped_attempt(attempts_[0][k]++, Round::kTracking, rank_, nbrs_[k])) {
        drop_iter_[k] = iteration_;
      } else {
        float* m = send_buf_[0][k].data();
        double* p = pending_[k].data();
        m[0] = static_cast<float>(pending_iter_[k]);
        m[1] = 0.0f;
        m[2] = static_cast<float>(pending_w_[k]);
        pending_w_[k] -= static_cast<double>(m[2]);
        for (std::size_t e = 0; e < len; ++e) {
          const float f = static_cast<float>(p[e]);
          m[e + kHead] = f;
          p[e] -= static_cast<double>(f);  // the rounding residual stays pending: no mass is lost
        }
        MPI_Isend(m, count, MPI_FLOAT, nbrs_[k], 0, neighbours_, &send_req_[0][k]);
        audit(nbrs_[k], round_name(Round::kTracking), len);
        floats_sent_ += len;
        sent_iter_[0][k] = pending_iter_[k];
        has_pending_[k] = 0;
        queued_[0][k] = 0;
      }
    }
    // Parameters: the newest message, held link_delay_seconds; a lost one is superseded by the next,
    // or, while this rank waits (no next one comes), tried again.
    if (!queued_[1][k] && own_iter > sent_iter_[1][k] && (own_iter > drop_param_iter_[k] || waiting_) && idle(1, k)) {
      std::copy(own_params_.begin(), own_params_.end(), send_buf_[1][k].begin());
      queued_[1][k] = 1;
      release_at_[1][k] = now + delay;
    }
    if (queued_[1][k] && now >= release_at_[1][k] && idle(1, k)) {
      queued_[1][k] = 0;
      const int it = static_cast<int>(send_buf_[1][k][0]);
      if (link_.dropped_attempt(attempts_[1][k]++, Round::kParameters, rank_, nbrs_[k])) {
        drop_param_iter_[k] = it;
        continue;
      }
      sent_iter_[1][k] = it;
      MPI_Isend(send_buf_[1][k].data(), count, MPI_FLOAT, nbrs_[k], 1, neighbours_, &send_req_[1][k]);
      audit(nbrs_[k], round_name(Round::kParameters), len);
      floats_sent_ += len;
    }
  }
}

void AsyncMpiCommunicator::mix_round(Round round, const float* msg, float* out, std::size_t len) {
  if (first_link_length(len)) prepare(len);
  const int r = round == Round::kTracking ? 0 : 1;
  const int t = iteration_;
  const std::size_t deg = nbrs_.size();
  drain();
  if (link_.straggles(t, rank_)) {  // computes nothing, sends nothing, takes nothing in
    std::copy(msg, msg + len, out);
    if (r == 0) std::copy(out, out + len, last_x_.begin());  // x is kept, w too
    return;
  }
  if (r == 0) {
    // Push-sum: this rank holds mass m = w x (x: what the learner was given last) and weight w;
    // the learner's message is z = x + (uhat - uhat_prev), so m = z + (w - 1) x.
    for (std::size_t e = 0; e < len; ++e)
      mass_[e] = static_cast<double>(msg[e]) + (weight_ - 1.0) * static_cast<double>(last_x_[e]);
    keep_ = 0;
    for (std::size_t s = 0; s < sources_.size(); ++s)
      if (sources_[s] == rank_) keep_ = weights_[s];
    for (std::size_t k = 0; k < deg; ++k) {
      keep_ += column_weights_[k];  // until a free link takes it (offer)
      share_kept_[k] = silent(k) ? 0 : 1;
    }
    offer();
  } else {
    own_params_[0] = static_cast<float>(t);
    own_params_[1] = 0.0f;
    std::copy(msg, msg + len, own_params_.begin() + kHead);
  }
  send_ready();

  // Bounded staleness: wait only for a neighbour whose newest value is too old; drop it after the timeout.
  const int need = t - options_.max_staleness;
  const auto start = Clock::now();
  const auto deadline =
      start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.timeout_seconds));
  auto sleep = kFirstSleep;
  for (;;) {
    bool fresh = true;
    for (std::size_t k = 0; k < deg; ++k) fresh = fresh && (silent(k) || latest_iter_[r][k] >= need);
    if (fresh) break;
    if (Clock::now() > deadline) {
      for (std::size_t k = 0; k < deg; ++k)
        if (!silent(k) && latest_iter_[r][k] < need) {
          gone_[k] = 1;
          std::fprintf(stderr,
                       "warning: rank %d: no %s message newer than iteration %d from neighbour %d for %g s "
                       "(iteration %d; newest from it: tracking %d, parameters %d; sent to it: tracking %d, "
                       "parameters %d); it is dropped from the mix, its weight goes to rank %d\n",
                       rank_, round_name(round), need, nbrs_[k], options_.timeout_seconds, t, latest_iter_[0][k],
                       latest_iter_[1][k], sent_iter_[0][k], sent_iter_[1][k], rank_);
          std::fflush(stderr);
        }
      break;
    }
    waiting_ = true;
    pause_between_polls(Clock::now() - start, sleep);
    drain();
    if (r == 0) offer();
    send_ready();
  }
  waiting_ = false;

  if (r == 0) {
    // m = keep m + every mass that has arrived since the last mix (a dropped neighbour's too), the
    // same for the weight; the learner gets x = m / w.
    double w = keep_ * weight_;
    for (std::size_t k = 0; k < deg; ++k) {
      w += arrived_w_[k];
      arrived_w_[k] = 0.0;
    }
    for (std::size_t e = 0; e < len; ++e) {
      double a = keep_ * mass_[e];
      for (std::size_t k = 0; k < deg; ++k) {
        a += arrived_mass_[k][e];
        arrived_mass_[k][e] = 0.0;
      }
      out[e] = static_cast<float>(a / w);
    }
    weight_ = w;
    std::copy(out, out + len, last_x_.begin());
  } else {
    view_.clear();
    std::size_t next = 0;
    for (int j : sources_) {
      if (j == rank_) {
        view_.push_back(msg);
        continue;
      }
      const std::size_t k = next++;
      // A value is mixed once, in the first round after it arrives; until a newer one comes the
      // weight goes to this rank (mixing the same old value again would pull theta back every round).
      if (gone_[k] || latest_iter_[1][k] <= mixed_iter_[k]) {
        view_.push_back(msg);
        continue;
      }
      mixed_iter_[k] = latest_iter_[1][k];
      view_.push_back(latest_params_[k].data() + kHead);
    }
    weighted_sum(weights_, view_, out, len);
  }
}

void AsyncMpiCommunicator::finish() {
  if (finished_) return;
  if (link_len_ == 0) {
    finished_ = true;
    return;
  }
  // One final message per round to every neighbour still listening: the tracking mass still owed
  // to it and the newest parameters, flagged final and never lost, sent at once (no delay).
  const std::size_t deg = nbrs_.size(), len = link_len_;
  const int count = count_of(len);
  std::vector<char> owed[2], posted[2];
  for (int r = 0; r < 2; ++r) {
    owed[r].assign(deg, 0);
    posted[r].assign(deg, 0);
    for (std::size_t k = 0; k < deg; ++k) owed[r][k] = silent(k) ? 0 : 1;
  }
  auto deadline = Clock::now() +
                  std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.timeout_seconds));
  int end_waits = 0;
  for (;;) {
    drain();
    bool all = true;
    for (int r = 0; r < 2; ++r)
      for (std::size_t k = 0; k < deg; ++k) {
        if (!owed[r][k]) continue;
        const bool link_free = idle(r, k);
        if (posted[r][k]) {
          all = all && link_free;
          continue;
        }
        all = false;
        if (!link_free) continue;
        float* m = send_buf_[r][k].data();
        if (r == 0) {
          m[0] = static_cast<float>(iteration_ - 1);
          double* p = pending_[k].data();
          for (std::size_t e = 0; e < len; ++e) {
            m[e + kHead] = has_pending_[k] ? static_cast<float>(p[e]) : 0.0f;
            p[e] = 0.0;
          }
          m[2] = has_pending_[k] ? static_cast<float>(pending_w_[k]) : 0.0f;
          pending_w_[k] = 0.0;
          has_pending_[k] = 0;
        } else {
          std::copy(own_params_.begin(), own_params_.end(), send_buf_[1][k].begin());
          m[2] = 0.0f;
        }
        m[1] = kFinal;
        MPI_Isend(m, count, MPI_FLOAT, nbrs_[k], r, neighbours_, &send_req_[r][k]);
        audit(nbrs_[k], r == 0 ? "tracking_final" : "parameters_final", len);
        posted[r][k] = 1;
      }
    if (all) break;
    if (Clock::now() > deadline && ++end_waits < kEndPatience) {  // only neighbours not dropped are owed
      std::fprintf(stderr,
                   "warning: rank %d: the final messages to its neighbours have not left for %g s; still "
                   "waiting\n",
                   rank_, options_.timeout_seconds * end_waits);
      std::fflush(stderr);
      deadline += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.timeout_seconds));
    }
    if (Clock::now() > deadline) {
      std::fprintf(stderr, "warning: rank %d: the final messages to its neighbours did not leave within %g s\n", rank_,
                   options_.timeout_seconds * end_waits);
      note_lost_rank();
      std::fflush(stderr);
      break;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  finished_ = true;
}

void AsyncMpiCommunicator::gather_to_root(const float* mine, std::size_t len, float* all) {
  finish();
  if (len > static_cast<std::size_t>(INT32_MAX)) throw std::invalid_argument("mpi gather: message too long");
  const int count = static_cast<int>(len);
  auto deadline = Clock::now() +
                  std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.timeout_seconds));
  int final_waits = 0;
  std::vector<MPI_Request> requests(rank_ == 0 ? static_cast<std::size_t>(size_) : 1, MPI_REQUEST_NULL);
  if (rank_ == 0) {
    std::copy(mine, mine + len, all);
    for (int j = 1; j < size_; ++j)
      MPI_Irecv(all + static_cast<std::size_t>(j) * len, count, MPI_FLOAT, j, kPolicyTag, world_, &requests[j]);
  } else {
    MPI_Isend(mine, count, MPI_FLOAT, 0, kPolicyTag, world_, &requests[0]);
    audit(0, "final_policy", len);
  }
  for (;;) {
    if (link_len_ > 0) drain();  // neighbours still running can complete their sends to this rank
    int done = 0;
    MPI_Testall(static_cast<int>(requests.size()), requests.data(), &done, MPI_STATUSES_IGNORE);
    if (done) break;
    if (Clock::now() > deadline) {
      if (rank_ != 0) {
        // A slow rank 0 is no reason to abort the job: this rank's
        // metrics are written; wait on (a dead rank 0 ends the job through mpirun),
        // giving up only after kEndPatience timeouts.
        if (++final_waits < kEndPatience) {
          std::fprintf(stderr, "warning: rank %d: rank 0 has not taken the final policy for %g s; still waiting\n",
                       rank_, options_.timeout_seconds * final_waits);
          std::fflush(stderr);
          deadline +=
              std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.timeout_seconds));
          continue;
        }
        char message[128];
        std::snprintf(message, sizeof message, "rank 0 did not take the final policy within %g s",
                      options_.timeout_seconds * final_waits);
        abort_with(message);
      }
      for (int j = 1; j < size_; ++j) {
        if (requests[j] == MPI_REQUEST_NULL) continue;
        note_lost_rank();
        std::fprintf(stderr,
                     "warning: rank 0: no final policy from rank %d within %g s; policy.bin holds rank 0's copy "
                     "in its place\n",
                     j, options_.timeout_seconds);
        MPI_Cancel(&requests[j]);
        MPI_Wait(&requests[j], MPI_STATUS_IGNORE);
        std::copy(mine, mine + len, all + static_cast<std::size_t>(j) * len);
      }
      std::fflush(stderr);
      break;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  if (audit_ != nullptr) std::fflush(audit_);
}

int AsyncMpiCommunicator::neighbours_dropped() const {
  return static_cast<int>(std::count(gone_.begin(), gone_.end(), 1));
}

int AsyncMpiCommunicator::neighbours_finished() const {
  int n = 0;
  for (std::size_t k = 0; k < gone_.size(); ++k) n += (final_[0][k] || final_[1][k]) ? 1 : 0;
  return n;
}

AsyncMpiCommunicator::~AsyncMpiCommunicator() {
  if (link_len_ == 0) return;
  finish();
  // Keep taking messages in until every rank's sends have completed (each rank joins a
  // non-blocking barrier once its own have), then cancel the receives. A rank that is gone never
  // joins: the barrier is given up after timeout_seconds.
  auto deadline = Clock::now() +
                  std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.timeout_seconds));
  MPI_Request barrier = MPI_REQUEST_NULL;
  bool joined = false;
  int end_waits = 0;
  for (;;) {
    drain();
    bool sent = true;
    for (int r = 0; r < 2; ++r)
      for (std::size_t k = 0; k < nbrs_.size(); ++k) sent = sent && (idle(r, k) || gone_[k]);
    if (sent && !joined) {
      MPI_Ibarrier(world_, &barrier);
      joined = true;
    }
    if (joined) {
      int done = 0;
      MPI_Test(&barrier, &done, MPI_STATUS_IGNORE);
      if (done) break;
    }
    // With no neighbour dropped every rank is presumably alive, only slow: wait on.
    if (Clock::now() > deadline && neighbours_dropped() == 0 && ++end_waits < kEndPatience)
      deadline += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.timeout_seconds));
    if (Clock::now() > deadline) {
      std::fprintf(stderr, "warning: rank %d: async messages still in flight after %g s at the end\n", rank_,
                   options_.timeout_seconds * (end_waits + 1));
      note_lost_rank();
      break;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  // When a rank never reached the end (the barrier timed out), requests towards a dropped
  // neighbour are left alone: one matched to a message a dead rank never finished cannot be
  // cancelled, and waiting for it hung (measured). A dropped neighbour that did reach the end is
  // alive, and its requests are completed as every other's.
  for (int r = 0; r < 2; ++r)
    for (std::size_t k = 0; k < nbrs_.size(); ++k) {
      if (lost_a_rank() && gone_[k]) continue;
      if (recv_req_[r][k] != MPI_REQUEST_NULL) {
        MPI_Cancel(&recv_req_[r][k]);
        MPI_Wait(&recv_req_[r][k], MPI_STATUS_IGNORE);
      }
      if (send_req_[r][k] != MPI_REQUEST_NULL) MPI_Request_free(&send_req_[r][k]);
    }
}

}  // namespace depaint::comm
