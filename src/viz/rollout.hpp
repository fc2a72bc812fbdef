// Recording a rollout of a saved team (the format: viz/rollout_file.hpp).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "env/task.hpp"
#include "io/config.hpp"
#include "viz/rollout_file.hpp"

namespace depaint::viz {

// Run `thetas` (agent j's local copy of the team policy; member j acts from its
// own block j) for `episodes` episodes, as the learner's algo::TeamPolicy in an
// algo::EvaluationBatch: the recorded episodes are the ones `depaint eval`
// scores with the same seed and episode count, for any learner.
// Throws RolloutError when the team does not fit the task.
Rollout record_rollout(const io::RunConfig& config, const std::vector<std::vector<float>>& thetas, int episodes,
                       std::uint64_t seed, const std::string& policy_label);

// The header record_rollout writes for `episodes` episodes of `task` (built from
// `config`), and the world state of its copy `b`: for recording one's own
// rollouts step by step (the Python package's render()).
RolloutHeader rollout_header(const io::RunConfig& config, const env::BatchedTask& task, int episodes,
                             std::uint64_t seed, const std::string& policy_label);
WorldState world_state(const env::BatchedTask& task, int b);  // throws RolloutError for other tasks

// The untrained team of a config: every agent's theta^0, as its learner draws it from the run seed.
std::vector<std::vector<float>> untrained_team(const io::RunConfig& config);

}  // namespace depaint::viz
