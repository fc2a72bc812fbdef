#include "algo/controllers.hpp"

#include <memory>
#include <random>
#include <stdexcept>

#include "algo/rollout.hpp"
#include "env/registry.hpp"

namespace depaint::algo {

namespace {

class RandomChooser final : public ActionChooser {
 public:
  explicit RandomChooser(std::uint64_t seed) : rng_(mix_seed(seed, 0xe7a1)) {}
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& /*states*/, std::span<int> actions) override {
    for (int& a : actions)
      a = std::min(env::kNumActions - 1, static_cast<int>(uniform01(rng_) * env::kNumActions));
  }

 private:
  std::mt19937_64 rng_;
};

class ControllerChooser final : public ActionChooser {
 public:
  explicit ControllerChooser(std::unique_ptr<env::Controller> c) : c_(std::move(c)) {}
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& states, std::span<int> actions) override {
    c_->choose(states, actions);
  }

 private:
  std::unique_ptr<env::Controller> c_;
};

}  // namespace

std::vector<std::string> controller_names(const env::TaskConfig& task_config) {
  std::vector<std::string> names{"random"};
  for (const auto& c : env::find_task(task_config.name).controllers) names.push_back(c.name);
  return names;
}

EvaluationResult evaluate_controller(const env::TaskConfig& task_config, const std::string& name, int horizon,
                                     double peak_penalty, double gamma, int episodes, std::uint64_t seed) {
  if (episodes < 1) throw std::invalid_argument("episodes must be at least 1");
  const env::TaskSpec& spec = env::find_task(task_config.name);
  std::unique_ptr<ActionChooser> chooser;
  if (name == "random") {
    chooser = std::make_unique<RandomChooser>(seed);
  } else if (const env::ControllerSpec* c = spec.controller(name)) {
    chooser = std::make_unique<ControllerChooser>(c->make(spec.complete(task_config.options)));
  } else {
    std::string known;
    for (const auto& n : controller_names(task_config)) known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument("controller \"" + name + "\" is not one of " + task_config.name + "'s: " + known);
  }
  auto task = env::make_task(task_config, episodes, seed, 0x5eed);  // evaluate_team's start states
  RolloutBuffer batch;
  batch.resize(horizon, episodes, task->num_agents(), task->state_dim());
  EpisodeScratch scratch;
  sample_episodes(*task, *chooser, batch, scratch);
  return evaluate_batch(batch, *task, peak_penalty, gamma);
}

}  // namespace depaint::algo
