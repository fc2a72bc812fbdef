#include "io/config.hpp"

#include <gtest/gtest.h>

#include "env/registry.hpp"
#include "support/learner_options.hpp"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

using depaint::test::cmix_of;
using depaint::test::depaint_of;
namespace {

using depaint::io::ConfigError;
using depaint::io::parse_config;
using depaint::io::RunConfig;

// Field-by-field equality: RunConfig has no operator== and adding one would touch other rooms.
// Every field of every options struct (RunConfig, ProblemSettings, DepaintOptions,
// CmixOptions) is compared; a struct that grows a field must grow its line here
// (the sizeof checks below fail until it does).
void expect_same_depaint(const depaint::algo::DepaintOptions& x, const depaint::algo::DepaintOptions& y) {
  EXPECT_EQ(x.batch, y.batch);
  EXPECT_EQ(x.eta1, y.eta1);
  EXPECT_EQ(x.eta2, y.eta2);
  EXPECT_EQ(x.eta1_init, y.eta1_init);
  EXPECT_EQ(x.critic_lr, y.critic_lr);
  EXPECT_EQ(x.critic_epochs, y.critic_epochs);
  EXPECT_EQ(x.beta, y.beta);
  EXPECT_EQ(x.advantage, y.advantage);
  EXPECT_EQ(x.gae_lambda, y.gae_lambda);
  EXPECT_EQ(x.omega_min, y.omega_min);
  EXPECT_EQ(x.omega_max, y.omega_max);
  EXPECT_EQ(x.primal_clip, y.primal_clip);
  EXPECT_EQ(x.dual_clip, y.dual_clip);
  EXPECT_EQ(x.private_dual, y.private_dual);
  EXPECT_EQ(x.lambda_init, y.lambda_init);
  EXPECT_EQ(x.lambda_max, y.lambda_max);
  EXPECT_EQ(x.step_rule, y.step_rule);
  EXPECT_EQ(x.adam_beta1, y.adam_beta1);
  EXPECT_EQ(x.adam_beta2, y.adam_beta2);
  EXPECT_EQ(x.adam_eps, y.adam_eps);
  EXPECT_EQ(x.natural_damping, y.natural_damping);
  EXPECT_EQ(x.natural_cg_iterations, y.natural_cg_iterations);
  EXPECT_EQ(x.natural_kl, y.natural_kl);
  EXPECT_EQ(x.recursive_estimator, y.recursive_estimator);
  EXPECT_EQ(x.storm_c, y.storm_c);
  EXPECT_EQ(x.page_probability, y.page_probability);
  EXPECT_EQ(x.credit, y.credit);
  EXPECT_EQ(x.normalize_advantages, y.normalize_advantages);
  EXPECT_EQ(x.entropy_coef, y.entropy_coef);
  EXPECT_EQ(x.eta1_schedule, y.eta1_schedule);
  EXPECT_EQ(x.entropy_schedule, y.entropy_schedule);
  EXPECT_EQ(x.eta2_schedule, y.eta2_schedule);
  EXPECT_EQ(x.peak_penalty_factor, y.peak_penalty_factor);
  EXPECT_EQ(x.peak_ramp, y.peak_ramp);
  EXPECT_EQ(x.eval_mode_actions, y.eval_mode_actions);
  EXPECT_EQ(x.diagnostics, y.diagnostics);
  EXPECT_EQ(x.consensus_error_every, y.consensus_error_every);
}

void expect_same_cmix(const depaint::algo::CmixOptions& x, const depaint::algo::CmixOptions& y) {
  EXPECT_EQ(x.episodes, y.episodes);
  EXPECT_EQ(x.updates_per_iteration, y.updates_per_iteration);
  EXPECT_EQ(x.minibatch, y.minibatch);
  EXPECT_EQ(x.buffer_size, y.buffer_size);
  EXPECT_EQ(x.hidden, y.hidden);
  EXPECT_EQ(x.mixer_embed, y.mixer_embed);
  EXPECT_EQ(x.hyper_hidden, y.hyper_hidden);
  EXPECT_EQ(x.constraints, y.constraints);
  EXPECT_EQ(x.optimizer, y.optimizer);
  EXPECT_EQ(x.lr, y.lr);
  EXPECT_EQ(x.rms_alpha, y.rms_alpha);
  EXPECT_EQ(x.rms_eps, y.rms_eps);
  EXPECT_EQ(x.grad_clip, y.grad_clip);
  EXPECT_EQ(x.discount, y.discount);
  EXPECT_EQ(x.target_interval, y.target_interval);
  EXPECT_EQ(x.epsilon_start, y.epsilon_start);
  EXPECT_EQ(x.epsilon_end, y.epsilon_end);
  EXPECT_EQ(x.epsilon_fraction, y.epsilon_fraction);
  EXPECT_EQ(x.td_alpha, y.td_alpha);
  EXPECT_EQ(x.loss_beta, y.loss_beta);
  EXPECT_EQ(x.peak_weight, y.peak_weight);
  EXPECT_EQ(x.delta_tau, y.delta_tau);
  EXPECT_EQ(x.delta_init, y.delta_init);
}

// A new field without its line above: these sizes change and the check fails (x86-64 layouts).
static_assert(sizeof(depaint::algo::ProblemSettings) == 40, "compare the new ProblemSettings field in expect_same");
static_assert(sizeof(depaint::algo::DepaintOptions) == 264, "compare the new DepaintOptions field in expect_same");
static_assert(sizeof(depaint::algo::CmixOptions) == 152, "compare the new CmixOptions field in expect_same");

void expect_same(const RunConfig& a, const RunConfig& b) {
  EXPECT_EQ(a.algorithm, b.algorithm);
  EXPECT_EQ(a.topology, b.topology);
  EXPECT_EQ(a.backend, b.backend);
  EXPECT_EQ(a.comm_timeout_seconds, b.comm_timeout_seconds);
  EXPECT_EQ(a.comm_spin_seconds, b.comm_spin_seconds);
  EXPECT_EQ(a.link_drop_rate, b.link_drop_rate);
  EXPECT_EQ(a.link_delay, b.link_delay);
  EXPECT_EQ(a.link_delay_seconds, b.link_delay_seconds);
  EXPECT_EQ(a.straggler_rate, b.straggler_rate);
  EXPECT_EQ(a.straggler_count, b.straggler_count);
  EXPECT_EQ(a.edge_down_rate, b.edge_down_rate);
  EXPECT_EQ(a.lossy_tracking, b.lossy_tracking);
  EXPECT_EQ(a.mpi_mode, b.mpi_mode);
  EXPECT_EQ(a.async_max_staleness, b.async_max_staleness);
  EXPECT_EQ(a.checkpoint_every, b.checkpoint_every);
  EXPECT_EQ(a.checkpoint_keep, b.checkpoint_keep);
  EXPECT_EQ(a.eval_episodes, b.eval_episodes);
  EXPECT_EQ(a.task.name, b.task.name);
  // Options with the task's defaults filled in (a hand-built config holds only what it sets).
  // Doubles compared with ==: the round trip must be exact, not approximate.
  const auto& task = depaint::env::find_task(a.task.name);
  EXPECT_TRUE(task.complete(a.task.options) == task.complete(b.task.options));
  const auto &p = a.problem, &q = b.problem;
  EXPECT_EQ(p.iterations, q.iterations);
  EXPECT_EQ(p.horizon, q.horizon);
  EXPECT_EQ(p.gamma, q.gamma);
  EXPECT_EQ(p.peak_penalty, q.peak_penalty);
  EXPECT_EQ(p.seed, q.seed);
  EXPECT_EQ(p.threads, q.threads);
  if (a.algorithm != b.algorithm) return;
  if (a.algorithm == "depaint")
    expect_same_depaint(depaint_of(a), depaint_of(b));
  else if (a.algorithm == "cmix")
    expect_same_cmix(cmix_of(a), cmix_of(b));
  // Any learner (a registered one too): every key of its section reads the same.
  for (const auto& o : a.learner_spec().options) EXPECT_EQ(o.get(a.learner), o.get(b.learner)) << o.key;
}

// The message of the ConfigError thrown by `f` (fails the test if none is thrown).
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no ConfigError thrown";
  return "";
}

