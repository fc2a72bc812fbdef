#include "algo/team_policy.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "nn/mlp.hpp"

namespace depaint::algo {

EvaluationBatch::EvaluationBatch(const env::TaskConfig& task, const ProblemSettings& problem, int episodes,
                                 std::uint64_t seed)
    : problem_(problem) {
  if (episodes < 1) throw std::invalid_argument("episodes must be at least 1");
  task_ = env::make_task(task, episodes, seed, kTaskStream);
  rng_.seed(mix_seed(seed, kActionStream));
  buffer_.resize(problem_.horizon, episodes, task_->num_agents(), task_->state_dim());
}

EvaluationResult EvaluationBatch::run(ActionChooser& team, StepObserver* observer) {
  sample_episodes(*task_, team, buffer_, scratch_, observer);
  return evaluate_batch(buffer_, *task_, problem_.peak_penalty, problem_.gamma);
}

std::vector<const float*> member_blocks(std::span<const std::vector<float>> thetas, int num_agents,
                                        Eigen::Index params_per_member) {
  if (static_cast<int>(thetas.size()) != num_agents)
    throw std::invalid_argument("the policy holds " + std::to_string(thetas.size()) + " agents but the task has " +
                                std::to_string(num_agents));
  std::vector<const float*> members(num_agents);
  for (int j = 0; j < num_agents; ++j) {
    if (static_cast<Eigen::Index>(thetas[j].size()) != params_per_member * num_agents)
      throw std::invalid_argument("agent " + std::to_string(j) + "'s policy copy has " +
                                  std::to_string(thetas[j].size()) + " parameters, expected " +
                                  std::to_string(params_per_member * num_agents));
    members[j] = thetas[j].data() + j * params_per_member;  // decentralized execution: own block of own copy
  }
  return members;
}

namespace {

class SoftmaxTeam final : public TeamPolicy {
 public:
  SoftmaxTeam(std::vector<int> layer_sizes, int num_agents, std::span<const std::vector<float>> thetas,
              bool mode_actions, std::mt19937_64& rng)
      : net_(std::move(layer_sizes)), chooser_(net_, rng) {
    members_ = member_blocks(thetas, num_agents, net_.num_params());
    chooser_.set_mode_actions(mode_actions);
    chooser_.set_members(members_);
  }
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& states, std::span<int> actions) override {
    chooser_.choose(states, actions);
  }
  void probabilities(int member, int copy, std::span<double> out) const override {
    for (std::size_t a = 0; a < out.size(); ++a)
      out[a] = std::exp(static_cast<double>(chooser_.log_probs(member)(static_cast<Eigen::Index>(a), copy)));
  }

 private:
  nn::Mlp<float> net_;
  SoftmaxPolicyChooser chooser_;
  std::vector<const float*> members_;
};

}  // namespace

std::unique_ptr<TeamPolicy> softmax_team_policy(std::vector<int> layer_sizes, int num_agents,
                                                std::span<const std::vector<float>> thetas, bool mode_actions,
                                                std::mt19937_64& rng) {
  return std::make_unique<SoftmaxTeam>(std::move(layer_sizes), num_agents, thetas, mode_actions, rng);
}

std::unique_ptr<TeamPolicy> make_team_policy(const LearnerSettings& settings,
                                             std::span<const std::vector<float>> thetas, std::mt19937_64& rng) {
  const LearnerSpec& spec = find_learner(settings.algorithm);
  return spec.team_policy(settings, thetas, spec.action_rule(settings), rng);
}

EvaluationResult evaluate_saved_team(const LearnerSettings& settings, std::span<const std::vector<float>> thetas,
                                     int episodes, std::uint64_t seed) {
  EvaluationBatch batch(settings.task, settings.problem, episodes, seed);
  const auto team = make_team_policy(settings, thetas, batch.action_rng());
  return batch.run(*team);
}

}  // namespace depaint::algo
