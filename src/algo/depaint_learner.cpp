// DePAint as a registered learner: its [depaint] keys, its facts, how it is
// built, starts, is evaluated and how much memory it takes (algo/learner.hpp).
#include <charconv>
#include <memory>
#include <stdexcept>

#include "algo/depaint.hpp"
#include "algo/learner.hpp"
#include "algo/team_policy.hpp"
#include "comm/in_process.hpp"
#include "graph/mixing.hpp"
#include "graph/topology.hpp"

namespace depaint::algo {

namespace {

using env::above;
using env::at_least;
using env::closed;
using env::half_open_above;
using O = DepaintOptions;

double units_of(const std::vector<int>& sizes) {
  double u = 0;
  for (int s : sizes) u += s;
  return u;
}

std::vector<LearnerOption> depaint_keys() {
  const env::OptionRange any{}, unit_open{0.0, 1.0, false, true};
  using Schedule = algo::Schedule;
  const std::vector<std::pair<std::string, Schedule>> schedules{{"constant", Schedule::kConstant},
                                                                {"linear", Schedule::kLinear}};
  return {
      int_option("batch", &O::batch, at_least(1), "B: trajectories per agent per iteration"),
      float_option("eta1", &O::eta1, at_least(0), "primal (policy) learning rate"),
      float_option("eta2", &O::eta2, at_least(0), "dual learning rate"),
      float_option("eta1_init", &O::eta1_init, at_least(0), "primal learning rate of the initialisation step"),
      float_option("critic_lr", &O::critic_lr, at_least(0), "critic learning rate (Adam)"),
      int_option("critic_epochs", &O::critic_epochs, at_least(1),
                 "full-batch Adam steps per iteration for each critic"),
      float_option("beta", &O::beta, half_open_above(0, 1),
                   "momentum of the primal and dual estimators (1: no momentum)"),
      word_option("advantage", &O::advantage, {{"reinforce", Advantage::kReinforce}, {"gae", Advantage::kGae}},
                  "advantage estimator"),
      float_option("gae_lambda", &O::gae_lambda, closed(0, 1), "GAE lambda (advantage = gae)"),
      float_option("omega_min", &O::omega_min, above(0), "lower clip of the importance weight"),
      float_option("omega_max", &O::omega_max, above(0), "upper clip of the importance weight (>= omega_min)"),
      float_option("primal_clip", &O::primal_clip, any, "element-wise clip of the tracked primal step (<= 0: off)"),
      float_option("dual_clip", &O::dual_clip, any, "clip of the tracked dual step (<= 0: off)"),
      bool_option("private_dual", &O::private_dual, "update lambda_i locally, never exchange it"),
      float_option("lambda_init", &O::lambda_init, at_least(0), "initial Lagrange multiplier"),
      float_option("lambda_max", &O::lambda_max, at_least(0),
                   "upper end of the dual set Lambda = [0, lambda_max] (0: unbounded)"),
      float_option("peak_penalty_factor", &O::peak_penalty_factor, at_least(0),
                   "the utilities it learns from use factor x peak_penalty; its figures use peak_penalty"),
      float_option("peak_ramp", &O::peak_ramp, at_least(0),
                   "> 0: it learns from the peak penalty's ramp of this width inside the margin, "
                   "clamp((k + ramp - K)/ramp, 0, 1), not the indicator; its figures keep the indicator"),
      // Beyond the paper (docs/algorithm.md): every default is the paper's DePAint.
      word_option("step_rule", &O::step_rule,
                  {{"sgd", StepRule::kSgd}, {"adam", StepRule::kAdam}, {"natural", StepRule::kNatural}},
                  "primal step along the clipped tracked direction: sgd (the paper's) | adam (each agent's own "
                  "moments) | natural (preconditioned by the agent's own policy Fisher on its batch)"),
      float_option("adam_beta1", &O::adam_beta1, unit_open, "step_rule = adam: first-moment decay"),
      float_option("adam_beta2", &O::adam_beta2, unit_open, "step_rule = adam: second-moment decay"),
      float_option("adam_eps", &O::adam_eps, above(0), "step_rule = adam: added to the root of the second moment"),
      float_option("natural_damping", &O::natural_damping, above(0),
                   "step_rule = natural: damping added to the Fisher's diagonal, (F + damping I) s = g"),
      int_option("natural_cg_iterations", &O::natural_cg_iterations, at_least(1),
                 "step_rule = natural: conjugate-gradient iterations per member and iteration"),
      float_option("natural_kl", &O::natural_kl, at_least(0),
                   "step_rule = natural: trust region, mean KL per state of a step at eta1 (0: step eta1 x s)"),
      word_option("recursive_estimator", &O::recursive_estimator,
                  {{"momentum", Estimator::kMomentum}, {"storm", Estimator::kStorm}, {"page", Estimator::kPage}},
                  "recursive estimator's weight of the fresh estimate: momentum (constant beta, the paper's) | "
                  "storm (min(1, storm_c t^(-2/3)) at iteration t) | page (1 with probability page_probability, "
                  "else 0)"),
      float_option("storm_c", &O::storm_c, above(0), "recursive_estimator = storm: a_t = min(1, storm_c t^(-2/3))"),
      float_option("page_probability", &O::page_probability, half_open_above(0, 1),
                   "recursive_estimator = page: probability that an iteration's estimate is the fresh one alone"),
      word_option("credit", &O::credit, {{"team", Credit::kTeam}, {"own", Credit::kOwn}},
                  "members' blocks of an agent's policy-gradient estimate that carry its advantages: team (every "
                  "member's, the paper's) | own (its own member's only, the others' zero)"),
      bool_option("normalize_advantages", &O::normalize_advantages,
                  "scale A^R and A^C each to mean 0 and standard deviation 1 over the batch"),
      float_option("entropy_coef", &O::entropy_coef, at_least(0),
                   "weight of the policies' entropy gradient added to the primal estimate (0: none)"),
      word_option("eta1_schedule", &O::eta1_schedule, schedules,
                  "eta1 over the run: constant | linear (eta1 x (1 - (t - 1)/T) at iteration t)"),
      word_option("entropy_schedule", &O::entropy_schedule, schedules,
                  "entropy_coef over the run: constant | linear (entropy_coef x (1 - (t - 1)/T) at iteration t)"),
      word_option("eta2_schedule", &O::eta2_schedule, schedules,
                  "eta2 over the run: constant | linear (eta2 x (1 - (t - 1)/T) at iteration t)"),
      word_option(
          "eval_actions", &O::eval_mode_actions, {{"sample", false}, {"mode", true}},
          "actions of the final evaluation (and depaint eval): sample from the policy | mode (its most probable)"),
      bool_option("diagnostics", &O::diagnostics, "append the diag_* columns to metrics.csv (docs/formats.md)"),
      int_option("consensus_error_every", &O::consensus_error_every, at_least(1),
                 "log the consensus error at iterations 0, k, 2k, ... and the last (NaN in between; 1: every one)"),
  };
}

// The dominant buffers of a DePAint run with every agent in this process.
std::vector<MemoryTerm> depaint_memory(const LearnerSettings& s) {
  const O& o = s.options.as<O>();
  const env::TaskShape shape = env::task_shape(s.task);
  const double n = shape.num_agents, sd = shape.state_dim, f = sizeof(float);
  const double h = s.problem.horizon, b = o.batch, samples = b * h;
  const std::vector<int> policy = policy_layer_sizes(shape.state_dim, shape.num_actions),
                         critic = critic_layer_sizes(shape.state_dim);
  const double p = mlp_params(policy), cp = mlp_params(critic);
  // One policy workspace: the activations of every layer but the input (sd + 197 units for the built-in network).
  const double policy_units = units_of(policy), critic_units = units_of(critic) - sd;
  std::vector<MemoryTerm> terms;
  // Every agent holds a copy of the team's parameters (n x P) in ~10 vectors
  // (theta, theta_prev, x, x_next, u, uhat, uhat_prev, ubar, message, mixed).
  terms.push_back({"DePAint parameter vectors (agents x agents x policy parameters x 10 floats)", "env.agents",
                   n * n * p * 10 * f});
  // Per agent: the rollout of every member's state, and per member two policy
  // workspaces (activations and gradients) plus log-probabilities.
  terms.push_back({"DePAint rollouts and policy workspaces (agents x agents x batch x horizon x state floats)",
                   "depaint.batch, horizon, env.agents",
                   n * (samples * n * (sd + 4 * policy_units + 2 * policy.back()) + samples * 16) * f});
  // Per agent: two critics with Adam states, workspaces over (horizon + 1) x batch.
  terms.push_back({"DePAint critics (agents x (batch x (horizon + 1) x state + critic parameters) floats)",
                   "depaint.batch, horizon, env.agents", n * (2 * (b * (h + 1)) * (sd + critic_units) + 7 * cp) * f});
  if (o.step_rule == StepRule::kNatural)  // per agent and member: a workspace, the tangents, probabilities; CG vectors
    terms.push_back({"DePAint natural step (agents x agents x batch x horizon x policy units floats)",
                     "depaint.batch, horizon, env.agents",
                     n * n * (samples * (3 * (policy_units - sd) + sd + 2 * policy.back() + 1) + 5 * p) * f});
  return terms;
}

// theta^0: whatever DePAint starts from for this seed. Built by the learner itself
// rather than repeated here; a tiny batch, a one-step horizon and one thread keep it cheap.
std::vector<std::vector<float>> depaint_initial_team(const LearnerSettings& s) {
  ProblemSettings problem = s.problem;
  problem.horizon = 1;
  problem.threads = 1;
  O options = s.options.as<O>();
  options.batch = 1;
  const int n = env::task_shape(s.task).num_agents;
  const graph::Graph g = graph::dense(n);
  comm::InProcessCommunicator comm(g, graph::metropolis_hastings(g), 1);
  const Depaint learner(problem, options, s.task, comm);
  std::vector<std::vector<float>> team;
  for (int k = 0; k < n; ++k) {
    const auto theta = learner.theta(k);
    team.emplace_back(theta.begin(), theta.end());
  }
  return team;
}

}  // namespace

LearnerSpec depaint_learner_spec() {
  LearnerSpec spec;
  spec.name = "depaint";
  spec.label = "DePAint";
  spec.needs_communicator = true;
  spec.runs_under_mpi = true;
  spec.checkpoints = true;
  spec.link_model = true;
  spec.action_key = "eval_actions";
  spec.options = depaint_keys();
  spec.default_options = [] { return LearnerOptions(O{}); };
  spec.check = [](const LearnerSettings& s) {
    const O& o = s.options.as<O>();
    if (o.omega_max < o.omega_min)
      throw std::invalid_argument("depaint.omega_max = " + shortest_text(o.omega_max) +
                                  " must be >= depaint.omega_min = " + shortest_text(o.omega_min));
    if (o.lambda_max > 0 && o.lambda_init > o.lambda_max)
      throw std::invalid_argument(
          "depaint.lambda_init, depaint.lambda_max: depaint.lambda_init = " + shortest_text(o.lambda_init) +
          " lies above depaint.lambda_max = " + shortest_text(o.lambda_max) + " (the dual set is [0, lambda_max])");
    const O d;
    if (o.step_rule != StepRule::kAdam &&
        (o.adam_beta1 != d.adam_beta1 || o.adam_beta2 != d.adam_beta2 || o.adam_eps != d.adam_eps))
      throw std::invalid_argument(
          "depaint.adam_beta1, depaint.adam_beta2, depaint.adam_eps, depaint.step_rule: "
          "depaint.adam_beta1/adam_beta2/adam_eps are set but depaint.step_rule = \"" +
          std::string(o.step_rule == StepRule::kSgd ? "sgd" : "natural") +
          "\" does not use them; set depaint.step_rule = \"adam\" or leave them at their defaults");
    if (o.step_rule != StepRule::kNatural &&
        (o.natural_damping != d.natural_damping || o.natural_cg_iterations != d.natural_cg_iterations ||
         o.natural_kl != d.natural_kl))
      throw std::invalid_argument(
          "depaint.natural_damping, depaint.natural_cg_iterations, depaint.natural_kl, depaint.step_rule: "
          "depaint.natural_damping/natural_cg_iterations/natural_kl are set but depaint.step_rule is not "
          "\"natural\" and does not use them; set depaint.step_rule = \"natural\" or leave them at their defaults");
    if (o.step_rule == StepRule::kNatural && o.natural_kl > 0 && o.eta1 <= 0)
      throw std::invalid_argument(
          "depaint.eta1, depaint.natural_kl: depaint.natural_kl > 0 scales its steps by "
          "primal rate / depaint.eta1, so depaint.eta1 must be > 0 (got " +
          shortest_text(o.eta1) + ")");
    if (o.recursive_estimator != Estimator::kPage && o.page_probability != d.page_probability)
      throw std::invalid_argument(
          "depaint.page_probability, depaint.recursive_estimator: depaint.page_probability is set but "
          "depaint.recursive_estimator is not \"page\" and does not use it; set depaint.recursive_estimator = "
          "\"page\" or leave it at its default");
    if (o.recursive_estimator == Estimator::kPage && (o.beta != d.beta || o.storm_c != d.storm_c))
      throw std::invalid_argument(
          "depaint.beta, depaint.storm_c, depaint.recursive_estimator: depaint.beta or depaint.storm_c is set but "
          "depaint.recursive_estimator = \"page\" replaces the weight by a coin (1 with probability "
          "depaint.page_probability, else 0); leave them at their defaults");
    if (o.recursive_estimator == Estimator::kMomentum && o.storm_c != d.storm_c)
      throw std::invalid_argument(
          "depaint.storm_c, depaint.recursive_estimator: depaint.storm_c is set but depaint.recursive_estimator = "
          "\"momentum\" does not "
          "use it; set depaint.recursive_estimator = \"storm\" or leave it at its default");
    if (o.recursive_estimator == Estimator::kStorm && o.beta != d.beta)
      throw std::invalid_argument(
          "depaint.beta, depaint.recursive_estimator: depaint.beta is set but depaint.recursive_estimator = \"storm\" "
          "replaces it by "
          "a_t = min(1, storm_c t^(-2/3)); leave depaint.beta at its default or use depaint.recursive_estimator = "
          "\"momentum\"");
  };
  // A linear schedule runs over the run's iterations, so extending the run cannot equal a direct run.
  spec.check_resume = [](const LearnerSettings& own, const LearnerSettings& resumed) {
    const O& o = own.options.as<O>();
    const bool linear = o.eta1_schedule == Schedule::kLinear || o.entropy_schedule == Schedule::kLinear ||
                        o.eta2_schedule == Schedule::kLinear;
    if (linear && resumed.problem.iterations != own.problem.iterations)
      throw std::invalid_argument(
          "iterations, depaint.eta1_schedule/entropy_schedule/eta2_schedule: a linear schedule runs over the run's "
          "iterations (" +
          std::to_string(own.problem.iterations) +
          "), so resuming with iterations = " + std::to_string(resumed.problem.iterations) +
          " would not equal a direct run of that length; resume with the same iterations, or start a new run");
  };
  spec.make = [](const LearnerSettings& s, comm::Communicator* comm) -> std::unique_ptr<Learner> {
    if (comm == nullptr) throw std::logic_error("DePAint needs a communicator");
    return std::make_unique<Depaint>(s.problem, s.options.as<O>(), s.task, *comm);
  };
  spec.member_layer_sizes = [](const LearnerSettings& s) {
    const env::TaskShape shape = env::task_shape(s.task);
    return policy_layer_sizes(shape.state_dim, shape.num_actions);
  };
  spec.initial_team = depaint_initial_team;
  spec.team_policy = [](const LearnerSettings& s, std::span<const std::vector<float>> thetas, ActionRule rule,
                        std::mt19937_64& rng) {
    return depaint_team_policy(s.task, thetas, rule != ActionRule::kSample, rng);
  };
  spec.memory = depaint_memory;
  // n x B x H agent-environment steps: every agent samples its own batch.
  spec.env_steps_per_iteration = [](const LearnerSettings& s) {
    return double(env::task_shape(s.task).num_agents) * s.options.as<O>().batch * s.problem.horizon;
  };
  return spec;
}

}  // namespace depaint::algo