std::string set_error(const std::string& override_text) {
  return error_of([&] { parse_config("", "test.toml", {override_text}); });
}

std::string text_error(const std::string& toml) {
  return error_of([&] { parse_config(toml, "test.toml", {}); });
}

#define EXPECT_CONTAINS(haystack, needle) EXPECT_NE((haystack).find(needle), std::string::npos) << (haystack)

TEST(Config, DefaultsAreThePapers) {
  const RunConfig c = parse_config("", "empty", {});
  EXPECT_EQ(c.algorithm, "depaint");
  EXPECT_EQ(c.topology, "ring");
  EXPECT_EQ(c.backend, "in_process");
  EXPECT_EQ(c.task.name, "cooperative_navigation");
  EXPECT_EQ(c.task.options.integer("agents"), 3);
  EXPECT_EQ(c.task.options.number("average_threshold"), 10.0);  // paper's c_i (reference code: 20)
  EXPECT_EQ(c.task.options.number("peak_threshold"), 0.0);
  EXPECT_EQ(c.task.options.number("box"), 1.0);
  EXPECT_EQ(c.problem.gamma, 0.99);
  EXPECT_EQ(depaint_of(c).eta1, 3e-4);
  EXPECT_EQ(depaint_of(c).eta2, 1e-3);
  EXPECT_EQ(depaint_of(c).critic_lr, 1e-3);
  EXPECT_EQ(depaint_of(c).beta, 0.2);
  EXPECT_EQ(c.problem.iterations, 2000);
  EXPECT_EQ(c.problem.horizon, 20);
  EXPECT_EQ(depaint_of(c).batch, 10);
  EXPECT_EQ(depaint_of(c).eta1_init, 3e-5);
  EXPECT_EQ(depaint_of(c).gae_lambda, 0.95);
  EXPECT_EQ(depaint_of(c).primal_clip, 1.0);  // measured choice, not the reference code's 10 (docs/algorithm.md)
  EXPECT_EQ(depaint_of(c).dual_clip, 100.0);
  EXPECT_EQ(depaint_of(c).advantage, depaint::algo::Advantage::kReinforce);
  EXPECT_FALSE(depaint_of(c).private_dual);
  EXPECT_EQ(c.problem.seed, 0u);
  // And the same as a default-constructed struct, so the parser adds no defaults of its own.
  expect_same(c, RunConfig{});
  expect_same(depaint::io::load_config("", {}), RunConfig{});
}

TEST(Config, ShortAliasesInSet) {
  const RunConfig c =
      parse_config("", "t", {"iterations=2000", "seed=3", "agents=5", "topology=dense", "beta=1", "private_dual=true"});
  EXPECT_EQ(c.problem.iterations, 2000);
  EXPECT_EQ(c.problem.seed, 3u);
  EXPECT_EQ(c.task.options.integer("agents"), 5);
  EXPECT_EQ(c.topology, "dense");
  EXPECT_EQ(depaint_of(c).beta, 1.0);  // integer promoted for a float key
  EXPECT_TRUE(depaint_of(c).private_dual);
}

TEST(Config, FullKeysAndQuotedStringsInSet) {
  const RunConfig c =
      parse_config("", "t",
                   {"depaint.batch=7", "env.name=predator_prey", "depaint.advantage=\"gae\"", " horizon = 25 ",
                    "topology=file:graphs/my ring.txt", "eta1=1e-4", "depaint.credit=\"own\""});
  EXPECT_EQ(depaint_of(c).batch, 7);
  EXPECT_EQ(depaint_of(c).credit, depaint::algo::Credit::kOwn);
  EXPECT_EQ(c.task.name, "predator_prey");
  EXPECT_EQ(depaint_of(c).advantage, depaint::algo::Advantage::kGae);
  EXPECT_EQ(c.problem.horizon, 25);
  EXPECT_EQ(c.topology, "file:graphs/my ring.txt");
  EXPECT_EQ(depaint_of(c).eta1, 1e-4);
}

