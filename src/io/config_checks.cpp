#include "io/config_checks.hpp"

#include <functional>
#include <string>

namespace depaint::io {

namespace {

struct Combination {
  const char* keys;                                // both keys, as the error names them
  std::function<bool(const RunConfig&)> nonsense;  // true: refused
  std::function<std::string(const RunConfig&)> why;
};

bool link_model_on(const RunConfig& c) {
  return c.link_drop_rate > 0 || c.link_delay > 0 || c.straggler_rate > 0 || c.edge_down_rate > 0;
}

const std::vector<Combination>& combinations() {
  static const RunConfig r;
  static const std::vector<Combination> table = {
      {"lossy_tracking, link_drop_rate/link_delay/straggler_rate/edge_down_rate",
       [](const RunConfig& c) { return c.lossy_tracking != r.lossy_tracking && !link_model_on(c); },
       [](const RunConfig& c) {
         return "lossy_tracking = \"" + c.lossy_tracking + "\" has no effect without losses (link_drop_rate, " +
                "link_delay, straggler_rate and edge_down_rate are all 0)";
       }},
      {"straggler_count, straggler_rate",
       [](const RunConfig& c) { return c.straggler_count > 0 && c.straggler_rate == 0; },
       [](const RunConfig& c) {
         return "straggler_count = " + std::to_string(c.straggler_count) +
                " has no effect with straggler_rate = 0 (nobody straggles)";
       }},
      // Async checkpoints cannot be resumed: the push-sum mass in flight and the
      // weights are not saved, and ranks drift up to async_max_staleness
      // iterations apart, so no iteration need have every rank's checkpoint.
      {"checkpoint_every, mpi_mode", [](const RunConfig& c) { return c.mpi_mode == "async" && c.checkpoint_every > 0; },
       [](const RunConfig&) {
         return std::string(
             "checkpoints are not supported with mpi_mode = \"async\" (the messages "
             "in flight and the push-sum weights are not saved, and the ranks drift apart, so a resume "
             "finds no common iteration); use mpi_mode = \"sync\" to checkpoint");
       }},
  };
  return table;
}

}  // namespace

void check_key_combinations(const RunConfig& config) {
  for (const auto& rule : combinations())
    if (rule.nonsense(config)) throw ConfigError(std::string(rule.keys) + ": " + rule.why(config));
}

void check_resume_change(const RunConfig& own, const RunConfig& resumed) {
  const algo::LearnerSpec& learner = own.learner_spec();
  if (!learner.check_resume) return;
  try {
    learner.check_resume(own.learner_settings(), resumed.learner_settings());
  } catch (const std::invalid_argument& e) {
    throw ConfigError(e.what());
  }
}

}  // namespace depaint::io
