// The seam between the algorithm and the network. DePAint needs exactly one
// primitive: every agent i sends a vector to its neighbours and receives the
// W-weighted mix  out_i = sum_{j in N_i + {i}} W_ij * msg_j.  The algorithm
// never knows whether its peers are threads in this process or MPI ranks.
//
// Determinism: every implementation sums in ascending j (self included at its
// index), in double, then rounds to float once. Identical inputs therefore
// give identical bits in every backend.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace depaint::comm {

// Which of the algorithm's two message rounds this is (for audits and logs).
enum class Round {
  kTracking,    // (a) x_j + uhat_j - uhat_j^prev  [, y_j + vhat_j - vhat_j^prev]
  kParameters,  // (b) theta_j + eta1 * x_j^(t+1)  [, lambda_j - eta2 * y_j^(t+1)]
};
const char* round_name(Round round);

// The arithmetic of one agent's mix, shared by every backend so the bits agree:
// out[k] = float( sum_t weights[t] * double(vectors[t][k]) ), summed in the
// order given (callers pass ascending agent index, self at its own index),
// starting from +0.0 in double, with a fused multiply-add when the target has
// one (FP_FAST_FMA) and a separate multiply and add otherwise, so the result
// does not depend on the optimiser's contraction choices. `out` must not alias
// any vector.
void weighted_sum(std::span<const double> weights, std::span<const float* const> vectors, float* out, std::size_t len);

// One term of a running-sum mix (the tracking round under the link model,
// docs/mpi.md): the receiver's own message `own` (float), or what a neighbour's
// running sum `sum` (double: the total of every message it has sent so far)
// adds beyond `last`, the neighbour's running sum when its previous message
// arrived here. Lost messages are thereby made up by the next one that arrives.
struct SumTerm {
  double weight = 0;
  const float* own = nullptr;   // set for the receiver's own term
  const double* sum = nullptr;  // else: the arriving running sum ...
  double* last = nullptr;       // ... and the one last received (updated to `sum`)
};
// out[k] = float( sum_t weight_t * (own_t[k] or sum_t[k] - last_t[k]) ), in the
// order given, in double, with the same multiply-add as weighted_sum; then
// last_t = sum_t for every neighbour term.
void running_sum_mix(std::span<const SumTerm> terms, float* out, std::size_t len);

class Communicator {
 public:
  virtual ~Communicator() = default;

  virtual int num_agents() const = 0;
  // Agents whose state lives in this process (all of them in-process, one per MPI rank).
  virtual const std::vector<int>& local_agents() const = 0;

  // One neighbour exchange. msgs[k] / outs[k] belong to local_agents()[k];
  // each points at `len` floats. outs may alias msgs only if the backend says so
  // (none does: pass separate buffers).
  virtual void mix(Round round, std::span<const float* const> msgs, std::span<float* const> outs, std::size_t len) = 0;

  // Logging only (never used for learning): gather `len` doubles from every
  // agent into `all` (num_agents x len, agent-major). Local entries in `local`
  // follow local_agents(). Team metrics and the consensus error use it.
  virtual void gather_for_logging(std::span<const double* const> local, std::size_t len, double* all) = 0;

  // Agreement, not learning: the smallest `value` over every process (one int
  // each; the identity in-process). DePAint uses it once an iteration, before
  // committing, so that a non-finite update found by any agent stops every
  // agent at the same state (the last good one).
  virtual int min_over_processes(int value) = 0;

  // Total floats this process has sent to other agents so far (payload only).
  virtual std::size_t floats_sent() const = 0;

  // Whether agent `agent` (one of local_agents()) skips the iteration of the
  // next mix: a straggler of the link model (comm/link_model.hpp). A skipping
  // agent computes nothing and keeps its whole state; the backend then neither
  // sends its messages nor delivers it any. Always false without a link model.
  virtual bool skips_iteration(int /*agent*/) const { return false; }
};

}  // namespace depaint::comm