TEST(Config, EveryKeyHasAUniqueAliasOrIsTopLevel) {
  const auto ref = depaint::io::config_reference();
  std::set<std::string> names;
  RunConfig defaults;
  for (const auto& k : ref) {
    EXPECT_TRUE(names.insert(k.key).second) << k.key;
    if (k.key.find('.') != std::string::npos) {
      const std::string last = k.key.substr(k.key.rfind('.') + 1);
      if (k.alias.empty()) {
        // Only a learner's key whose leaf another key shares goes without an alias
        // (MAPPO-L and IPPO-L share theirs; docs/config.md): it is written in full.
        EXPECT_NE(k.key.rfind("env.", 0), 0u) << k.key;
        EXPECT_GT(std::count_if(ref.begin(), ref.end(),
                                [&](const auto& o) { return o.key.substr(o.key.rfind('.') + 1) == last; }),
                  1)
            << k.key;
      } else {
        EXPECT_TRUE(names.insert(k.alias).second) << k.alias;
        EXPECT_EQ(last, k.alias);
      }
    }
    EXPECT_FALSE(k.type.empty()) << k.key;
    EXPECT_FALSE(k.meaning.empty()) << k.key;
    // Setting a key to its documented default changes nothing (a task's key, for its first task).
    const std::string leaf = k.key.substr(k.key.rfind('.') + 1);
    const auto owners = depaint::env::tasks_with_option(leaf);
    RunConfig expected = defaults;
    std::vector<std::string> sets{k.key + "=" + k.default_value};
    if (k.key.rfind("env.", 0) == 0 && k.key != "env.name") {
      ASSERT_FALSE(owners.empty()) << k.key;
      expected.task.name = owners.front();
      sets.insert(sets.begin(), "env.name=" + owners.front());
    }
    if (const std::string section = k.key.substr(0, k.key.find('.'));
        k.key.find('.') != std::string::npos && section != "env" && section != expected.algorithm) {
      expected.choose_learner(section);  // a learner's key, for that learner
      sets.insert(sets.begin(), "algorithm=" + section);
    }
    expect_same(parse_config("", "t", sets), expected);
  }
  // 9: the network keys (docs/mpi.md); 10: issue 13's [depaint] options; 24: the [cmix] section;
  // 14: [safe_dec_pg]; 2 x 17: [mappo_lagrangian] and [ippo_lagrangian]; 5: multi_goal's own keys and reward_mode;
  // 1: [depaint] consensus_error_every (issue 27); 5: issue 24's natural-gradient and STORM keys;
  // 2: issue 24's page_probability and eta2_schedule; 2: issue 24's env.observe_velocity and
  // env.observe_nearest_agent; 2: issue 24's depaint.peak_penalty_factor and peak_ramp; 1: issue 24's
  // depaint.credit. (39 top-level keys: comm_spin_seconds, issue 27, is the 39th.)
  EXPECT_EQ(ref.size(), 39u + 9u + 10u + 24u + 14u + 2u * 17u + 5u + 1u + 5u + 2u + 2u + 2u + 1u);
}

TEST(Config, TeamSizeTablesApplyAtTheirSizeOnly) {
  const std::string file =
      "[env]\nagents = 3\n[depaint]\nlambda_max = 2.0\nbatch = 4\n"
      "[team_size.5]\ndepaint.lambda_max = 10.0\neval_episodes = 7\n[team_size.3.env]\nbox = 1.5\n";
  const RunConfig three = parse_config(file, "f.toml", {});
  EXPECT_EQ(depaint_of(three).lambda_max, 2.0);
  EXPECT_EQ(three.eval_episodes, 100);
  EXPECT_EQ(three.task.options.number("box"), 1.5);
  const RunConfig five = parse_config(file, "f.toml", {"agents=5"});
  EXPECT_EQ(depaint_of(five).lambda_max, 10.0);
  EXPECT_EQ(depaint_of(five).batch, 4);  // the keys without a size stay
  EXPECT_EQ(five.eval_episodes, 7);
  EXPECT_EQ(five.task.options.number("box"), 1.0);
  // --set without a size comes after the file and wins; in a file the sized value wins
  // wherever the two stand.
  EXPECT_EQ(depaint_of(parse_config(file, "f.toml", {"agents=5", "lambda_max=3"})).lambda_max, 3.0);
  EXPECT_EQ(depaint_of(parse_config("[team_size.5]\ndepaint.lambda_max = 10.0\n[depaint]\nlambda_max = 4.0\n"
                                    "[env]\nagents = 5\n",
                                    "f.toml", {}))
                .lambda_max,
            10.0);
  EXPECT_EQ(parse_config("topology = \"dense\"\n[team_size.3]\ntopology = \"ring\"\n", "f.toml", {}).topology, "ring");
  // --set takes sizes too, and the last value for a size wins.
  EXPECT_EQ(depaint_of(parse_config(file, "f.toml", {"team_size.5.lambda_max=6", "agents=5"})).lambda_max, 6.0);
  EXPECT_EQ(depaint_of(parse_config(file, "f.toml", {"team_size.3.lambda_max=6"})).lambda_max, 6.0);
  // The team size is the task's number of agents, whatever decides it.
  const RunConfig pp = parse_config(
      "[env]\nname = \"predator_prey\"\npredators = 2\nprey = 1\n"
      "[team_size.3]\ndepaint.beta = 0.5\n",
      "f.toml", {});
  EXPECT_EQ(depaint_of(pp).beta, 0.5);
}

TEST(Config, TeamSizeErrorsNameTheKey) {
  EXPECT_CONTAINS(
      set_error("team_size.x.lambda_max=4"),
      "--set team_size.x.lambda_max=4: expected a team size (a whole number of agents, at least 1), got \"x\"");
  EXPECT_CONTAINS(set_error("team_size.0.lambda_max=4"), "got \"0\"");
  EXPECT_CONTAINS(set_error("team_size.5=4"), "expected team_size.N.key=value");
  EXPECT_CONTAINS(set_error("team_size.5.lambda_mx=4"), "unknown key lambda_mx");
  EXPECT_CONTAINS(set_error("team_size.5.algorithm=\"cmix\""),
                  "algorithm cannot depend on the team size (team_size.5)");
  EXPECT_CONTAINS(set_error("team_size.3.env.agents=4"), "env.agents for team_size.3 changes the team size (to 4)");
  EXPECT_CONTAINS(set_error("team_size.3.lambda_max=-1"), "lambda_max");
  // Another learner's key is refused at any size, as without one.
  EXPECT_CONTAINS(error_of([] { parse_config("[team_size.9]\ndepaint.beta = 0.5\n", "f.toml", {"algorithm=cmix"}); }),
                  "f.toml:2: depaint.beta belongs to algorithm = \"depaint\", not \"cmix\"");
  EXPECT_CONTAINS(text_error("[team_size.5]\nbeta = 0.5\n"), "test.toml:2: team_size.5: unknown key beta");
  EXPECT_CONTAINS(text_error("team_size = 3\n"), "team_size: expected tables [team_size.N], got");
  EXPECT_CONTAINS(text_error("[team_size]\nfive = { }\n"), "team_size.five: expected a team size");
  EXPECT_CONTAINS(text_error("[team_size]\n5 = 1\n"), "team_size.5: expected a table ([team_size.5]), got");
}

