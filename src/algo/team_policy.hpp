// A saved team acting, and the one evaluation batch every saved team runs in.
//
// TeamPolicy: decentralized execution of a saved team (member j acts from its
// own block of its own copy), with sampled, most probable or greedy actions and
// each member's probabilities of the last step. A learner's spec builds it from
// a saved policy (LearnerSpec::team_policy); evaluation, rollout recording and
// the Python package all act through it.
//
// EvaluationBatch: `episodes` copies of the task and the action stream, both
// drawn from the evaluation seed, so the same seed gives the same episodes
// whoever runs them (eval, rollout, the reference teams).
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "algo/figures.hpp"
#include "algo/learner.hpp"
#include "algo/problem.hpp"
#include "algo/rollout.hpp"
#include "env/task.hpp"

namespace depaint::algo {

class TeamPolicy : public ActionChooser {
 public:
  // Member j's probability of each action in copy b at the last choose()
  // (a greedy team: 1 on the action it took). `out` holds the task's action count.
  virtual void probabilities(int member, int copy, std::span<double> out) const = 0;
};

class EvaluationBatch {
 public:
  // Streams of every evaluation (documented in docs/formats.md): the task copies
  // from (seed, kTaskStream), the actions from mix_seed(seed, kActionStream).
  static constexpr std::uint64_t kTaskStream = 0x5eed, kActionStream = 0xe7a1;

  // Throws std::invalid_argument when episodes < 1.
  EvaluationBatch(const env::TaskConfig& task, const ProblemSettings& problem, int episodes, std::uint64_t seed);
  env::BatchedTask& task() { return *task_; }
  // The stream the team's draws come from (hand it to the team before run()).
  std::mt19937_64& action_rng() { return rng_; }
  // Reset the copies, run one episode each with `team`, and score them with the training figures.
  EvaluationResult run(ActionChooser& team, StepObserver* observer = nullptr);

 private:
  ProblemSettings problem_;
  std::unique_ptr<env::BatchedTask> task_;
  std::mt19937_64 rng_;
  RolloutBuffer buffer_;
  EpisodeScratch scratch_;
};

// Member j's block of agent j's copy, for every j (decentralized execution);
// throws std::invalid_argument when the copies do not fit a team of num_agents.
std::vector<const float*> member_blocks(std::span<const std::vector<float>> thetas, int num_agents,
                                        Eigen::Index params_per_member);

// A team of softmax MLPs of the given layer sizes over the whole state: member j draws from (or,
// with mode_actions, takes the most probable action of) the policy in block j of copy j. DePAint's
// and Safe Dec-PG's saved teams, and any learner whose members are such networks.
std::unique_ptr<TeamPolicy> softmax_team_policy(std::vector<int> layer_sizes, int num_agents,
                                                std::span<const std::vector<float>> thetas, bool mode_actions,
                                                std::mt19937_64& rng);

// The saved team of learner `settings.algorithm` as its spec builds it, acting by the spec's action rule.
std::unique_ptr<TeamPolicy> make_team_policy(const LearnerSettings& settings,
                                             std::span<const std::vector<float>> thetas, std::mt19937_64& rng);

// `episodes` episodes of the saved team, scored as training reports (LearnerSpec::team_policy in an EvaluationBatch).
EvaluationResult evaluate_saved_team(const LearnerSettings& settings, std::span<const std::vector<float>> thetas,
                                     int episodes, std::uint64_t seed);

}  // namespace depaint::algo
