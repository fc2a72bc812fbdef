// The spec both PPO-Lagrangian learners are registered with (algo/learner.hpp):
// their keys (each in the learner's own section), facts, factory, initial team,
// saved team, memory model and budget. mappo_lagrangian_learner.cpp and
// ippo_lagrangian_learner.cpp say which critics each has.
#include "algo/ppo_lagrangian_learner.hpp"

#include <charconv>
#include <memory>
#include <stdexcept>

#include "algo/ppo_lagrangian.hpp"
#include "algo/team_policy.hpp"

namespace depaint::algo {

namespace {

using env::above;
using env::at_least;
using env::closed;
using O = PpoLagrangianOptions;

std::vector<LearnerOption> ppo_keys(const std::string& label) {
  const env::OptionRange any{}, unit_open{0.0, 1.0, true, true};
  const std::string l = label + ": ";
  return {
      int_option("rollouts", &O::rollouts, at_least(1), l + "E, parallel episodes per iteration"),
      int_option("epochs", &O::epochs, at_least(1), l + "passes over the iteration's samples"),
      int_option("minibatches", &O::minibatches, at_least(1), l + "minibatches per pass"),
      float_option("clip", &O::clip, unit_open, l + "epsilon of the clipped ratio, r in [1 - eps, 1 + eps]"),
      float_option("advantage_lambda", &O::advantage_lambda, closed(0, 1),
                   l + "GAE lambda of the reward and cost advantages"),
      float_option("actor_lr", &O::actor_lr, above(0), l + "actors' Adam learning rate"),
      float_option("value_lr", &O::value_lr, above(0), l + "critics' Adam learning rate"),
      float_option("multiplier_lr", &O::multiplier_lr, at_least(0),
                   l + "dual ascent step of each Lagrange multiplier lambda_i"),
      float_option("multiplier_init", &O::multiplier_init, at_least(0), l + "initial lambda_i"),
      float_option("multiplier_max", &O::multiplier_max, at_least(0),
                   l + "upper end of lambda_i's interval [0, multiplier_max] (0: unbounded)"),
      float_option("entropy_weight", &O::entropy_weight, at_least(0), l + "weight of the mean policy entropy"),
      float_option("max_grad_norm", &O::max_grad_norm, any,
                   l + "clip of each network's gradient L2 norm per minibatch (<= 0: off)"),
      int_option("actor_hidden", &O::actor_hidden, at_least(1), l + "units of each of the actor's two hidden layers"),
      int_option("value_hidden", &O::value_hidden, at_least(1), l + "units of each of a critic's two hidden layers"),
      bool_option("fold_peak", &O::fold_peak,
                  l + "the cost is -Chat = -(C - M 1[K < k]), the peak folded in as DePAint does (false: -C)"),
      bool_option("standardize_advantages", &O::standardize_advantages,
                  l + "scale A^R and A^C of each agent to mean 0, standard deviation 1 over the batch"),
      word_option("evaluation_actions", &O::eval_mode_actions, {{"sample", false}, {"mode", true}},
                  l + "actions of the final evaluation (and eval): sample | mode (most probable)"),
  };
}

std::vector<MemoryTerm> ppo_memory(const LearnerSettings& s, CriticView view) {
  const O& o = s.options.as<O>();
  const env::TaskShape shape = env::task_shape(s.task);
  const double n = shape.num_agents, sd = shape.state_dim, f = sizeof(float), h = s.problem.horizon;
  const double e = o.rollouts, samples = e * h;
  const std::vector<int> actor = ppo_actor_layer_sizes(o, shape), critic = ppo_critic_layer_sizes(o, shape, view);
  const double critics = view == CriticView::kGlobalState ? 2 : 2 * n;
  std::vector<MemoryTerm> terms;
  terms.push_back({s.algorithm + " rollouts (rollouts x (horizon + 1) x state floats, and per agent ~14 per sample)",
                   s.algorithm + ".rollouts, horizon, env.agents",
                   e * (h + 1) * sd * f + n * samples * (14 * 8 + shape.num_actions * f)});
  // Parameters, gradient, two Adam moments: 4 copies of every network.
  terms.push_back({s.algorithm + " networks (actors and critics, 4 copies)",
                   s.algorithm + ".actor_hidden, " + s.algorithm + ".value_hidden, env.agents",
                   4 * (n * mlp_params(actor) + critics * mlp_params(critic)) * f});
  double units = 0;
  for (std::size_t l = 1; l < actor.size(); ++l) units += 2 * actor[l];
  double critic_units = 0;
  for (std::size_t l = 1; l < critic.size(); ++l) critic_units += 2 * critic[l];
  terms.push_back(
      {s.algorithm + " workspaces (agents x rollouts x horizon x layer units floats)",
       s.algorithm + ".rollouts, horizon, env.agents",
       (n * samples * units + (view == CriticView::kGlobalState ? 1 : n) * e * (h + 1) * critic_units) * f});
  return terms;
}

}  // namespace

LearnerSpec ppo_lagrangian_spec(const std::string& name, const std::string& label, CriticView view) {
  LearnerSpec spec;
  spec.name = name;
  spec.label = label;
  spec.checkpoints = true;
  spec.local_observations = true;  // each actor reads its own slice (env::TaskShape::local_observation)
  spec.action_key = "evaluation_actions";
  spec.options = ppo_keys(label);
  spec.default_options = [] { return LearnerOptions(O{}); };
  spec.check = [name](const LearnerSettings& s) {
    const O& o = s.options.as<O>();
    if (o.multiplier_max > 0 && o.multiplier_init > o.multiplier_max)
      throw std::invalid_argument(name + ".multiplier_init, " + name + ".multiplier_max: " + name +
                                  ".multiplier_init = " + shortest_text(o.multiplier_init) + " lies above " + name +
                                  ".multiplier_max = " + shortest_text(o.multiplier_max) +
                                  " (lambda_i is kept in [0, max])");
    const long long samples = static_cast<long long>(o.rollouts) * s.problem.horizon;
    if (o.minibatches > samples)
      throw std::invalid_argument(name + ".minibatches, " + name + ".rollouts, horizon: " + name +
                                  ".minibatches = " + std::to_string(o.minibatches) + " exceeds the " +
                                  std::to_string(samples) + " samples of an iteration (rollouts x horizon)");
    try {
      ppo_actor_layer_sizes(o, env::task_shape(s.task));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("algorithm = \"" + name + "\", env.name = \"" + s.task.name + "\": " + e.what());
    }
  };
  spec.make = [view](const LearnerSettings& s, comm::Communicator*) -> std::unique_ptr<Learner> {
    return std::make_unique<PpoLagrangian>(view, s.problem, s.options.as<O>(), s.task);
  };
  spec.member_layer_sizes = [](const LearnerSettings& s) {
    return ppo_actor_layer_sizes(s.options.as<O>(), env::task_shape(s.task));
  };
  spec.initial_team = [](const LearnerSettings& s) {
    const int n = env::task_shape(s.task).num_agents;
    return std::vector<std::vector<float>>(static_cast<std::size_t>(n),
                                           ppo_initial_actors(s.options.as<O>(), s.task, s.problem.seed));
  };
  spec.team_policy = [](const LearnerSettings& s, std::span<const std::vector<float>> thetas, ActionRule rule,
                        std::mt19937_64& rng) {
    return ppo_team_policy(s.task, s.options.as<O>(), thetas, rule != ActionRule::kSample, rng);
  };
  spec.memory = [view](const LearnerSettings& s) { return ppo_memory(s, view); };
  spec.member_size_keys = name + ".actor_hidden";
  // E x H joint steps: every agent acts in each of the E shared episodes (as CMIX counts).
  spec.env_steps_per_iteration = [](const LearnerSettings& s) {
    return double(s.options.as<O>().rollouts) * s.problem.horizon;
  };
  spec.budget_of = "depaint";  // a sweep with match_cmix_budget gives it DePAint's environment steps
  return spec;
}

}  // namespace depaint::algo
