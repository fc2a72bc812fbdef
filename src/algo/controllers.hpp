// Reference teams beside the learners: the uniform random team and
// the task's scripted controllers (env/controller.hpp), scored exactly as a
// saved team is: same episodes for the same seed, same figures.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "algo/figures.hpp"
#include "env/task.hpp"

namespace depaint::algo {

// "random" (every learner draws uniformly from the actions), then the task's own controllers
// that can run on this configuration (ControllerSpec::unavailable_because).
std::vector<std::string> controller_names(const env::TaskConfig& task_config);

// Why the named team cannot run on this configuration, "" when it can: an unknown name (the
// message lists the task's names) or the controller's own reason (ControllerSpec::unavailable_because).
std::string controller_refusal(const env::TaskConfig& task_config, const std::string& name);

// `episodes` episodes of horizon H of the named team on the task, scored with the
// peak penalty and discount of training (evaluate_team's figures). With the same
// seed the start states are those evaluate_team uses. A team that cannot run here is a
// std::invalid_argument with controller_refusal's message.
EvaluationResult evaluate_controller(const env::TaskConfig& task_config, const std::string& name, int horizon,
                                     double peak_penalty, double gamma, int episodes, std::uint64_t seed);

}  // namespace depaint::algo
