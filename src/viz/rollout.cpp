// Recording a rollout: a saved team's episodes as `depaint eval` runs them, step by step.
#include "viz/rollout.hpp"

#include <cmath>
#include <memory>

#include "algo/rollout.hpp"
#include "algo/team_policy.hpp"

namespace depaint::viz {

namespace {

void require_rollouts(const env::BatchedTask& task) {
  if (!task.capabilities().rollouts)
    throw RolloutError("rollout: " + task.name() + ": rollouts are not supported by this task");
}

// Action probabilities of a recorded step must be finite.
void check_probabilities(const std::vector<double>& pr, int agent) {
  for (double v : pr)
    if (!std::isfinite(v))
      throw RolloutError("rollout: the policy gives agent " + std::to_string(agent) +
                         " non-finite action probabilities (its weights are too large); nothing was recorded");
}

WorldState snapshot(const env::BatchedTask& task, int b) {
  WorldState s;
  task.snapshot(b, s);
  return s;
}

}  // namespace

RolloutHeader rollout_header(const io::RunConfig& config, const env::BatchedTask& task, int episodes,
                             std::uint64_t seed, const std::string& policy_label) {
  require_rollouts(task);
  const env::TaskView view = task.view();
  const int n = task.num_agents();
  RolloutHeader h;
  h.task = task.name();
  h.num_agents = n;
  h.bodies = view.bodies;
  h.landmark_sizes = view.landmark_sizes;
  h.landmark_owner = view.landmark_owner;
  h.landmark_owner.resize(h.landmark_sizes.size(), -1);
  h.landmark_hazard = view.landmark_hazard;
  h.goal_radius = view.goal_radius;
  h.box = view.box;
  h.prey_wall = view.prey_wall;
  for (int i = 0; i < n; ++i) h.peak_thresholds.push_back(task.constraint(i).peak_threshold);
  h.horizon = config.problem.horizon;
  h.episodes = episodes;
  h.seed = seed;
  h.dt = view.physics.dt;
  h.physics = view.physics;
  h.policy = policy_label;
  h.config_toml = io::to_toml(config);
  return h;
}

WorldState world_state(const env::BatchedTask& task, int b) {
  require_rollouts(task);
  return snapshot(task, b);
}

namespace {

// Records every step of every episode while algo::sample_episodes runs them.
class Recorder final : public algo::StepObserver {
 public:
  Recorder(Rollout& rollout, const algo::TeamPolicy& team, int num_actions)
      : rollout_(rollout), team_(team), num_actions_(num_actions) {}
  void after_reset(const env::BatchedTask& task) override {
    rollout_.episodes.resize(static_cast<std::size_t>(task.num_envs()));
    for (int b = 0; b < task.num_envs(); ++b) rollout_.episodes[b].initial = snapshot(task, b);
  }
  void after_step(int, const env::BatchedTask& task, std::span<const int> actions, const env::StepOutput& out,
                  const env::EpisodeStepper& episodes) override {
    const int n = task.num_agents();
    const auto& figures = task.step_figures();
    const int captures = env::figure_index(figures, "capture_count");
    for (int b = 0; b < task.num_envs(); ++b) {
      if (!episodes.alive()[b]) continue;  // the episode is over: later steps are not part of it
      RolloutStep s;
      for (int i = 0; i < n; ++i) {
        const std::size_t k = static_cast<std::size_t>(b) * n + i;
        s.action.push_back(actions[k]);
        std::vector<double> pr(static_cast<std::size_t>(num_actions_));
        team_.probabilities(i, b, pr);
        check_probabilities(pr, i);  // a policy that gives NaN is not recorded as a rollout
        s.prob.push_back(std::move(pr));
        s.reward.push_back(out.reward[k]);
        s.utility.push_back(out.utility[k]);
        s.peak_margin.push_back(out.peak_margin[k]);
        s.agent_done.push_back(out.agent_done[k]);
      }
      s.episode_done = episodes.terminated()[b] != 0;
      s.truncated = episodes.truncated()[b] != 0;
      if (captures >= 0) s.capture_count = out.figures[static_cast<std::size_t>(b) * figures.size() + captures];
      s.state = snapshot(task, b);
      rollout_.episodes[b].steps.push_back(std::move(s));
    }
  }

 private:
  Rollout& rollout_;
  const algo::TeamPolicy& team_;
  int num_actions_;  // the task's (env::TaskShape::num_actions)
};

}  // namespace

Rollout record_rollout(const io::RunConfig& config, const std::vector<std::vector<float>>& thetas, int episodes,
                       std::uint64_t seed, const std::string& policy_label) {
  if (episodes < 1) throw RolloutError("--episodes must be at least 1");
  // The evaluation batch and team policy eval uses, so eval scores these very episodes.
  algo::EvaluationBatch batch(config.task, config.problem, episodes, seed);
  std::unique_ptr<algo::TeamPolicy> team;
  try {
    team = algo::make_team_policy(config.learner_settings(), thetas, batch.action_rng());
  } catch (const std::invalid_argument& e) {
    throw RolloutError(e.what());
  }
  Rollout r;
  r.header = rollout_header(config, batch.task(), episodes, seed, policy_label);
  Recorder recorder(r, *team, env::task_shape(config.task).num_actions);
  batch.run(*team, &recorder);
  return r;
}

std::vector<std::vector<float>> untrained_team(const io::RunConfig& config) {
  // theta^0 as the learner itself starts from it for this seed (its spec's initial team).
  return config.learner_spec().initial_team(config.learner_settings());
}

}  // namespace depaint::viz
