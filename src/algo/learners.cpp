// The learner table: the one place that maps `algorithm = "..."` to code.
#include <stdexcept>

#include "algo/cmix.hpp"
#include "algo/depaint.hpp"
#include "algo/learner.hpp"

namespace depaint::algo {

std::string Learner::save_agent_state(int) const {
  throw std::logic_error("this learner does not support checkpoints");
}
void Learner::load_agent_state(int, std::string_view) {
  throw std::logic_error("this learner does not support checkpoints");
}

namespace {

const std::vector<LearnerKind>& kinds() {
  static const std::vector<LearnerKind> table = {
      {"depaint", "DePAint", false, true,
       [](const LearnerSettings& s, comm::Communicator* comm) -> std::unique_ptr<Learner> {
         if (comm == nullptr) throw std::logic_error("DePAint needs a communicator");
         return std::make_unique<Depaint>(s.depaint, s.task, *comm);
       },
       [](const LearnerSettings& s, std::span<const std::vector<float>> thetas, int episodes, std::uint64_t seed) {
         return evaluate_team(s.task, s.depaint, thetas, episodes, seed);
       },
       [](const LearnerSettings& s) { return policy_layer_sizes(env::task_shape(s.task).state_dim); }},
      {"cmix", "CMIX", true, false,
       [](const LearnerSettings& s, comm::Communicator*) -> std::unique_ptr<Learner> {
         return std::make_unique<Cmix>(s.cmix, s.depaint, s.task);
       },
       [](const LearnerSettings& s, std::span<const std::vector<float>> thetas, int episodes, std::uint64_t seed) {
         return evaluate_cmix(s.task, s.depaint, s.cmix, thetas, episodes, seed);
       },
       [](const LearnerSettings& s) { return cmix_agent_layer_sizes(s.cmix, env::task_shape(s.task).num_agents); }},
  };
  return table;
}

}  // namespace

const LearnerKind& learner_kind(const std::string& algorithm) {
  for (const auto& k : kinds())
    if (k.name == algorithm) return k;
  std::string names;
  for (const auto& k : kinds()) names += (names.empty() ? "" : ", ") + k.name;
  throw std::invalid_argument("algorithm: unknown learner \"" + algorithm + "\" (expected " + names + ")");
}

std::vector<std::string> learner_names() {
  std::vector<std::string> names;
  for (const auto& k : kinds()) names.push_back(k.name);
  return names;
}

}  // namespace depaint::algo
