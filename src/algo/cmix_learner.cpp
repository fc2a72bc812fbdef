// CMIX as a registered learner: its [cmix] keys, its facts, how it is built,
// starts, is evaluated and how much memory it takes (algo/learner.hpp).
#include <memory>
#include <random>

#include "algo/cmix.hpp"
#include "algo/learner.hpp"
#include "algo/team_policy.hpp"

namespace depaint::algo {

namespace {

using env::above;
using env::at_least;
using env::closed;
using env::half_open_above;
using O = CmixOptions;

// Leaf names differ from [depaint]'s so every alias stays unique.
std::vector<LearnerOption> cmix_keys() {
  const env::OptionRange any{};
  return {
      int_option("episodes", &O::episodes, at_least(1), "CMIX: parallel episodes per iteration (DePAint's B)"),
      int_option("updates_per_iteration", &O::updates_per_iteration, at_least(0),
                 "CMIX: gradient updates after each iteration's episodes"),
      int_option("minibatch", &O::minibatch, at_least(1), "CMIX: transitions per gradient update"),
      int_option("buffer_size", &O::buffer_size, at_least(1), "CMIX: replay buffer capacity, transitions"),
      int_option("hidden", &O::hidden, at_least(1), "CMIX: hidden units (ReLU) of each agent Q network"),
      int_option("mixer_embed", &O::mixer_embed, at_least(1), "CMIX: mixer embedding E"),
      int_option("hyper_hidden", &O::hyper_hidden, at_least(1), "CMIX: hidden units of the hyper-networks"),
      word_option("constraints", &O::constraints,
                  {{"per_agent", CmixConstraints::kPerAgent}, {"team", CmixConstraints::kTeam}},
                  "CMIX: reward components: per_agent (K = 1 + n) or team (K = 2, summed utility)"),
      word_option("optimizer", &O::optimizer, {{"rmsprop", CmixOptimizer::kRmsProp}, {"adam", CmixOptimizer::kAdam}},
                  "CMIX: optimizer"),
      float_option("lr", &O::lr, above(0), "CMIX: learning rate"),
      float_option("rms_alpha", &O::rms_alpha, closed(0, 1), "CMIX: RMSprop smoothing constant"),
      float_option("rms_eps", &O::rms_eps, above(0), "CMIX: RMSprop epsilon"),
      float_option("grad_clip", &O::grad_clip, any, "CMIX: clip of the gradient's global L2 norm (<= 0: off)"),
      float_option("discount", &O::discount, half_open_above(0, 1), "CMIX: discount of the TD targets"),
      int_option("target_interval", &O::target_interval, at_least(1),
                 "CMIX: gradient updates between target-network copies"),
      float_option("epsilon_start", &O::epsilon_start, half_open_above(0, 1), "CMIX: initial exploration rate"),
      float_option("epsilon_end", &O::epsilon_end, half_open_above(0, 1), "CMIX: final exploration rate"),
      float_option("epsilon_fraction", &O::epsilon_fraction, closed(0, 1),
                   "CMIX: share of the iterations over which epsilon decays (exponentially)"),
      float_option("td_alpha", &O::td_alpha, closed(0, 1),
                   "CMIX: TD-loss weight where Qtot - y >= 0 (1 where it is negative)"),
      float_option("loss_beta", &O::loss_beta, at_least(0), "CMIX: weight of the gap loss"),
      float_option("peak_weight", &O::peak_weight, at_least(0),
                   "CMIX: P, subtracted from every reward component per peak violation"),
      float_option("delta_tau", &O::delta_tau, closed(0, 1), "CMIX: smoothing of the running reward estimate delta"),
      float_option("delta_init", &O::delta_init, any, "CMIX: initial delta"),
  };
}

std::vector<MemoryTerm> cmix_memory(const LearnerSettings& s) {
  const O& o = s.options.as<O>();
  const env::TaskShape shape = env::task_shape(s.task);
  const double n = shape.num_agents, sd = shape.state_dim, f = sizeof(float), h = s.problem.horizon;
  const double e = o.episodes, hid = o.hidden, k = cmix_num_components(o, shape.num_agents);
  const double hh = o.hyper_hidden, em = o.mixer_embed, mb = o.minibatch;
  const std::vector<int> agent = cmix_agent_layer_sizes(o, shape);
  const double obs = agent.front(), q_out = agent.back();  // o_i and K x |A|
  std::vector<MemoryTerm> terms;
  // Replay: per transition state and next state, every agent's obs and next obs, actions, K rewards.
  terms.push_back({"CMIX replay buffer (buffer_size x (2 x state + 2 x agents x obs + agents + components) floats)",
                   "cmix.buffer_size, env.agents", double(o.buffer_size) * (2 * sd + 2 * n * obs + n + k) * f});
  terms.push_back({"CMIX rollouts (episodes x horizon x agents x state floats)", "cmix.episodes, horizon, env.agents",
                   e * h * n * (sd + obs + 2) * f});
  // Agent network and hyper-networks: parameters x (online, target, gradient, optimiser state) = 4 copies.
  const double agent_p = mlp_params(agent);
  const double hyper_p = k * (sd * hh + hh * n * em + sd * em + sd * hh + hh * em + sd * em + em);
  terms.push_back({"CMIX networks (hidden, hyper_hidden x agents x mixer_embed parameters, 4 copies)",
                   "cmix.hidden, cmix.hyper_hidden, cmix.mixer_embed, env.agents", 4 * (agent_p + hyper_p) * f});
  // Update workspaces: minibatch x 2 (online and target) x agents x activations.
  terms.push_back({"CMIX update workspaces (minibatch x agents x (hidden + hyper outputs) floats)",
                   "cmix.minibatch, cmix.hidden, cmix.hyper_hidden, cmix.mixer_embed, env.agents",
                   2 * mb * (n * (hid + q_out) * 2 + k * (hh * 2 + n * em + 3 * em)) * f});
  return terms;
}

// The agent Q networks as CMIX initialises them for this seed (every copy the same joint parameters).
std::vector<std::vector<float>> cmix_initial_team(const LearnerSettings& s) {
  const env::TaskShape shape = env::task_shape(s.task);
  const CmixModel<float> model(shape, s.options.as<O>());
  std::vector<float> flat(static_cast<std::size_t>(model.num_params()));
  std::mt19937_64 rng(mix_seed(s.problem.seed, 0xc3170));  // Cmix's constructor's stream
  model.init(flat.data(), rng);
  const std::vector<float> agents(flat.begin(), flat.begin() + model.mixer_offset());
  return std::vector<std::vector<float>>(static_cast<std::size_t>(shape.num_agents), agents);
}

}  // namespace

LearnerSpec cmix_learner_spec() {
  LearnerSpec spec;
  spec.name = "cmix";
  spec.label = "CMIX";
  spec.local_observations = true;  // agent i's Q network reads its own slice (env::TaskShape::local_observation)
  spec.options = cmix_keys();
  spec.default_options = [] { return LearnerOptions(O{}); };
  spec.make = [](const LearnerSettings& s, comm::Communicator*) -> std::unique_ptr<Learner> {
    return std::make_unique<Cmix>(s.problem, s.options.as<O>(), s.task);
  };
  spec.member_layer_sizes = [](const LearnerSettings& s) {
    return cmix_agent_layer_sizes(s.options.as<O>(), env::task_shape(s.task));
  };
  spec.initial_team = cmix_initial_team;
  // Greedy whatever the rule: a Q network has no action distribution.
  spec.team_policy = [](const LearnerSettings& s, std::span<const std::vector<float>> thetas, ActionRule,
                        std::mt19937_64& rng) { return cmix_team_policy(s.task, s.options.as<O>(), thetas, 1, rng); };
  spec.memory = cmix_memory;
  spec.member_size_keys = "cmix.hidden, cmix.constraints";
  // E x H joint steps: one centralized batch of episodes.
  spec.env_steps_per_iteration = [](const LearnerSettings& s) {
    return double(s.options.as<O>().episodes) * s.problem.horizon;
  };
  // A sweep's learner comparison gives CMIX DePAint's environment steps (docs/cmix.md).
  spec.budget_of = "depaint";
  return spec;
}

}  // namespace depaint::algo