TEST(Config, SetOverridesTheFile) {
  const RunConfig c = parse_config("[depaint]\nbeta = 0.5\n", "f.toml", {"beta=0.7"});
  EXPECT_EQ(depaint_of(c).beta, 0.7);
}

TEST(Config, FileSectionsAndDottedKeys) {
  const RunConfig c = parse_config(
      "seed = 11\niterations = 5\nthreads = 2\neval_episodes = 3\ntopology = \"bipartite\"\n"
      "[env]\nname = \"predator_prey\"\npredators = 3\nprey = 2\nscripted_prey = true\n"
      "[depaint]\nomega_min = 0.5\nomega_max = 2\n",
      "f.toml", {});
  EXPECT_EQ(c.problem.seed, 11u);
  EXPECT_EQ(c.problem.iterations, 5);
  EXPECT_EQ(c.problem.threads, 2);
  EXPECT_EQ(c.eval_episodes, 3);
  EXPECT_EQ(c.topology, "bipartite");
  EXPECT_EQ(c.task.name, "predator_prey");
  EXPECT_EQ(c.task.options.integer("predators"), 3);
  EXPECT_EQ(c.task.options.integer("prey"), 2);
  EXPECT_TRUE(c.task.options.boolean("scripted_prey"));
  EXPECT_EQ(depaint_of(c).omega_min, 0.5);
  EXPECT_EQ(depaint_of(c).omega_max, 2.0);
  // TOML's own dotted-key syntax reaches the same place.
  EXPECT_EQ(parse_config("depaint.batch = 9\n", "f.toml", {}).options<depaint::algo::DepaintOptions>().batch, 9);
  // The problem's keys are top level; a learner's section, where files before
  // ProblemSettings had them, still reads them.
  EXPECT_EQ(parse_config("horizon = 9\n", "f.toml", {}).problem.horizon, 9);
  EXPECT_EQ(parse_config("depaint.horizon = 9\n", "f.toml", {}).problem.horizon, 9);
  EXPECT_EQ(parse_config("algorithm = \"cmix\"\n[depaint]\ngamma = 0.5\n", "f.toml", {}).problem.gamma, 0.5);
  EXPECT_EQ(parse_config("", "t", {"depaint.peak_penalty=2"}).problem.peak_penalty, 2.0);
}

TEST(Config, UnknownKeyIsNamedWithSuggestion) {
  std::string e = set_error("betta=0.3");
  EXPECT_CONTAINS(e, "betta");
  EXPECT_CONTAINS(e, "depaint.beta");
  e = text_error("[depaint]\nhorizn = 3\n");
  EXPECT_CONTAINS(e, "depaint.horizn");
  EXPECT_CONTAINS(e, "did you mean horizon?");
  EXPECT_CONTAINS(e, "test.toml:2");
  // A leaf in the wrong section: only the canonical place is accepted in a file.
  e = text_error("beta = 0.3\n");
  EXPECT_CONTAINS(e, "unknown key beta");
  EXPECT_CONTAINS(e, "did you mean depaint.beta");
  e = text_error("[foo]\nx = 1\n");
  EXPECT_CONTAINS(e, "foo");
  e = set_error("zzzzzzzzzz=1");
  EXPECT_CONTAINS(e, "unknown key zzzzzzzzzz");
  EXPECT_EQ(e.find("did you mean"), std::string::npos);
}

TEST(Config, WrongTypes) {
  std::string e = set_error("beta=x");
  EXPECT_CONTAINS(e, "depaint.beta: expected a number, got string \"x\"");
  e = set_error("batch=2.5");
  EXPECT_CONTAINS(e, "depaint.batch: expected an integer, got float 2.5");
  e = set_error("iterations=10.0");  // a float is never an integer
  EXPECT_CONTAINS(e, "iterations: expected an integer");
  e = set_error("private_dual=1");
  EXPECT_CONTAINS(e, "depaint.private_dual: expected a boolean");
  e = set_error("topology=3");
  EXPECT_CONTAINS(e, "topology: expected a string, got integer 3");
  e = text_error("[env]\nagents = \"five\"\n");
  EXPECT_CONTAINS(e, "env.agents: expected an integer, got string \"five\"");
  EXPECT_CONTAINS(e, "test.toml:2");
  e = text_error("env = 3\n");
  EXPECT_CONTAINS(e, "env: expected a table");
}

