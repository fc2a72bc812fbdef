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

// `episodes` episodes of horizon H of the named team on the task, scored with the
// peak penalty and discount of training (evaluate_team's figures). With the same
// seed the start states are those evaluate_team uses. An unknown name is a
// std::invalid_argument listing the task's names; a controller that cannot run on this
// configuration, one giving its reason.
EvaluationResult evaluate_controller(const env::TaskConfig& task_config, const std::string& name, int horizon,
                                     double peak_penalty, double gamma, int episodes, std::uint64_t seed);

}  // namespace depaint::algo
