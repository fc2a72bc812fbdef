// The task factory, and StepOutput's sizing (shared by every task).
#include <stdexcept>

#include "env/cooperative_navigation.hpp"
#include "env/predator_prey.hpp"
#include "env/task.hpp"

namespace depaint::env {

void StepOutput::resize(int num_envs, int num_agents) {
  const std::size_t nb = static_cast<std::size_t>(num_envs) * num_agents;
  reward.assign(nb, 0.0);
  utility.assign(nb, 0.0);
  peak_margin.assign(nb, 0.0);
  agent_done.assign(nb, 0);
  episode_done.assign(static_cast<std::size_t>(num_envs), 0);
  // Every task fills it (zeros when it has no captures), so per-type logs need no special case.
  capture_count.assign(static_cast<std::size_t>(num_envs), 0.0);
}

std::unique_ptr<BatchedTask> make_task(const TaskConfig& config, int num_envs,
                                       std::uint64_t seed, std::uint64_t stream) {
  if (config.name == "cooperative_navigation")
    return std::make_unique<CooperativeNavigation>(config, num_envs, seed, stream);
  if (config.name == "predator_prey")
    return std::make_unique<PredatorPrey>(config, num_envs, seed, stream);
  throw std::invalid_argument("env.name: unknown task '" + config.name +
                              "' (expected cooperative_navigation or predator_prey)");
}

}  // namespace depaint::env