TEST(Config, OutOfRange) {
  struct Case {
    const char* set;
    const char* message;
  };
  const Case cases[] = {
      {"beta=0", "depaint.beta = 0 is out of range (0, 1]"},
      {"beta=1.5", "depaint.beta = 1.5 is out of range (0, 1]"},
      {"agents=1", "env.agents = 1 is out of range [2, 100000]"},
      {"horizon=0", "horizon = 0 is out of range [1, inf)"},
      {"batch=0", "depaint.batch = 0 is out of range [1, inf)"},
      {"batch=-1", "depaint.batch = -1 is out of range [1, inf)"},
      {"eta1=-1e-3", "depaint.eta1 = -0.001 is out of range [0, inf)"},
      {"eta2=-1", "depaint.eta2 = -1 is out of range [0, inf)"},
      {"critic_lr=-0.5", "depaint.critic_lr = -0.5 is out of range [0, inf)"},
      {"gamma=0", "gamma = 0 is out of range (0, 1]"},
      {"gae_lambda=1.1", "depaint.gae_lambda = 1.1 is out of range [0, 1]"},
      {"seed=-1", "seed = -1 is out of range [0, inf)"},
      {"iterations=0", "iterations = 0 is out of range [1, inf)"},
      {"threads=-2", "threads = -2 is out of range [0, inf)"},
      {"eval_episodes=0", "eval_episodes = 0 is out of range [1, inf)"},
      {"box=0", "env.box = 0 is out of range (0, inf)"},
      {"omega_min=0", "depaint.omega_min = 0 is out of range (0, inf)"},
      {"critic_epochs=0", "depaint.critic_epochs = 0 is out of range [1, inf)"},
      {"peak_penalty=-1", "peak_penalty = -1 is out of range [0, inf)"},
      {"lambda_init=-0.1", "depaint.lambda_init = -0.1 is out of range [0, inf)"},
      {"eta1_init=-1", "depaint.eta1_init = -1 is out of range [0, inf)"},
  };
  for (const auto& c : cases) EXPECT_CONTAINS(set_error(c.set), c.message);
  EXPECT_CONTAINS(set_error("horizon=3000000000"), "too large");
  EXPECT_CONTAINS(set_error("beta=nan"), "not finite");
  EXPECT_CONTAINS(error_of([] {
                    parse_config("", "t", {"omega_min=3", "omega_max=2"});
                  }),
                  "depaint.omega_max = 2 must be >= depaint.omega_min = 3");
  const auto pp_error = [](const std::string& set) {
    return error_of([&] { parse_config("", "t", {"name=predator_prey", set}); });
  };
  EXPECT_CONTAINS(pp_error("predators=0"), "env.predators = 0 is out of range [1, 100000] for predator_prey");
  EXPECT_CONTAINS(pp_error("prey=-1"), "env.prey = -1 is out of range [1, 100000] for predator_prey");
  EXPECT_CONTAINS(pp_error("pursuit_shaping=-1"), "env.pursuit_shaping = -1 is out of range [0, inf)");
  // The pursuit settings are refused where they would change nothing or leave no room.
  EXPECT_CONTAINS(error_of([] { parse_config("", "t", {"pursuit_shaping=1"}); }),
                  "env.pursuit_shaping belongs to predator_prey, not cooperative_navigation");
  EXPECT_CONTAINS(error_of([] {
                    parse_config("", "t", {"name=predator_prey", "scripted_prey=true", "scripted_prey_inset=1"});
                  }),
                  "env.scripted_prey_inset = 1 must be < env.box = 1");
  EXPECT_CONTAINS(error_of([] {
                    parse_config("", "t", {"name=predator_prey", "scripted_prey_inset=0.3"});
                  }),
                  "env.scripted_prey_inset = 0.3 only applies to scripted prey");
  EXPECT_NO_THROW(parse_config("", "t", {"name=predator_prey", "scripted_prey=true", "scripted_prey_inset=0.3"}));
  EXPECT_CONTAINS(text_error("[depaint]\nbeta = 1.5\n"), "test.toml:2: depaint.beta = 1.5 is out of range (0, 1]");
}

TEST(Config, BadChoices) {
  EXPECT_CONTAINS(set_error("topology=star"), "topology: unknown topology \"star\"");
  EXPECT_CONTAINS(set_error("topology=file:"), "file: needs a path");
  EXPECT_CONTAINS(set_error("advantage=ppo"), "depaint.advantage: unknown value \"ppo\"; expected reinforce | gae");
  EXPECT_CONTAINS(set_error("name=simple_spread"), "env.name: unknown value \"simple_spread\"");
  EXPECT_CONTAINS(set_error("backend=tcp"), "backend: unknown value \"tcp\"");
  EXPECT_CONTAINS(set_error("algorithm=ppo"), "algorithm: unknown value \"ppo\"");
}

TEST(Config, MalformedSet) {
  EXPECT_CONTAINS(set_error("beta"), "--set beta: expected key=value");
  EXPECT_CONTAINS(set_error("=3"), "expected key=value");
  // An empty value is a string, so a number key rejects it by name.
  EXPECT_CONTAINS(set_error("beta="), "depaint.beta: expected a number, got string \"\"");
}

TEST(Config, TomlSyntaxErrorNamesFileAndLine) {
  const std::string e = text_error("seed = 1\n[depaint\nbeta = 0.3\n");
  EXPECT_CONTAINS(e, "test.toml:2");
  EXPECT_CONTAINS(e, "TOML syntax error");
  // Duplicate keys are a TOML error too.
  EXPECT_CONTAINS(text_error("seed = 1\nseed = 2\n"), "test.toml:2");
}

TEST(Config, MissingFileNamesThePath) {
  const std::string e = error_of([] { depaint::io::load_config("/nonexistent/dir/run.toml", {}); });
  EXPECT_CONTAINS(e, "/nonexistent/dir/run.toml");
}

TEST(Config, LoadFromFile) {
  const auto path = std::filesystem::temp_directory_path() / "depaint_io_config_test.toml";
  {
    std::ofstream out(path);
    out << "topology = \"dense\"\n[depaint]\nhorizon = 7\n";
  }
  const RunConfig c = depaint::io::load_config(path.string(), {"agents=4"});
  EXPECT_EQ(c.topology, "dense");
  EXPECT_EQ(c.problem.horizon, 7);
  EXPECT_EQ(c.task.options.integer("agents"), 4);
  // Errors in a file name the file.
  {
    std::ofstream out(path);
    out << "[depaint]\nbeta = 2\n";
  }
  EXPECT_CONTAINS(error_of([&] { depaint::io::load_config(path.string(), {}); }), path.string() + ":2");
  std::filesystem::remove(path);
}

TEST(Config, RoundTripDefaults) {
  const RunConfig defaults;
  expect_same(parse_config(depaint::io::to_toml(defaults), "roundtrip", {}), defaults);
}

