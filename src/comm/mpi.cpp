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
  const std::size_t degree = nbrs_.size();
  requests_.assign(2 * degree, MPI_REQUEST_NULL);
  peer_of_.assign(2 * degree, -1);
  for (std::size_t k = 0; k < degree; ++k) peer_of_[k] = nbrs_[k];
  peers_ = nbrs_;
  recvs_.assign(degree, MPI_REQUEST_NULL);
  arrived_.assign(degree, -1);
  terms_.reserve(sources_.size());
  view_.reserve(sources_.size());
  wait_done_.resize(2 * degree + 1);

  MPI_Comm_dup(world, &world_);
  // The graph communicator is what the library knows of who talks to whom; no
  // reordering, so rank i stays agent i.
  const int deg = static_cast<int>(nbrs_.size());
  MPI_Dist_graph_create_adjacent(world, deg, nbrs_.data(), MPI_UNWEIGHTED, deg, nbrs_.data(),
                                 MPI_UNWEIGHTED, MPI_INFO_NULL, 0, &neighbours_);
  if (options_.async) {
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
  if (!options_.audit_path.empty()) {
    audit_ = std::fopen(options_.audit_path.c_str(), "w");
    if (audit_ == nullptr) throw std::runtime_error("mpi: cannot write audit file " + options_.audit_path);
    std::fprintf(audit_, "# rank %d: destination kind length (one line per message sent)\n", rank_);
  }
}

MpiCommunicator::~MpiCommunicator() {
  if (options_.async)
    async_close();
  else
    sync_close();
  if (audit_ != nullptr) std::fclose(audit_);
  if (lost_a_rank()) return;  // freeing communicators with requests towards a lost rank could hang
  if (neighbours_ != MPI_COMM_NULL) MPI_Comm_free(&neighbours_);
  if (world_ != MPI_COMM_NULL) MPI_Comm_free(&world_);
}

void MpiCommunicator::audit(int dest, const char* kind, std::size_t len) {
  if (audit_ != nullptr) std::fprintf(audit_, "%d %s %zu\n", dest, kind, len);
}

void MpiCommunicator::wait_all(std::vector<MPI_Request>& requests, const std::vector<int>& peer_of,
                               const char* what, const char* what2) {
  using clock = std::chrono::steady_clock;
  const auto deadline = clock::now() + std::chrono::duration<double>(options_.timeout_seconds);
  if (wait_done_.size() < requests.size()) wait_done_.resize(requests.size());  // only the first call of a size
  int* done = wait_done_.data();
  auto pause = std::chrono::microseconds(20);
  for (int polls = 0;; ++polls) {
    int count = 0;
    MPI_Testsome(static_cast<int>(requests.size()), requests.data(), &count, done, MPI_STATUSES_IGNORE);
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
        std::fprintf(stderr, "error: rank %d: no message from neighbour %d for %g s (%s%s, iteration %d)\n", rank_,
                     peer, options_.timeout_seconds, what, what2, iteration_);
      else
        std::fprintf(stderr, "error: rank %d: %s%s did not complete within %g s (iteration %d)\n", rank_, what,
                     what2, options_.timeout_seconds, iteration_);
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
    if (link_len_ != len) {  // the first round sizes the per-link buffers; every message then has that length
      if (link_len_ != 0)
        throw std::invalid_argument("mpi mix: message length changed from " + std::to_string(link_len_) + " to " +
                                    std::to_string(len));
      link_len_ = len;
      if (options_.async)
        prepare_async(len);
      else
        prepare_link_buffers(len);
    }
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
  for (std::size_t k = 0; k < deg; ++k) {
    inbox_[k].resize(len);  // allocates at the first round only
    MPI_Irecv(inbox_[k].data(), count, MPI_FLOAT, nbrs_[k], tag, neighbours_, &requests_[k]);
  }
  hold_for_delay();
  for (std::size_t k = 0; k < deg; ++k) {
    // The same vector goes to every neighbour, and nowhere else.
    MPI_Isend(msgs[0], count, MPI_FLOAT, nbrs_[k], tag, neighbours_, &requests_[deg + k]);
    audit(nbrs_[k], round_name(round), len);
  }
  wait_all(requests_, peer_of_, "round ", round_name(round));
  floats_sent_ += len * deg;

  view_.clear();
  std::size_t next = 0;
  for (int j : sources_) view_.push_back(j == rank_ ? msgs[0] : inbox_[next++].data());
  weighted_sum(weights_, view_, outs[0], len);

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
  if (options_.async) {
    async_gather_to_root(mine, len, all);
    return;
  }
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

void MpiCommunicator::hold_for_delay() const {
  if (options_.delay_seconds > 0) std::this_thread::sleep_for(std::chrono::duration<double>(options_.delay_seconds));
}

void MpiCommunicator::prepare_link_buffers(std::size_t len) {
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

void MpiCommunicator::lossy_sync_mix(Round round, const float* msg, float* out, std::size_t len) {
  const int r = round == Round::kTracking ? 0 : 1;
  const bool running = r == 0 && !link_.options().naive_tracking;
  const int t = iteration_;
  const std::size_t slots = sums_.size(), slot = static_cast<std::size_t>(t) % slots, deg = nbrs_.size();
  const int count = as_int(len, "mix");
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

void MpiCommunicator::sync_close() {
  if (link_len_ == 0) return;
  const std::vector<int>& peers = peers_;
  {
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
  }
}

}  // namespace depaint::comm
