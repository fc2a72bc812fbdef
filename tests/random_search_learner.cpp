// The toy learner (random_search_learner.hpp): each iteration tries a perturbation
// of the team's parameters and keeps it when its episodes score better.
#include "random_search_learner.hpp"

#include <cmath>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>

#include "algo/figures.hpp"
#include "algo/rollout.hpp"
#include "algo/team_policy.hpp"
#include "env/task.hpp"
#include "nn/mlp.hpp"

namespace depaint::toy {
namespace {

std::vector<int> member_sizes(const algo::LearnerSettings& s) {
  const env::TaskShape shape = env::task_shape(s.task);
  return {shape.state_dim, shape.num_actions};
}

class RandomSearch final : public algo::Learner {
 public:
  explicit RandomSearch(const algo::LearnerSettings& s)
      : settings_(s), options_(s.options.as<SearchOptions>()), rng_(algo::mix_seed(s.problem.seed, 0x5ea4c)) {
    const int n = env::task_shape(s.task).num_agents;
    for (int i = 0; i < n; ++i) agents_.push_back(i);
    params_ = initial(s);
  }
  static std::vector<float> initial(const algo::LearnerSettings& s) {
    const nn::Mlp<float> net(member_sizes(s));
    const int n = env::task_shape(s.task).num_agents;
    std::vector<float> p(static_cast<std::size_t>(net.num_params()) * n);
    std::mt19937_64 rng(algo::mix_seed(s.problem.seed, 0x1417));
    for (int i = 0; i < n; ++i) net.init(p.data() + i * net.num_params(), rng);
    return p;
  }
  algo::IterationStats initialise() override {
    iteration_ = 0;
    best_ = score(params_);
    return stats(best_);
  }
  algo::IterationStats iterate() override {
    ++iteration_;
    std::vector<float> candidate = params_;
    std::normal_distribution<float> noise(0.0f, static_cast<float>(options_.step_size));
    for (float& x : candidate) x += noise(rng_);
    const algo::EvaluationResult r = score(candidate);
    if (r.objective_return > best_.objective_return) params_ = candidate, best_ = r;
    return stats(r);
  }
  int iterations_done() const override { return iteration_; }
  int num_agents() const override { return static_cast<int>(agents_.size()); }
  const std::vector<int>& local_agents() const override { return agents_; }
  std::vector<int> member_layer_sizes() const override { return member_sizes(settings_); }
  std::vector<float> policy_copy(int) const override { return params_; }
  algo::AgentFigures own_figures(int) const override {
    algo::AgentFigures f;
    f.objective = best_.objective_return;
    return f;
  }

 private:
  algo::EvaluationResult score(const std::vector<float>& params) {
    const std::vector<std::vector<float>> team(agents_.size(), params);
    algo::EvaluationBatch batch(settings_.task, settings_.problem, options_.candidates,
                                algo::mix_seed(settings_.problem.seed, static_cast<std::uint64_t>(iteration_)));
    const auto policy = algo::softmax_team_policy(member_sizes(settings_), env::task_shape(settings_.task).num_agents,
                                                  team, false, batch.action_rng());
    env_steps_ += static_cast<long long>(options_.candidates) * settings_.problem.horizon;
    return batch.run(*policy);
  }
  algo::IterationStats stats(const algo::EvaluationResult& r) const {
    algo::IterationStats s;
    s.iteration = iteration_;
    s.env_steps = env_steps_;
    algo::assign_team_figures(r, s);
    return s;
  }

  algo::LearnerSettings settings_;
  SearchOptions options_;
  std::mt19937_64 rng_;
  std::vector<int> agents_;
  std::vector<float> params_;
  algo::EvaluationResult best_;
  int iteration_ = -1;
  long long env_steps_ = 0;
};

}  // namespace

algo::LearnerSpec random_search_spec() {
  using O = SearchOptions;
  algo::LearnerSpec spec;
  spec.name = "random_search";
  spec.label = "random search";
  spec.options = {
      algo::int_option("candidates", &O::candidates, env::at_least(1), "episodes that score a candidate"),
      algo::float_option("step_size", &O::step_size, env::above(0), "standard deviation of the perturbation"),
  };
  spec.default_options = [] { return algo::LearnerOptions(O{}); };
  spec.make = [](const algo::LearnerSettings& s, comm::Communicator*) -> std::unique_ptr<algo::Learner> {
    return std::make_unique<RandomSearch>(s);
  };
  spec.member_layer_sizes = member_sizes;
  spec.initial_team = [](const algo::LearnerSettings& s) {
    return std::vector<std::vector<float>>(static_cast<std::size_t>(env::task_shape(s.task).num_agents),
                                           RandomSearch::initial(s));
  };
  spec.team_policy = [](const algo::LearnerSettings& s, std::span<const std::vector<float>> thetas,
                        algo::ActionRule rule, std::mt19937_64& rng) -> std::unique_ptr<algo::TeamPolicy> {
    return algo::softmax_team_policy(member_sizes(s), env::task_shape(s.task).num_agents, thetas,
                                     rule != algo::ActionRule::kSample, rng);
  };
  spec.memory = [](const algo::LearnerSettings& s) {
    const env::TaskShape shape = env::task_shape(s.task);
    const double n = shape.num_agents, sd = shape.state_dim, a = shape.num_actions;
    return std::vector<algo::MemoryTerm>{{"random search parameters (agents x agents x state x actions floats)",
                                          "env.agents", n * n * sd * a * sizeof(float)}};
  };
  spec.env_steps_per_iteration = [](const algo::LearnerSettings& s) {
    return double(s.options.as<O>().candidates) * s.problem.horizon;
  };
  return spec;
}

std::vector<float> random_search_initial(const algo::LearnerSettings& s) { return RandomSearch::initial(s); }

}  // namespace depaint::toy