TEST(Config, RoundTripEveryFieldChanged) {
  RunConfig c;
  c.topology = "matrix:/tmp/w \"quoted\".txt";  // quoting and escaping survive
  c.eval_episodes = 17;
  c.comm_timeout_seconds = 2.5;
  c.comm_spin_seconds = 0.25;
  c.checkpoint_every = 7;
  c.checkpoint_keep = 0;
  c.task.name = "predator_prey";
  c.task.set("predators", 3).set("prey", 2).set("scripted_prey", true).set("scripted_prey_inset", 0.1);
  c.task.set("pursuit_shaping", 0.7);
  c.task.set("box", 1.0 / 3.0);  // needs all 17 digits
  c.task.set("average_threshold", -2.5e-7).set("peak_threshold", 0.1);
  auto& d = depaint_of(c);
  c.problem.iterations = 123;
  d.batch = 4;
  c.problem.horizon = 31;
  c.problem.gamma = 0.95;
  d.eta1 = 1e-300;
  d.eta2 = 2.0;  // integral value: must still be written as a TOML float
  d.eta1_init = 0.1 + 0.2;
  d.critic_lr = 5e-5;
  d.critic_epochs = 3;
  d.beta = 1.0;
  d.advantage = depaint::algo::Advantage::kGae;
  d.gae_lambda = 0.0;
  c.problem.peak_penalty = 0.0;
  d.omega_min = 0.125;
  d.omega_max = 8.0;
  d.primal_clip = -1.0;
  d.dual_clip = 0.0;
  d.private_dual = true;
  d.lambda_init = 0.7;
  d.lambda_max = 12.5;
  d.step_rule = depaint::algo::StepRule::kAdam;
  d.adam_beta1 = 0.5;
  d.adam_beta2 = 0.25;
  d.adam_eps = 1e-6;
  d.normalize_advantages = true;
  d.entropy_coef = 0.01;
  d.eta1_schedule = depaint::algo::Schedule::kLinear;
  d.entropy_schedule = depaint::algo::Schedule::kLinear;
  d.eval_mode_actions = true;
  d.diagnostics = true;
  d.consensus_error_every = 7;
  c.problem.seed = 9007199254740993ULL;  // above 2^53: must stay an exact integer
  c.problem.threads = 2;
  const std::string text = depaint::io::to_toml(c);
  expect_same(parse_config(text, "roundtrip", {}), c);
  // Every key is written; of [env], the chosen task's keys only.
  const auto& task = depaint::env::find_task("predator_prey");
  for (const auto& k : depaint::io::config_reference()) {
    const std::string leaf = k.key.substr(k.key.rfind('.') == std::string::npos ? 0 : k.key.rfind('.') + 1);
    const bool other_task = k.key.rfind("env.", 0) == 0 && k.key != "env.name" && task.option(leaf) == nullptr;
    // This is a DePAint run: every other learner's section is left out.
    const bool other_learner =
        k.key.find('.') != std::string::npos && k.key.rfind("env.", 0) != 0 && k.key.rfind("depaint.", 0) != 0;
    if (other_task || other_learner)
      EXPECT_EQ(text.find("\n" + leaf + " = "), std::string::npos) << leaf;
    else
      EXPECT_CONTAINS(text, "\n" + leaf + " = ");
  }
  // And writing twice gives the same bytes.
  EXPECT_EQ(depaint::io::to_toml(parse_config(text, "roundtrip", {})), text);
}

// Issue 24's keys (each needs its rule on, so they are not in the test above).
TEST(Config, RoundTripNaturalGradientAndStormKeys) {
  RunConfig c;
  auto& d = depaint_of(c);
  d.step_rule = depaint::algo::StepRule::kNatural;
  d.natural_damping = 0.125;
  d.natural_cg_iterations = 7;
  d.natural_kl = 0.0;
  d.recursive_estimator = depaint::algo::Estimator::kStorm;
  d.storm_c = 2.5;
  const std::string text = depaint::io::to_toml(c);
  EXPECT_CONTAINS(text, "\nstep_rule = \"natural\"");
  EXPECT_CONTAINS(text, "\nrecursive_estimator = \"storm\"");
  expect_same(parse_config(text, "roundtrip", {}), c);
  d.recursive_estimator = depaint::algo::Estimator::kPage;
  d.storm_c = 1.0;
  d.page_probability = 0.375;
  d.eta2_schedule = depaint::algo::Schedule::kLinear;
  const std::string page_text = depaint::io::to_toml(c);
  EXPECT_CONTAINS(page_text, "\nrecursive_estimator = \"page\"");
  EXPECT_CONTAINS(page_text, "\neta2_schedule = \"linear\"");
  expect_same(parse_config(page_text, "roundtrip", {}), c);
}

// Each of issue 24's keys is refused beside a rule that does not use it, the error naming both keys.
TEST(Config, NaturalAndStormKeysNeedTheirRule) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"natural_damping=0.1", "step_rule"},
      {"natural_cg_iterations=3", "step_rule"},
      {"natural_kl=0.02", "step_rule"},
      {"storm_c=2", "depaint.recursive_estimator"},
      {"page_probability=0.5", "depaint.recursive_estimator"},
      {"step_rule=natural", ""},
      {"recursive_estimator=storm", ""},
      {"recursive_estimator=page", ""},
      {"eta2_schedule=linear", ""}};
  for (const auto& [set, other] : cases) {
    if (other.empty()) {
      EXPECT_NO_THROW(parse_config("", "t", {set})) << set;
      continue;
    }
    try {
      parse_config("", "t", {set});
      ADD_FAILURE() << set << " was accepted";
    } catch (const std::exception& e) {
      EXPECT_CONTAINS(std::string(e.what()), set.substr(0, set.find('=')));
      EXPECT_CONTAINS(std::string(e.what()), other);
    }
  }
  try {
    parse_config("", "t", {"recursive_estimator=storm", "beta=0.5"});
    ADD_FAILURE() << "beta with recursive_estimator = storm was accepted";
  } catch (const std::exception& e) {
    EXPECT_CONTAINS(std::string(e.what()), "depaint.beta");
    EXPECT_CONTAINS(std::string(e.what()), "depaint.recursive_estimator");
  }
  for (const std::string& other : {std::string("beta=0.5"), std::string("storm_c=2")}) {
    try {
      parse_config("", "t", {"recursive_estimator=page", other});
      ADD_FAILURE() << other << " with recursive_estimator = page was accepted";
    } catch (const std::exception& e) {
      EXPECT_CONTAINS(std::string(e.what()), "depaint." + other.substr(0, other.find('=')));
      EXPECT_CONTAINS(std::string(e.what()), "depaint.recursive_estimator");
    }
  }
  for (const std::string& bad :
       {std::string("page_probability=0"), std::string("page_probability=1.5"), std::string("eta2_schedule=cosine")}) {
    try {
      parse_config("", "t", {"recursive_estimator=page", bad});
      ADD_FAILURE() << bad << " was accepted";
    } catch (const std::exception& e) {
      EXPECT_CONTAINS(std::string(e.what()), bad.substr(0, bad.find('=')));
    }
  }
}

