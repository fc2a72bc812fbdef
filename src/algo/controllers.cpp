#include "algo/controllers.hpp"

#include <memory>
#include <random>
#include <stdexcept>

#include "algo/rollout.hpp"
#include "algo/team_policy.hpp"
#include "env/registry.hpp"

namespace depaint::algo {

namespace {

// Every learner draws uniformly from the actions.
class RandomChooser final : public ActionChooser {
 public:
  RandomChooser(int num_actions, std::mt19937_64& rng) : num_actions_(num_actions), rng_(rng) {}
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& /*states*/, std::span<int> actions) override {
    for (int& a : actions) a = std::min(num_actions_ - 1, static_cast<int>(uniform01(rng_) * num_actions_));
  }

 private:
  int num_actions_;
  std::mt19937_64& rng_;
};

}  // namespace

std::vector<std::string> controller_names(const env::TaskConfig& task_config) {
  const env::TaskSpec& spec = env::find_task(task_config.name);
  const env::TaskOptions options = spec.complete(task_config.options);
  std::vector<std::string> names{"random"};
  for (const auto& c : spec.controllers)
    if (!c.unavailable_because || c.unavailable_because(options).empty()) names.push_back(c.name);
  return names;
}

std::string controller_refusal(const env::TaskConfig& task_config, const std::string& name) {
  if (name == "random") return "";
  const env::TaskSpec& spec = env::find_task(task_config.name);
  const env::ControllerSpec* scripted = spec.controller(name);
  if (scripted == nullptr) {
    std::string known;
    for (const auto& n : controller_names(task_config)) known += (known.empty() ? "" : ", ") + n;
    return "controller \"" + name + "\" is not one of " + task_config.name + "'s: " + known;
  }
  if (scripted->unavailable_because) {
    const std::string why = scripted->unavailable_because(spec.complete(task_config.options));
    if (!why.empty()) return "controller \"" + name + "\" cannot run here: " + why;
  }
  return "";
}

EvaluationResult evaluate_controller(const env::TaskConfig& task_config, const std::string& name, int horizon,
                                     double peak_penalty, double gamma, int episodes, std::uint64_t seed) {
  if (const std::string refusal = controller_refusal(task_config, name); !refusal.empty())
    throw std::invalid_argument(refusal);
  const env::TaskSpec& spec = env::find_task(task_config.name);
  const env::ControllerSpec* scripted = name == "random" ? nullptr : spec.controller(name);
  ProblemSettings problem;
  problem.horizon = horizon;
  problem.peak_penalty = peak_penalty;
  problem.gamma = gamma;
  EvaluationBatch batch(task_config, problem, episodes, seed);  // a saved team's start states and action stream
  std::unique_ptr<ActionChooser> team;
  if (scripted == nullptr)
    team = std::make_unique<RandomChooser>(env::task_shape(task_config).num_actions, batch.action_rng());
  else
    team = scripted->make(spec.complete(task_config.options));
  return batch.run(*team);
}

}  // namespace depaint::algo
