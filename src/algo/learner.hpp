// What the trainer (src/run) needs of a learning algorithm, and the one table
// that maps `algorithm = "..."` to an implementation. DePAint and CMIX
// implement it; the trainer never knows which one runs.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "algo/cmix_options.hpp"
#include "algo/depaint_options.hpp"
#include "algo/figures.hpp"
#include "comm/communicator.hpp"
#include "env/task.hpp"

namespace depaint::algo {

class Learner {
 public:
  virtual ~Learner() = default;

  // Iteration 0 (DePAint: Algorithm 1's initialisation and first update).
  virtual IterationStats initialise() = 0;
  // Iterations 1, 2, ...
  virtual IterationStats iterate() = 0;
  virtual int iterations_done() const = 0;

  virtual int num_agents() const = 0;
  // Agents whose state this process holds (all of them, or one per MPI rank).
  virtual const std::vector<int>& local_agents() const = 0;

  // The policy to act with: layer sizes of one member's network, and the k-th
  // local agent's copy of the whole team's parameters (n x that network's
  // parameter count): what policy.bin stores.
  virtual std::vector<int> member_layer_sizes() const = 0;
  virtual std::vector<float> policy_copy(int local_index) const = 0;

  // The k-th local agent's own figures of the last iteration (per-agent logs that need no gather).
  virtual AgentFigures own_figures(int local_index) const = 0;

  // Checkpoints: the complete state of the k-th local agent after its last
  // iteration; restoring every local agent and iterating continues bit for bit.
  virtual bool has_checkpoints() const { return false; }
  virtual std::string save_agent_state(int local_index) const;
  virtual void load_agent_state(int local_index, std::string_view bytes);
};

// Everything a learner is built from (io::RunConfig's learning part).
struct LearnerSettings {
  std::string algorithm = "depaint";
  DepaintOptions depaint;  // CMIX reads the shared fields: iterations, horizon, gamma, peak_penalty, seed
  CmixOptions cmix;
  env::TaskConfig task;
};

struct LearnerKind {
  std::string name;   // the config's spelling
  std::string label;  // for people: plot titles, messages
  bool centralized = false;  // one learner for the team: no communicator, in-process only
  bool checkpoints = false;  // supports checkpoints and --resume
  // `comm` is null for centralized learners.
  std::unique_ptr<Learner> (*make)(const LearnerSettings&, comm::Communicator* comm) = nullptr;
  EvaluationResult (*evaluate)(const LearnerSettings&, std::span<const std::vector<float>> thetas, int episodes,
                               std::uint64_t seed) = nullptr;
  // One member's network as this learner builds it for these settings (what
  // Learner::member_layer_sizes returns, without building the learner).
  std::vector<int> (*member_layer_sizes)(const LearnerSettings&) = nullptr;
};

// The registered learners ("depaint", "cmix"); throws std::invalid_argument for another name.
const LearnerKind& learner_kind(const std::string& algorithm);
std::vector<std::string> learner_names();

}  // namespace depaint::algo