TEST(Config, RoundTripEveryCmixFieldChanged) {
  RunConfig c;
  c.choose_learner("cmix");
  c.problem.iterations = 9;
  c.problem.horizon = 13;
  c.problem.gamma = 0.9;
  c.problem.peak_penalty = 3.5;
  c.problem.seed = 12;
  c.problem.threads = 3;
  auto& x = cmix_of(c);
  x.episodes = 3;
  x.updates_per_iteration = 0;
  x.minibatch = 5;
  x.buffer_size = 77;
  x.hidden = 6;
  x.mixer_embed = 7;
  x.hyper_hidden = 8;
  x.constraints = depaint::algo::CmixConstraints::kTeam;
  x.optimizer = depaint::algo::CmixOptimizer::kAdam;
  x.lr = 1.0 / 3.0;
  x.rms_alpha = 0.5;
  x.rms_eps = 1e-7;
  x.grad_clip = -1.0;
  x.discount = 0.8;
  x.target_interval = 11;
  x.epsilon_start = 0.9;
  x.epsilon_end = 0.05;
  x.epsilon_fraction = 0.0;
  x.td_alpha = 1.0;
  x.loss_beta = 0.0;
  x.peak_weight = 2.25;
  x.delta_tau = 0.5;
  x.delta_init = -7.0;
  const std::string text = depaint::io::to_toml(c);
  expect_same(parse_config(text, "roundtrip", {}), c);
  EXPECT_EQ(depaint::io::to_toml(parse_config(text, "roundtrip", {})), text);
}

TEST(Config, ReferenceListsDefaults) {
  bool saw_beta = false, saw_seed = false;
  for (const auto& k : depaint::io::config_reference()) {
    if (k.key == "depaint.beta") {
      saw_beta = true;
      EXPECT_EQ(k.alias, "beta");
      EXPECT_EQ(k.default_value, "0.2");
      EXPECT_EQ(k.type, "float (0, 1]");
    }
    if (k.key == "seed") {
      saw_seed = true;
      EXPECT_EQ(k.default_value, "0");
    }
  }
  EXPECT_TRUE(saw_beta);
  EXPECT_TRUE(saw_seed);
}

TEST(Config, CmixSection) {
  const RunConfig c = parse_config("algorithm = \"cmix\"\n[cmix]\nlr = 1e-3\nconstraints = \"team\"\n", "t",
                                   {"updates_per_iteration=7", "peak_weight=2.5"});
  EXPECT_EQ(c.algorithm, "cmix");
  EXPECT_EQ(cmix_of(c).lr, 1e-3);
  EXPECT_EQ(cmix_of(c).constraints, depaint::algo::CmixConstraints::kTeam);
  EXPECT_EQ(cmix_of(c).updates_per_iteration, 7);
  EXPECT_EQ(cmix_of(c).peak_weight, 2.5);
  const RunConfig back = parse_config(depaint::io::to_toml(c), "roundtrip", {});
  EXPECT_EQ(cmix_of(back).constraints, depaint::algo::CmixConstraints::kTeam);
  EXPECT_EQ(cmix_of(back).peak_weight, 2.5);
  EXPECT_EQ(cmix_of(back).updates_per_iteration, 7);
  EXPECT_THROW(parse_config("algorithm = \"cmix\"\n[cmix]\nepsilon_end = 0.0\n", "t", {}), depaint::io::ConfigError);
  // CMIX's resolved config holds [cmix] and the three [depaint] keys it reads, and nothing of DePAint's own.
  const std::string text = depaint::io::to_toml(c);
  EXPECT_CONTAINS(text, "\n[cmix]\n");
  for (const char* leaf : {"horizon", "gamma", "peak_penalty"}) EXPECT_CONTAINS(text, std::string("\n") + leaf + " = ");
  for (const char* leaf : {"batch", "eta1", "beta", "lambda_max"})
    EXPECT_EQ(text.find(std::string("\n") + leaf + " = "), std::string::npos) << leaf;
}

// A key of the learner the run does not use would do nothing: it is refused, naming its owner.
TEST(Config, KeysOfTheOtherLearnerAreRefused) {
  EXPECT_CONTAINS(error_of([] { parse_config("", "t", {"lr=0.1"}); }),
                  "--set lr=0.1: cmix.lr belongs to algorithm = \"cmix\", not \"depaint\"");
  EXPECT_CONTAINS(error_of([] { parse_config("[cmix]\nhidden = 8\n", "f.toml", {}); }),
                  "f.toml:2: cmix.hidden belongs to algorithm = \"cmix\"");
  EXPECT_CONTAINS(error_of([] { parse_config("algorithm = \"cmix\"\n", "t", {"eta1=0.1"}); }),
                  "depaint.eta1 belongs to algorithm = \"depaint\", not \"cmix\"");
  // What CMIX reads of [depaint] is allowed; the algorithm may come after the key.
  EXPECT_EQ(parse_config("", "t", {"horizon=7", "algorithm=cmix"}).problem.horizon, 7);
  EXPECT_EQ(cmix_of(parse_config("", "t", {"lr=0.5", "algorithm=cmix"})).lr, 0.5);
  // A resolved config written before this rule lists both learners: read as before.
  const std::string legacy = "# DePAint run configuration (every key; see docs/config.md)\n[cmix]\nhidden = 64\n";
  EXPECT_EQ(parse_config(legacy, "old", {}).algorithm, "depaint");
}

