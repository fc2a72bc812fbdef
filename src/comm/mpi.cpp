#include "comm/mpi.hpp"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <thread>

#include "comm/mpi_async.hpp"
#include "comm/mpi_sync.hpp"

namespace depaint::comm {

namespace {

bool g_lost_a_rank = false;

}  // namespace

std::unique_ptr<MpiCommunicator> make_mpi_communicator(const graph::Graph& graph, const Eigen::MatrixXd& weights,
                                                       MPI_Comm world, MpiOptions options) {
  if (options.async) return std::make_unique<AsyncMpiCommunicator>(graph, weights, world, std::move(options));
  return std::make_unique<SyncMpiCommunicator>(graph, weights, world, std::move(options));
}

MpiCommunicator::MpiCommunicator(const graph::Graph& graph, const Eigen::MatrixXd& weights, MPI_Comm world,
                                 MpiOptions options)
    : options_(std::move(options)), link_(options_.link) {
  MPI_Comm_rank(world, &rank_);
  MPI_Comm_size(world, &size_);
  if (size_ != graph.num_nodes)
    throw std::invalid_argument("mpi: the job has " + std::to_string(size_) + " ranks but the graph has " +
                                std::to_string(graph.num_nodes) + " agents");
  if (weights.rows() != size_ || weights.cols() != size_)
    throw std::invalid_argument("mpi: mixing matrix size differs from the graph's");
  if (!(options_.timeout_seconds > 0)) throw std::invalid_argument("mpi: timeout must be positive");
  if (!(options_.spin_seconds >= 0)) throw std::invalid_argument("mpi: spin time must not be negative");
  spin_ = std::chrono::duration<double>(options_.spin_seconds);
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
  wait_done_.resize(2 * nbrs_.size() + 1);

  MPI_Comm_dup(world, &world_);
  // The graph communicator is what the library knows of who talks to whom; no
  // reordering, so rank i stays agent i.
  const int deg = static_cast<int>(nbrs_.size());
  MPI_Dist_graph_create_adjacent(world, deg, nbrs_.data(), MPI_UNWEIGHTED, deg, nbrs_.data(), MPI_UNWEIGHTED,
                                 MPI_INFO_NULL, 0, &neighbours_);
  if (!options_.audit_path.empty()) {
    audit_ = std::fopen(options_.audit_path.c_str(), "w");
    if (audit_ == nullptr) throw std::runtime_error("mpi: cannot write audit file " + options_.audit_path);
    std::fprintf(audit_, "# rank %d: destination kind length (one line per message sent)\n", rank_);
  }
}

MpiCommunicator::~MpiCommunicator() {  // after the mode's destructor has completed its requests
  if (audit_ != nullptr) std::fclose(audit_);
  if (lost_a_rank()) return;  // freeing communicators with requests towards a lost rank could hang
  if (neighbours_ != MPI_COMM_NULL) MPI_Comm_free(&neighbours_);
  if (world_ != MPI_COMM_NULL) MPI_Comm_free(&world_);
}

bool MpiCommunicator::lost_a_rank() { return g_lost_a_rank; }
void MpiCommunicator::note_lost_rank() { g_lost_a_rank = true; }

int MpiCommunicator::int_count(std::size_t len, const char* what) {
  if (len > static_cast<std::size_t>(INT32_MAX))
    throw std::invalid_argument(std::string("mpi ") + what + ": message of " + std::to_string(len) +
                                " values exceeds MPI's int count");
  return static_cast<int>(len);
}

void MpiCommunicator::abort_with(const std::string& message) {
  std::fprintf(stderr, "error: rank %d: %s\n", rank_, message.c_str());
  std::fflush(stderr);
  if (audit_ != nullptr) std::fflush(audit_);
  if (options_.before_abort) options_.before_abort(message);
  MPI_Abort(world_, 1);
}

void MpiCommunicator::audit(int dest, const char* kind, std::size_t len) {
  if (audit_ != nullptr) std::fprintf(audit_, "%d %s %zu\n", dest, kind, len);
}

void MpiCommunicator::pause_between_polls(Clock::duration waited, std::chrono::microseconds& sleep) const {
  if (waited < spin_) {
    std::this_thread::yield();  // sched_yield: back at once unless another process wants this core
    return;
  }
  std::this_thread::sleep_for(sleep);
  sleep = std::min(sleep * 2, kLongestSleep);
}

void MpiCommunicator::wait_all(std::vector<MPI_Request>& requests, const std::vector<int>& peer_of, const char* what,
                               const char* what2) {
  const auto start = Clock::now();
  const auto deadline = start + std::chrono::duration<double>(options_.timeout_seconds);  // double: no overflow
  if (wait_done_.size() < requests.size()) wait_done_.resize(requests.size());  // only the first call of a size
  int* done = wait_done_.data();
  auto sleep = kFirstSleep;
  for (;;) {
    int count = 0;
    // Each test drives Open MPI's progress engine: a transfer advances only inside MPI calls.
    MPI_Testsome(static_cast<int>(requests.size()), requests.data(), &count, done, MPI_STATUSES_IGNORE);
    if (count == MPI_UNDEFINED) return;  // every request has completed
    const auto now = Clock::now();
    if (now > deadline) {
      // Completed requests are MPI_REQUEST_NULL now; the first one left names the peer.
      int peer = -1;
      for (std::size_t k = 0; k < requests.size(); ++k)
        if (requests[k] != MPI_REQUEST_NULL && peer_of[k] >= 0) {
          peer = peer_of[k];
          break;
        }
      char message[256];
      if (peer >= 0)
        std::snprintf(message, sizeof message, "no message from neighbour %d for %g s (%s%s, iteration %d)", peer,
                      options_.timeout_seconds, what, what2, iteration_);
      else
        std::snprintf(message, sizeof message, "%s%s did not complete within %g s (iteration %d)", what, what2,
                      options_.timeout_seconds, iteration_);
      abort_with(message);
    }
    if (count == 0) pause_between_polls(now - start, sleep);
  }
}

void MpiCommunicator::mix(Round round, std::span<const float* const> msgs, std::span<float* const> outs,
                          std::size_t len) {
  if (msgs.size() != 1 || outs.size() != 1)
    throw std::invalid_argument("mpi mix: one local agent per rank, got " + std::to_string(msgs.size()) +
                                " message buffers");
  if (len > 0 && (msgs[0] == nullptr || outs[0] == nullptr)) throw std::invalid_argument("mpi mix: null buffer");
  const bool tracking = round == Round::kTracking;
  if (tracking != in_tracking_)
    throw std::logic_error(std::string("mpi mix: expected the ") + (in_tracking_ ? "tracking" : "parameters") +
                           " round, got " + round_name(round));
  mix_round(round, msgs[0], outs[0], len);
  in_tracking_ = !tracking;
  if (!tracking) {
    ++iteration_;
    if (audit_ != nullptr) std::fflush(audit_);  // one flush per iteration: the audit survives a crash
  }
}

bool MpiCommunicator::first_link_length(std::size_t len) {
  if (link_len_ == len) return false;
  if (link_len_ != 0)
    throw std::invalid_argument("mpi mix: message length changed from " + std::to_string(link_len_) + " to " +
                                std::to_string(len));
  link_len_ = len;
  return true;
}

void MpiCommunicator::gather_for_logging(std::span<const double* const> local, std::size_t len, double* all) {
  if (local.size() != 1) throw std::invalid_argument("mpi gather: one local agent per rank");
  if (len == 0) return;
  if (all == nullptr || local[0] == nullptr) throw std::invalid_argument("mpi gather: null buffer");
  // Defined contents everywhere: zeros, this rank's own entry, and on rank 0 (when gathering) everyone's.
  std::fill(all, all + len * static_cast<std::size_t>(size_), 0.0);
  std::copy(local[0], local[0] + len, all + len * static_cast<std::size_t>(rank_));
  if (options_.private_metrics) return;
  const int count = int_count(len, "gather");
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

}  // namespace depaint::comm
