// Safe Dec-PG as a registered learner: its [safe_dec_pg] keys, its facts, how it is
// built, starts, is evaluated and how much memory it takes (algo/learner.hpp).
#include <charconv>
#include <memory>
#include <stdexcept>

#include "algo/learner.hpp"
#include "algo/safe_dec_pg.hpp"
#include "algo/team_policy.hpp"

namespace depaint::algo {

namespace {

using env::at_least;
using env::closed;
using O = SafeDecPgOptions;

// Leaf names differ from every other learner's so each --set alias stays unique.
std::vector<LearnerOption> safe_dec_pg_keys() {
  const env::OptionRange any{};
  return {
      int_option("trajectories", &O::trajectories, at_least(1),
                 "Safe Dec-PG: B, trajectories per agent per iteration (DePAint's batch)"),
      float_option("primal_rate", &O::primal_rate, at_least(0), "Safe Dec-PG: eta1, policy step size (ascent)"),
      float_option("dual_rate", &O::dual_rate, at_least(0), "Safe Dec-PG: eta2, multiplier step size (descent)"),
      float_option("dual_perturbation", &O::dual_perturbation, at_least(0),
                   "Safe Dec-PG: delta of the dual's quadratic perturbation (delta/2) lambda^2 (0: none)"),
      float_option("value_rate", &O::value_rate, at_least(0), "Safe Dec-PG: critic learning rate (Adam)"),
      int_option("value_epochs", &O::value_epochs, at_least(1),
                 "Safe Dec-PG: full-batch Adam steps per iteration for each critic"),
      word_option("estimator", &O::estimator, {{"reinforce", Advantage::kReinforce}, {"gae", Advantage::kGae}},
                  "Safe Dec-PG: advantage estimator"),
      float_option("trace_decay", &O::trace_decay, closed(0, 1), "Safe Dec-PG: GAE lambda (estimator = gae)"),
      float_option("step_clip", &O::step_clip, any,
                   "Safe Dec-PG: element-wise clip of the tracked primal step (<= 0: off)"),
      float_option("dual_step_clip", &O::dual_step_clip, any, "Safe Dec-PG: clip of the tracked dual step (<= 0: off)"),
      float_option("multiplier_init", &O::multiplier_init, at_least(0), "Safe Dec-PG: initial Lagrange multiplier"),
      float_option("multiplier_max", &O::multiplier_max, at_least(0),
                   "Safe Dec-PG: upper end of the dual set [0, multiplier_max] (0: unbounded)"),
      bool_option("fold_peak", &O::fold_peak,
                  "Safe Dec-PG: learn from C - M 1[K < k] as DePAint does (false: from C, the paper's problem)"),
      word_option("eval_rule", &O::eval_mode_actions, {{"sample", false}, {"mode", true}},
                  "Safe Dec-PG: actions of the final evaluation (and eval): sample | mode (most probable)"),
  };
}

// The same settings as the engine's (DePAint's) learner sees them.
LearnerSettings engine_settings(const LearnerSettings& s) {
  LearnerSettings e = s;
  e.algorithm = "depaint";
  e.options = LearnerOptions(safe_dec_pg_engine_options(s.options.as<O>()));
  return e;
}

}  // namespace

LearnerSpec safe_dec_pg_learner_spec() {
  LearnerSpec spec;
  spec.name = "safe_dec_pg";
  spec.label = "Safe Dec-PG";
  spec.needs_communicator = true;
  spec.runs_under_mpi = true;
  spec.checkpoints = true;
  spec.action_key = "eval_rule";
  spec.options = safe_dec_pg_keys();
  spec.default_options = [] { return LearnerOptions(O{}); };
  spec.check = [](const LearnerSettings& s) {
    const O& o = s.options.as<O>();
    if (o.multiplier_max > 0 && o.multiplier_init > o.multiplier_max)
      throw std::invalid_argument(
          "safe_dec_pg.multiplier_init, safe_dec_pg.multiplier_max: safe_dec_pg.multiplier_init = " +
          shortest_text(o.multiplier_init) + " lies above safe_dec_pg.multiplier_max = " +
          shortest_text(o.multiplier_max) + " (the dual set is [0, multiplier_max])");
  };
  spec.make = [](const LearnerSettings& s, comm::Communicator* comm) -> std::unique_ptr<Learner> {
    if (comm == nullptr) throw std::logic_error("Safe Dec-PG needs a communicator");
    return std::make_unique<SafeDecPg>(s.problem, s.options.as<O>(), s.task, *comm);
  };
  // The engine's network, theta^0, saved-team execution and buffers are DePAint's for the same settings.
  spec.member_layer_sizes = [](const LearnerSettings& s) {
    const env::TaskShape shape = env::task_shape(s.task);
    return policy_layer_sizes(shape.state_dim, shape.num_actions);
  };
  spec.initial_team = [](const LearnerSettings& s) { return find_learner("depaint").initial_team(engine_settings(s)); };
  spec.team_policy = [](const LearnerSettings& s, std::span<const std::vector<float>> thetas, ActionRule rule,
                        std::mt19937_64& rng) {
    return depaint_team_policy(s.task, thetas, rule != ActionRule::kSample, rng);
  };
  spec.memory = [](const LearnerSettings& s) {
    std::vector<MemoryTerm> terms = find_learner("depaint").memory(engine_settings(s));
    for (auto& t : terms) {
      if (t.what.rfind("DePAint ", 0) == 0) t.what = "Safe Dec-PG " + t.what.substr(8);
      if (const auto at = t.keys.find("depaint.batch"); at != std::string::npos)
        t.keys.replace(at, 13, "safe_dec_pg.trajectories");
    }
    return terms;
  };
  // n x B x H agent-environment steps: every agent samples its own batch, as DePAint's.
  spec.env_steps_per_iteration = [](const LearnerSettings& s) {
    return double(env::task_shape(s.task).num_agents) * s.options.as<O>().trajectories * s.problem.horizon;
  };
  return spec;
}

}  // namespace depaint::algo