// Each task has its own [env] keys: another task's key is an error naming the task it belongs to.
TEST(Config, TaskKeysBelongToTheirTask) {
  const RunConfig lone = parse_config("", "t", {"name=predator_prey", "predators=1", "prey=1", "scripted_prey=true"});
  EXPECT_EQ(lone.task.options.integer("predators"), 1);
  EXPECT_TRUE(lone.task.options.boolean("scripted_prey"));
  EXPECT_FALSE(lone.task.options.has("agents"));
  EXPECT_CONTAINS(error_of([] {
                    parse_config("", "t", {"name=predator_prey", "agents=1"});
                  }),
                  "--set agents=1: env.agents belongs to cooperative_navigation, multi_goal, not predator_prey");
  EXPECT_CONTAINS(set_error("predators=2"), "env.predators belongs to predator_prey, not cooperative_navigation");
  EXPECT_CONTAINS(text_error("[env]\nprey = 2\n"), "test.toml:2: env.prey belongs to predator_prey");
  // The order of env.name and the keys does not matter: keys are checked against the final task.
  EXPECT_EQ(parse_config("[env]\npredators = 2\n", "t", {"name=predator_prey"}).task.options.integer("predators"), 2);
  // A shared key is one key, valid for every task that has it.
  EXPECT_EQ(parse_config("", "t", {"name=predator_prey", "box=2"}).task.options.number("box"), 2.0);
  EXPECT_EQ(parse_config("", "t", {"box=2"}).task.options.number("box"), 2.0);
  EXPECT_CONTAINS(set_error("agents=1"), "env.agents = 1 is out of range [2, 100000] for cooperative_navigation");
  EXPECT_CONTAINS(error_of([] {
                    parse_config("", "t", {"name=predator_prey", "prey=0"});
                  }),
                  "env.prey = 0 is out of range [1, 100000] for predator_prey");
  // The resolved config lists the chosen task's keys only.
  const std::string text = depaint::io::to_toml(parse_config("", "t", {}));
  EXPECT_CONTAINS(text, "\nagents = 3");
  EXPECT_EQ(text.find("predators"), std::string::npos);
  // The reference names the tasks of every [env] key.
  for (const auto& k : depaint::io::config_reference())
    if (k.key == "env.box") {
      EXPECT_CONTAINS(k.meaning, "[cooperative_navigation, predator_prey, multi_goal]");
    }
}

}  // namespace

// Resolved configs written before tasks owned their keys list every task's keys
// (policy files and checkpoints embed them): they still read, when the other
// tasks' keys hold their defaults.
TEST(Config, LegacyResolvedConfigsStillRead) {
  const std::string legacy =
      "# DePAint run configuration (every key; see docs/config.md)\n\n[env]\nname = \"cooperative_navigation\"  # "
      "task\n"
      "agents = 4\npredators = 1\nprey = 1\nscripted_prey = false\nscripted_prey_inset = 0.0\n"
      "pursuit_shaping = 0.0\nbox = 2.0\naverage_threshold = 10.0\npeak_threshold = 0.0\n";
  const RunConfig c = parse_config(legacy, "policy.bin", {});
  EXPECT_EQ(c.task.options.integer("agents"), 4);
  EXPECT_EQ(c.task.options.number("box"), 2.0);
  EXPECT_FALSE(c.task.options.has("predators"));
  std::string changed = legacy;
  changed.replace(changed.find("predators = 1"), 13, "predators = 2");
  EXPECT_CONTAINS(error_of([&] { parse_config(changed, "policy.bin", {}); }),
                  "policy.bin:6: env.predators belongs to predator_prey, not cooperative_navigation");
  // A file the user wrote gets no such leniency, and new resolved configs hold no foreign keys.
  EXPECT_CONTAINS(text_error(legacy.substr(legacy.find('\n') + 1)), "env.predators belongs to predator_prey");
  EXPECT_EQ(depaint::io::to_toml(c).find("predators"), std::string::npos);
}

// Every shipped run config loads (sweep files are checked by the sweep tests),
// and the pursuit config holds the settings docs/predator_prey.md measured.
TEST(Config, ShippedRunConfigsLoad) {
  int loaded = 0;
  for (const auto& e : std::filesystem::directory_iterator(std::string(DEPAINT_SOURCE_DIR) + "/configs")) {
    if (e.path().extension() != ".toml") continue;
    std::ifstream in(e.path());
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (text.find("[sweep]") != std::string::npos) continue;
    EXPECT_NO_THROW(depaint::io::load_config(e.path().string(), {})) << e.path();
    ++loaded;
  }
  EXPECT_GE(loaded, 6);
  const RunConfig p =
      depaint::io::load_config(std::string(DEPAINT_SOURCE_DIR) + "/configs/predator_prey_pursuit_3v2.toml", {});
  EXPECT_TRUE(p.task.options.boolean("scripted_prey"));
  EXPECT_EQ(p.task.options.number("scripted_prey_inset"), 0.3);
  EXPECT_EQ(p.task.options.number("pursuit_shaping"), 1.0);
  EXPECT_EQ(depaint_of(p).eta1, 0.001);
  EXPECT_EQ(depaint_of(p).lambda_max, 0.5);
}

// The spec's spelling: env.prey = "scripted" turns the prey into scripted ones.
TEST(Config, PreyScriptedIsTheSpecsSpellingOfScriptedPrey) {
  const RunConfig f = parse_config("[env]\nname = \"predator_prey\"\npredators = 3\nprey = \"scripted\"\n", "t", {});
  EXPECT_TRUE(f.task.options.boolean("scripted_prey"));
  EXPECT_EQ(f.task.options.integer("prey"), 1);  // the count is left as it was
  const RunConfig s = parse_config("", "t", {"name=predator_prey", "prey=2", "prey=scripted"});
  EXPECT_TRUE(s.task.options.boolean("scripted_prey"));
  EXPECT_EQ(s.task.options.integer("prey"), 2);
  EXPECT_FALSE(parse_config("", "t", {"name=predator_prey", "prey=2"}).task.options.boolean("scripted_prey"));
  EXPECT_CONTAINS(error_of([] {
                    parse_config("", "t", {"name=predator_prey", "prey=dog"});
                  }),
                  "env.prey: expected an integer or \"scripted\", got string \"dog\"");
  EXPECT_CONTAINS(set_error("agents=scripted"), "env.agents: expected an integer, got string");
  EXPECT_CONTAINS(error_of([] {
                    parse_config("[env]\nname = \"predator_prey\"\nprey = \"scripted\"\nscripted_prey = false\n",
                                 "f.toml", {});
                  }),
                  "f.toml: env.prey = \"scripted\" contradicts env.scripted_prey = false");
}
