#include "comm/mpi.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <stdexcept>
#include <thread>

namespace depaint::comm {

namespace {

int as_int(std::size_t len, const char* what) {
  if (len > static_cast<std::size_t>(INT32_MAX))
    throw std::invalid_argument(std::string("mpi ") + what + ": message of " + std::to_string(len) +
                                " values exceeds MPI's int count");
  return static_cast<int>(len);
}

// Tags carry (iteration mod 2^14, round): a message from another iteration can
// never be matched by mistake (it would show up as a timeout instead).
int tag_of(int iteration, Round round) {
  return (iteration % 16384) * 2 + (round == Round::kTracking ? 0 : 1);
}

}  // namespace

MpiCommunicator::MpiCommunicator(const graph::Graph& graph, const Eigen::MatrixXd& weights,
                                 MPI_Comm world, MpiOptions options)
    : options_(std::move(options)), link_(options_.link) {
  MPI_Comm_rank(world, &rank_);
  MPI_Comm_size(world, &size_);
  if (size_ != graph.num_nodes)
    throw std::invalid_argument("mpi: the job has " + std::to_string(size_) + " ranks but the graph has " +
                                std::to_string(graph.num_nodes) + " agents");
  if (weights.rows() != size_ || weights.cols() != size_)
    throw std::invalid_argument("mpi: mixing matrix size differs from the graph's");
  if (!(options_.timeout_seconds > 0)) throw std::invalid_argument("mpi: timeout must be positive");
  local_ = {rank_};
  nbrs_ = graph.neighbours[rank_];
  std::sort(nbrs_.begin(), nbrs_.end());
  for (int j = 0; j < size_; ++j)
    if (j != rank_ && weights(rank_, j) != 0.0 && !graph.has_edge(rank_, j))
      throw std::invalid_argument("mpi: mixing matrix has weight outside the graph's edges at W(" +
                                  std::to_string(rank_) + "," + std::to_string(j) + ")");
  sources_ = nbrs_;
  sources_.insert(std::lower_bound(sources_.begin(), sources_.end(), rank_), rank_);
  for (int j : sources_) weights_.push_back(weights(rank_, j));
  for (int j : nbrs_) column_weights_.push_back(weights(j, rank_));  // W_ji: j's weight on this rank
  inbox_.resize(nbrs_.size());

  MPI_Comm_dup(world, &world_);
  // The graph communicator is what the library knows of who talks to whom; no
  // reordering, so rank i stays agent i.
  const int deg = static_cast<int>(nbrs_.size());
  MPI_Dist_graph_create_adjacent(world, deg, nbrs_.data(), MPI_UNWEIGHTED, deg, nbrs_.data(),
                                 MPI_UNWEIGHTED, MPI_INFO_NULL, 0, &neighbours_);
  if (options_.async) {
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
  if (!options_.audit_path.empty()) {
    audit_ = std::fopen(options_.audit_path.c_str(), "w");
    if (audit_ == nullptr) throw std::runtime_error("mpi: cannot write audit file " + options_.audit_path);
    std::fprintf(audit_, "# rank %d: destination kind length (one line per message sent)\n", rank_);
  }
}

MpiCommunicator::~MpiCommunicator() {
  async_close();
  if (audit_ != nullptr) std::fclose(audit_);
  if (neighbours_ != MPI_COMM_NULL) MPI_Comm_free(&neighbours_);
  if (world_ != MPI_COMM_NULL) MPI_Comm_free(&world_);
}

void MpiCommunicator::audit(int dest, const char* kind, std::size_t len) {
  if (audit_ != nullptr) std::fprintf(audit_, "%d %s %zu\n", dest, kind, len);
}

void MpiCommunicator::wait_all(std::vector<MPI_Request>& requests, const std::vector<int>& peer_of,
                               const std::string& what) {
  using clock = std::chrono::steady_clock;
  const auto deadline = clock::now() + std::chrono::duration<double>(options_.timeout_seconds);
  std::vector<int> done(requests.size());
  auto pause = std::chrono::microseconds(20);
  for (int polls = 0;; ++polls) {
    int count = 0;
    MPI_Testsome(static_cast<int>(requests.size()), requests.data(), &count, done.data(), MPI_STATUSES_IGNORE);
    if (count == MPI_UNDEFINED) return;  // every request has completed
    if (clock::now() > deadline) {
      // Completed requests are MPI_REQUEST_NULL now; the first one left names the peer.
      int peer = -1;
      for (std::size_t k = 0; k < requests.size(); ++k)
        if (requests[k] != MPI_REQUEST_NULL && peer_of[k] >= 0) {
          peer = peer_of[k];
          break;
        }
      if (peer >= 0)
        std::fprintf(stderr, "error: rank %d: no message from neighbour %d for %g s (%s, iteration %d)\n", rank_,
                     peer, options_.timeout_seconds, what.c_str(), iteration_);
      else
        std::fprintf(stderr, "error: rank %d: %s did not complete within %g s (iteration %d)\n", rank_,
                     what.c_str(), options_.timeout_seconds, iteration_);
      std::fflush(stderr);
      if (audit_ != nullptr) std::fflush(audit_);
      MPI_Abort(world_, 1);
    }
    // Spin briefly for low latency, then sleep so that waiting ranks leave the
    // cores to the ones still computing (ranks often outnumber cores).
    if (count == 0 && polls > 50) {
      std::this_thread::sleep_for(pause);
      pause = std::min(pause * 2, std::chrono::microseconds(1000));
    }
  }
}

void MpiCommunicator::mix(Round round, std::span<const float* const> msgs, std::span<float* const> outs,
                          std::size_t len) {
  if (msgs.size() != 1 || outs.size() != 1)
    throw std::invalid_argument("mpi mix: one local agent per rank, got " + std::to_string(msgs.size()) +
                                " message buffers");
  if (len > 0 && (msgs[0] == nullptr || outs[0] == nullptr))
    throw std::invalid_argument("mpi mix: null buffer");
  const bool tracking = round == Round::kTracking;
  if (tracking != in_tracking_)
    throw std::logic_error(std::string("mpi mix: expected the ") + (in_tracking_ ? "tracking" : "parameters") +
                           " round, got " + round_name(round));
  if (options_.async || link_.active()) {
    prepare_link_buffers(len);
    if (options_.async)
      async_mix(round, msgs[0], outs[0], len);
    else
      lossy_sync_mix(round, msgs[0], outs[0], len);
    in_tracking_ = !tracking;
    if (!tracking) {
      ++iteration_;
      if (audit_ != nullptr) std::fflush(audit_);
    }
    return;
  }
  const int count = as_int(len, "mix");
  const int tag = tag_of(iteration_, round);
  const std::size_t deg = nbrs_.size();
  std::vector<MPI_Request> requests(2 * deg, MPI_REQUEST_NULL);
  std::vector<int> peer_of(2 * deg, -1);
  for (std::size_t k = 0; k < deg; ++k) {
    inbox_[k].resize(len);
    MPI_Irecv(inbox_[k].data(), count, MPI_FLOAT, nbrs_[k], tag, neighbours_, &requests[k]);
    peer_of[k] = nbrs_[k];
  }
  for (std::size_t k = 0; k < deg; ++k) {
    // The same vector goes to every neighbour, and nowhere else.
    MPI_Isend(msgs[0], count, MPI_FLOAT, nbrs_[k], tag, neighbours_, &requests[deg + k]);
    audit(nbrs_[k], round_name(round), len);
  }
  wait_all(requests, peer_of, std::string("round ") + round_name(round));
  floats_sent_ += len * deg;

  std::vector<const float*> view;
  view.reserve(sources_.size());
  std::size_t next = 0;
  for (int j : sources_) view.push_back(j == rank_ ? msgs[0] : inbox_[next++].data());
  weighted_sum(weights_, view, outs[0], len);

  in_tracking_ = !tracking;
  if (!tracking) {
    ++iteration_;
    if (audit_ != nullptr) std::fflush(audit_);  // one flush per iteration: the audit survives a crash
  }
}

void MpiCommunicator::gather_for_logging(std::span<const double* const> local, std::size_t len, double* all) {
  if (local.size() != 1) throw std::invalid_argument("mpi gather: one local agent per rank");
  if (len == 0) return;
  if (all == nullptr || local[0] == nullptr) throw std::invalid_argument("mpi gather: null buffer");
  // Defined contents everywhere: zeros, this rank's own entry, and on rank 0 (when gathering) everyone's.
  std::fill(all, all + len * static_cast<std::size_t>(size_), 0.0);
  std::copy(local[0], local[0] + len, all + len * static_cast<std::size_t>(rank_));
  if (options_.private_metrics) return;
  const int count = as_int(len, "gather");
  std::vector<double> received;
  if (rank_ == 0) received.resize(len * static_cast<std::size_t>(size_));
  std::vector<MPI_Request> request(1, MPI_REQUEST_NULL);
  MPI_Igather(local[0], count, MPI_DOUBLE, rank_ == 0 ? received.data() : nullptr, count, MPI_DOUBLE, 0, world_,
              &request[0]);
  if (rank_ != 0) {
    audit(0, "logging", len);
    logging_doubles_sent_ += len;
  }
  wait_all(request, {-1}, "logging gather to rank 0");
  if (rank_ == 0) std::copy(received.begin(), received.end(), all);
}

void MpiCommunicator::gather_to_root(const float* mine, std::size_t len, float* all) {
  const int count = as_int(len, "gather");
  std::vector<MPI_Request> request(1, MPI_REQUEST_NULL);
  MPI_Igather(mine, count, MPI_FLOAT, rank_ == 0 ? all : nullptr, count, MPI_FLOAT, 0, world_, &request[0]);
  if (rank_ != 0) audit(0, "final_policy", len);
  wait_all(request, {-1}, "final policy gather to rank 0");
  if (audit_ != nullptr) std::fflush(audit_);
}

// One all-reduce of one int over every rank (the agreements), audited as `kind`.
int MpiCommunicator::agree(int value, MPI_Op op, const char* kind, const char* what) {
  int result = value;
  std::vector<MPI_Request> request(1, MPI_REQUEST_NULL);
  MPI_Iallreduce(&value, &result, 1, MPI_INT, op, world_, &request[0]);
  audit(-1, kind, 1);
  wait_all(request, {-1}, what);
  return result;
}

int MpiCommunicator::min_over_ranks(int value) { return agree(value, MPI_MIN, "resume_agreement", "resume agreement"); }

int MpiCommunicator::min_over_processes(int value) {
  // Async: no per-iteration agreement (it would make every rank wait for the
  // slowest); a rank that fails stops alone and its neighbours drop it after
  // the timeout (docs/mpi.md).
  if (options_.async) return value;
  return agree(value, MPI_MIN, "failure_agreement", "non-finite update agreement");
}

bool MpiCommunicator::any_rank(bool stop) {
  // Async: no per-iteration agreement either; mpirun forwards a signal to
  // every rank, and each stops on its own.
  if (options_.async) return stop;
  return agree(stop ? 1 : 0, MPI_MAX, "stop_agreement", "stop agreement") != 0;
}

// --- Link model (synchronous) and asynchronous mode. ---

void MpiCommunicator::prepare_link_buffers(std::size_t len) {
  if (link_len_ == len) return;
  if (link_len_ != 0)
    throw std::invalid_argument("mpi mix: message length changed from " + std::to_string(link_len_) + " to " +
                                std::to_string(len));
  link_len_ = len;
  const int count = as_int(len + 1, "mix");
  const std::size_t slots = static_cast<std::size_t>(link_.options().delay) + 1, deg = nbrs_.size();
  sums_.assign(slots, std::vector<double>(len, 0.0));
  inbox_sum_.assign(deg, std::vector<double>(len));
  last_sum_.assign(deg, std::vector<double>(len, 0.0));
  for (auto& box : inbox_) box.resize(len);
  for (int r = 0; r < 2; ++r) {
    if (!options_.async) {
      own_[r].assign(slots, std::vector<float>(len));
      sends_[r].assign(slots, std::vector<MPI_Request>(deg, MPI_REQUEST_NULL));
      continue;
    }
    own_async_[r].assign(slots, std::vector<double>(len + 1));
    recv_buf_[r].assign(deg, std::vector<double>(len + 1));
    latest_[r].assign(deg, std::vector<double>(len + 1));
    send_buf_[r].assign(deg, std::vector<double>(len + 1));
    recv_req_[r].assign(deg, MPI_REQUEST_NULL);
    send_req_[r].assign(deg, MPI_REQUEST_NULL);
    latest_iter_[r].assign(deg, -1);
    for (std::size_t k = 0; k < deg; ++k)
      MPI_Irecv(recv_buf_[r][k].data(), count, MPI_DOUBLE, nbrs_[k], r, neighbours_, &recv_req_[r][k]);
  }
  if (options_.async) {
    latest_f_.assign(deg, std::vector<float>(len));
    gone_.assign(deg, 0);
    mixed_iter_.assign(deg, -1);
    link_sum_.assign(deg, std::vector<double>(len, 0.0));
    queued_release_.assign(deg, -1);
    running_sum_.assign(len, 0.0);
  }
}

void MpiCommunicator::lossy_sync_mix(Round round, const float* msg, float* out, std::size_t len) {
  const int r = round == Round::kTracking ? 0 : 1;
  const bool running = r == 0 && !link_.options().naive_tracking;
  const int t = iteration_;
  const std::size_t slots = sums_.size(), slot = static_cast<std::size_t>(t) % slots, deg = nbrs_.size();
  const int count = as_int(len, "mix");
  const std::vector<int> peers(nbrs_.begin(), nbrs_.end());
  // The sends that last used this slot were taken in one iteration ago at the latest.
  wait_all(sends_[r][slot], peers, std::string("sends of round ") + round_name(round));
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
  std::vector<MPI_Request> recvs(deg, MPI_REQUEST_NULL);
  std::vector<int> arrived(deg, -1);
  for (std::size_t k = 0; k < deg; ++k) {
    arrived[k] = link_.arriving(t, round, nbrs_[k], rank_);
    if (arrived[k] < 0) continue;  // lost or too early: the sender knows and does not send it
    const int tag = tag_of(arrived[k], round);
    if (running)
      MPI_Irecv(inbox_sum_[k].data(), count, MPI_DOUBLE, nbrs_[k], tag, neighbours_, &recvs[k]);
    else
      MPI_Irecv(inbox_[k].data(), count, MPI_FLOAT, nbrs_[k], tag, neighbours_, &recvs[k]);
  }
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
  wait_all(recvs, peers, std::string("round ") + round_name(round));
  if (straggling) {
    std::copy(msg, msg + len, out);
    return;
  }
  if (running) {
    std::vector<SumTerm> terms;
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
    std::vector<const float*> view;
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

void MpiCommunicator::async_drain(int r) {
  const int count = as_int(link_len_ + 1, "mix");
  for (std::size_t k = 0; k < nbrs_.size(); ++k) {
    for (;;) {
      int flag = 0;
      MPI_Test(&recv_req_[r][k], &flag, MPI_STATUS_IGNORE);
      if (!flag) break;
      const int it = static_cast<int>(recv_buf_[r][k][0]);
      if (it > latest_iter_[r][k]) {  // MPI keeps one sender's messages in order; this is a guard
        recv_buf_[r][k].swap(latest_[r][k]);
        latest_iter_[r][k] = it;
      }
      MPI_Irecv(recv_buf_[r][k].data(), count, MPI_DOUBLE, nbrs_[k], r, neighbours_, &recv_req_[r][k]);
    }
  }
}

void MpiCommunicator::async_mix(Round round, const float* msg, float* out, std::size_t len) {
  const int r = round == Round::kTracking ? 0 : 1;
  const int t = iteration_, delay = link_.options().delay;
  const std::size_t slots = sums_.size(), deg = nbrs_.size();
  const bool straggling = link_.straggles(t, rank_);
  async_drain(r);
  double keep = 0;  // tracking: the share of this rank's own message that stays here
  if (r == 0) {
    // Per-link running sums, weighted at the sender: S_k += W_kj z for each link k that is free
    // now (its previous message has left); for a busy or dropped link the share W_kj z stays
    // here instead of waiting in flight, so x keeps its size on a slow link. Messages lost or late
    // on the way (link model) are made up by the next, which carries the whole S_k.
    for (std::size_t s = 0; s < sources_.size(); ++s)
      if (sources_[s] == rank_) keep = weights_[s];
    for (std::size_t k = 0; k < deg; ++k) {
      // A link is free when no message waits for its delay on it and the last one has left.
      int idle = 1;
      if (send_req_[0][k] != MPI_REQUEST_NULL) MPI_Test(&send_req_[0][k], &idle, MPI_STATUS_IGNORE);
      const bool free = idle && queued_release_[k] < 0;
      if (straggling) continue;
      if (!free || gone_[k]) {
        keep += column_weights_[k];
        continue;
      }
      std::vector<double>& sum = link_sum_[k];
      for (std::size_t e = 0; e < len; ++e) sum[e] += column_weights_[k] * static_cast<double>(msg[e]);
      std::vector<double>& snap = send_buf_[0][k];
      snap[0] = static_cast<double>(t);
      std::copy(sum.begin(), sum.end(), snap.begin() + 1);
      queued_release_[k] = t + delay;  // sent `delay` iterations from now
    }
    for (std::size_t k = 0; k < deg; ++k) {
      if (queued_release_[k] < 0 || queued_release_[k] > t || straggling) continue;
      const int sent = static_cast<int>(send_buf_[0][k][0]);
      queued_release_[k] = -1;
      if (gone_[k] || link_.lost(sent, round, rank_, nbrs_[k])) continue;  // the next message makes it up
      MPI_Isend(send_buf_[0][k].data(), as_int(len + 1, "mix"), MPI_DOUBLE, nbrs_[k], 0, neighbours_,
                &send_req_[0][k]);
      audit(nbrs_[k], round_name(round), len);
      floats_sent_ += len;
    }
  } else {
    // This iteration's parameters message, behind its iteration number.
    std::vector<double>& mine = own_async_[r][static_cast<std::size_t>(t) % slots];
    mine[0] = static_cast<double>(t);
    for (std::size_t k = 0; k < len; ++k) mine[k + 1] = static_cast<double>(msg[k]);
  }
  // Send the parameters of iteration t - delay, unless lost (injected at the sender) or the link is still busy.
  if (r == 1 && !straggling && t >= delay) {
    const int sent = t - delay;
    const std::vector<double>& payload = own_async_[r][static_cast<std::size_t>(sent) % slots];
    for (std::size_t k = 0; k < deg; ++k) {
      if (gone_[k] || link_.lost(sent, round, rank_, nbrs_[k])) continue;
      int idle = 1;
      if (send_req_[r][k] != MPI_REQUEST_NULL) MPI_Test(&send_req_[r][k], &idle, MPI_STATUS_IGNORE);
      if (!idle) continue;  // the previous message is still on its way: this one is skipped
      std::copy(payload.begin(), payload.end(), send_buf_[r][k].begin());
      MPI_Isend(send_buf_[r][k].data(), as_int(len + 1, "mix"), MPI_DOUBLE, nbrs_[k], r, neighbours_,
                &send_req_[r][k]);
      audit(nbrs_[k], round_name(round), len);
      floats_sent_ += len;
    }
  }
  if (straggling) {
    std::copy(msg, msg + len, out);
    return;
  }
  // Bounded staleness: wait only for a neighbour whose newest value is too old; drop it after the timeout.
  const int need = t - options_.max_staleness;
  using clock = std::chrono::steady_clock;
  const auto deadline = clock::now() + std::chrono::duration<double>(options_.timeout_seconds);
  auto pause = std::chrono::microseconds(20);
  for (int polls = 0;; ++polls) {
    bool fresh = true;
    for (std::size_t k = 0; k < deg; ++k) fresh = fresh && (gone_[k] || latest_iter_[r][k] >= need);
    if (fresh) break;
    if (clock::now() > deadline) {
      for (std::size_t k = 0; k < deg; ++k)
        if (!gone_[k] && latest_iter_[r][k] < need) {
          gone_[k] = 1;
          std::fprintf(stderr,
                       "warning: rank %d: no %s message newer than iteration %d from neighbour %d for %g s "
                       "(iteration %d); it is dropped from the mix, its weight goes to rank %d\n",
                       rank_, round_name(round), need, nbrs_[k], options_.timeout_seconds, t, rank_);
          std::fflush(stderr);
        }
      break;
    }
    if (polls > 50) {
      std::this_thread::sleep_for(pause);
      pause = std::min(pause * 2, std::chrono::microseconds(1000));
    }
    async_drain(r);
  }
  if (r == 0) {
    std::vector<SumTerm> terms;
    std::size_t next = 0;
    for (std::size_t s = 0; s < sources_.size(); ++s) {
      SumTerm term;
      term.weight = 1.0;  // the senders weighted their running sums
      if (sources_[s] == rank_) {
        term.own = msg;
        term.weight = keep;
      } else {
        const std::size_t k = next++;
        if (gone_[k] || latest_iter_[0][k] < 0) continue;  // nothing yet: its mass waits in its running sum
        term.sum = latest_[0][k].data() + 1;
        term.last = last_sum_[k].data();
      }
      terms.push_back(term);
    }
    running_sum_mix(terms, out, len);
  } else {
    std::vector<const float*> view;
    std::size_t next = 0;
    for (int j : sources_) {
      if (j == rank_) {
        view.push_back(msg);
        continue;
      }
      const std::size_t k = next++;
      // A value is mixed once, in the first round after it arrives; until a newer one comes the
      // weight goes to this rank (mixing the same old value again would pull theta back every round).
      if (gone_[k] || latest_iter_[1][k] <= mixed_iter_[k]) {
        view.push_back(msg);  // the missing weight goes to this rank
        continue;
      }
      mixed_iter_[k] = latest_iter_[1][k];
      const double* v = latest_[1][k].data() + 1;
      for (std::size_t e = 0; e < len; ++e) latest_f_[k][e] = static_cast<float>(v[e]);  // exact: floats were sent
      view.push_back(latest_f_[k].data());
    }
    weighted_sum(weights_, view, out, len);
  }
}

int MpiCommunicator::neighbours_dropped() const {
  return static_cast<int>(std::count(gone_.begin(), gone_.end(), 1));
}

void MpiCommunicator::async_close() {
  if (link_len_ == 0) return;
  const std::vector<int> peers(nbrs_.begin(), nbrs_.end());
  if (!options_.async) {
    // Take in the late messages still on their way to this rank, then complete every send.
    const int delay = link_.options().delay;
    const int count = as_int(link_len_, "mix");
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
    return;
  }
  // Async: keep taking messages in until every rank's sends have completed
  // (each rank joins a non-blocking barrier once its own have), then cancel the receives.
  using clock = std::chrono::steady_clock;
  const auto deadline = clock::now() + std::chrono::duration<double>(options_.timeout_seconds);
  MPI_Request barrier = MPI_REQUEST_NULL;
  bool joined = false;
  for (;;) {
    async_drain(0);
    async_drain(1);
    bool sent = true;
    for (auto& per_round : send_req_)
      for (std::size_t k = 0; k < per_round.size(); ++k) {
        int done = 1;
        if (per_round[k] != MPI_REQUEST_NULL) MPI_Test(&per_round[k], &done, MPI_STATUS_IGNORE);
        sent = sent && (done || gone_[k]);
      }
    if (sent && !joined) {
      MPI_Ibarrier(world_, &barrier);
      joined = true;
    }
    if (joined) {
      int done = 0;
      MPI_Test(&barrier, &done, MPI_STATUS_IGNORE);
      if (done) break;
    }
    if (clock::now() > deadline) {
      std::fprintf(stderr, "warning: rank %d: async messages still in flight after %g s at the end\n", rank_,
                   options_.timeout_seconds);
      break;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  for (auto& per_round : recv_req_)
    for (auto& req : per_round)
      if (req != MPI_REQUEST_NULL) {
        MPI_Cancel(&req);
        MPI_Wait(&req, MPI_STATUS_IGNORE);
      }
  for (auto& per_round : send_req_)
    for (auto& req : per_round)
      if (req != MPI_REQUEST_NULL) MPI_Request_free(&req);
}

}  // namespace depaint::comm
