// A task from outside src/ touches only its own code plus one registration:
// a 1-D "reach the target" task declared in this file (its options, checks,
// shape, rollout view), registered at static-init time, is configured by
// io::parse_config, trained by algo::Depaint and by the library trainer (run::train), and recorded by
// viz::record_rollout.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "algo/depaint.hpp"
#include "comm/in_process.hpp"
#include "env/registry.hpp"
#include "graph/mixing.hpp"
#include "io/config.hpp"
#include "io/policy_file.hpp"
#include "run/trainer.hpp"
#include "support/test_support.hpp"
#include "util/random.hpp"
#include "viz/rollout.hpp"

namespace {

using namespace depaint;

// n walkers on a line, each with its own target in [-1, 1]. Action 0 steps
// left, 1 right, anything else stays. Reward -|x_i - t_i|; the average
// constraint keeps walkers apart; the peak one keeps them inside [-box, box].
class ReachTarget : public env::BatchedTask {
 public:
  static constexpr double kWalkerSize = 0.05;

  ReachTarget(const env::TaskConfig& config, int num_envs, std::uint64_t seed, std::uint64_t stream)
      : n_(config.options.integer("walkers")),
        envs_(num_envs),
        stride_(config.options.number("stride")),
        box_(config.options.number("box")),
        x_(static_cast<std::size_t>(num_envs) * n_),
        target_(x_.size()),
        moved_(x_.size()) {
    env::AgentConstraint c;
    c.has_average = n_ > 1;
    c.average_threshold = n_ > 1 ? config.options.number("average_threshold") : 0.0;
    c.peak_threshold = config.options.number("peak_threshold");
    constraints_.assign(static_cast<std::size_t>(n_), c);
    for (int b = 0; b < num_envs; ++b) rng_.emplace_back(util::mix_seed(seed, stream, static_cast<std::uint64_t>(b)));
    reset();
  }

  std::string name() const override { return "reach_target"; }
  int num_agents() const override { return n_; }
  int num_envs() const override { return envs_; }
  int state_dim() const override { return 2 * n_; }
  const env::AgentConstraint& constraint(int agent) const override { return constraints_.at(agent); }
  std::string agent_type(int) const override { return "walker"; }

  void reset() override {
    for (int b = 0; b < envs_; ++b)
      for (int i = 0; i < n_; ++i) {
        x_[at(b, i)] = util::uniform(rng_[b], -1.0, 1.0);
        target_[at(b, i)] = util::uniform(rng_[b], -1.0, 1.0);
        moved_[at(b, i)] = 0.0;
      }
  }
  void observe(Eigen::Ref<Eigen::MatrixXf> states) const override {
    for (int b = 0; b < envs_; ++b)
      for (int i = 0; i < n_; ++i) {
        states(2 * i, b) = static_cast<float>(x_[at(b, i)]);
        states(2 * i + 1, b) = static_cast<float>(target_[at(b, i)] - x_[at(b, i)]);
      }
  }
  void step(const int* actions, env::StepOutput& out) override {
    out.resize(envs_, n_);
    for (int b = 0; b < envs_; ++b) {
      bool all_done = true;
      for (int i = 0; i < n_; ++i) {
        const int a = actions[at(b, i)];
        moved_[at(b, i)] = a == 0 ? -stride_ : a == 1 ? stride_ : 0.0;
        x_[at(b, i)] += moved_[at(b, i)];
      }
      for (int i = 0; i < n_; ++i) {
        const double gap = std::abs(x_[at(b, i)] - target_[at(b, i)]);
        double nearest = n_ > 1 ? HUGE_VAL : 0.0;
        for (int j = 0; j < n_; ++j)
          if (j != i) nearest = std::min(nearest, std::abs(x_[at(b, i)] - x_[at(b, j)]));
        out.reward[at(b, i)] = -gap;
        out.utility[at(b, i)] = nearest;
        out.peak_margin[at(b, i)] = box_ - std::abs(x_[at(b, i)]);
        out.agent_done[at(b, i)] = gap < goal_radius() ? 1 : 0;
        all_done = all_done && gap < goal_radius();
      }
      out.episode_done[b] = all_done ? 1 : 0;
    }
  }

  env::TaskCapabilities capabilities() const override { return {.checkpoints = false, .rollouts = true}; }
  env::TaskView view() const override {
    env::TaskView v;
    for (int i = 0; i < n_; ++i) v.bodies.push_back({"walker", kWalkerSize, true});
    v.landmark_sizes.assign(static_cast<std::size_t>(n_), kWalkerSize);
    for (int i = 0; i < n_; ++i) v.landmark_owner.push_back(i);  // target i is walker i's
    v.goal_radius = goal_radius();
    v.box = box_;
    v.physics.dt = 1.0;  // one step is one stride
    return v;
  }
  void snapshot(int b, env::WorldSnapshot& out) const override {
    out = {};
    for (int i = 0; i < n_; ++i) {
      out.pos.push_back({x_[at(b, i)], 0.0});
      out.vel.push_back({moved_[at(b, i)], 0.0});
      out.landmarks.push_back({target_[at(b, i)], 0.0});
    }
  }

 private:
  std::size_t at(int b, int i) const { return static_cast<std::size_t>(b) * n_ + i; }
  double goal_radius() const { return stride_ / 2; }

  int n_, envs_;
  double stride_, box_;
  std::vector<double> x_, target_, moved_;
  std::vector<env::AgentConstraint> constraints_;
  std::vector<std::mt19937_64> rng_;
};

env::TaskSpec reach_target_spec() {
  env::TaskSpec spec;
  spec.name = "reach_target";
  spec.options = {env::int_option("walkers", 2, env::closed(1, 8), "reach_target: walkers on the line"),
                  env::float_option("stride", 0.1, env::half_open_above(0, 1), "reach_target: length of one step")};
  for (auto& o : env::constraint_options()) spec.options.push_back(std::move(o));  // env.box, thresholds: shared keys
  spec.check = [](const env::TaskOptions& o) {
    if (o.number("stride") >= o.number("box"))
      throw std::invalid_argument("env.stride = " + env::option_text(o.number("stride")) + " must be < env.box");
  };
  spec.shape = [](const env::TaskOptions& o) {
    const int n = o.integer("walkers");
    return env::TaskShape{n,
                          2 * n,
                          std::vector<std::string>(static_cast<std::size_t>(n), "walker"),
                          {},                             // no step figures
                          3,                              // 0: left, 1: right, 2: stay
                          env::consecutive_slices(n, 2),  // walker i: its position and its target's
                          {.checkpoints = false, .rollouts = true}};
  };
  spec.make = [](const env::TaskConfig& c, int envs, std::uint64_t seed, std::uint64_t stream) {
    return std::unique_ptr<env::BatchedTask>(std::make_unique<ReachTarget>(c, envs, seed, stream));
  };
  return spec;
}

// The one registration line, in this executable's static initialisation.
const bool kRegistered = (env::register_task(reach_target_spec()), true);

template <class F>
std::string error_of(F&& f) {
  return depaint::testing::error_of<std::exception>(std::forward<F>(f));
}

TEST(RegisteredTask, IsKnownAndSizedWithoutBuildingAWorld) {
  ASSERT_TRUE(kRegistered);
  const auto names = env::task_names();
  EXPECT_NE(std::find(names.begin(), names.end(), "reach_target"), names.end());
  const env::TaskShape shape = env::task_shape(env::TaskConfig{"reach_target", {}}.set("walkers", 3));
  EXPECT_EQ(shape.num_agents, 3);
  EXPECT_EQ(shape.state_dim, 6);
  EXPECT_EQ(shape.agent_types, std::vector<std::string>(3, "walker"));
  EXPECT_TRUE(shape.step_figures.empty());
  // Taken names and a shared key of another type are refused.
  EXPECT_THROW(env::register_task(reach_target_spec()), std::logic_error);
  env::TaskSpec clash = reach_target_spec();
  clash.name = "clash";
  clash.options.push_back(env::int_option("scripted_prey", 0, {}, "an integer where predator_prey has a boolean"));
  EXPECT_CONTAINS(error_of([&] { env::register_task(clash); }), "env.scripted_prey");
  // make_task checks the options like the config does.
  EXPECT_CONTAINS(error_of([] {
                    env::make_task(env::TaskConfig{"reach_target", {}}.set("walkers", 9), 1, 0, 0);
                  }),
                  "env.walkers = 9 is out of range [1, 8]");
  EXPECT_CONTAINS(error_of([] {
                    env::make_task(env::TaskConfig{"reach_target", {}}.set("agents", 2), 1, 0, 0);
                  }),
                  "env.agents is not an option of reach_target");
}

// Capabilities are declared facts: the spec's shape and the task agree, and the
// trainer refuses checkpoints of a task that cannot save its state up front.
TEST(RegisteredTask, DeclaresWhatItSupportsAndTheTrainerChecksIt) {
  const env::TaskConfig task = env::TaskConfig{"reach_target", {}}.set("walkers", 2);
  const env::TaskCapabilities declared = env::task_shape(task).capabilities;
  EXPECT_EQ(declared, env::make_task(task, 1, 0, 0)->capabilities());
  EXPECT_TRUE(declared.rollouts);
  EXPECT_FALSE(declared.checkpoints);
  for (const char* name : {"cooperative_navigation", "predator_prey"}) {
    const env::TaskConfig built_in{name, {}};
    EXPECT_EQ(env::task_shape(built_in).capabilities, env::make_task(built_in, 1, 0, 0)->capabilities()) << name;
    EXPECT_TRUE(env::task_shape(built_in).capabilities.checkpoints) << name;
    EXPECT_TRUE(env::task_shape(built_in).capabilities.rollouts) << name;
  }
  depaint::testing::TempDir dir;
  const auto config = depaint::io::load_config("", {"env.name=reach_target", "iterations=4", "checkpoint_every=2"});
  depaint::run::TrainOptions options;
  options.out_dir = dir / "run";
  options.plot = false;
  EXPECT_CONTAINS(depaint::testing::error_of<depaint::io::ConfigError>([&] { depaint::run::train(config, options); }),
                  "env.name = \"reach_target\": this task cannot be checkpointed");
  EXPECT_FALSE(std::filesystem::exists(dir / "run/metrics.csv"));
}

TEST(RegisteredTask, ConfigOffersItsKeysOnly) {
  const io::RunConfig c =
      io::parse_config("[env]\nname = \"reach_target\"\nwalkers = 3\n", "t.toml", {"stride=0.25", "box=2"});
  EXPECT_EQ(c.task.options.integer("walkers"), 3);
  EXPECT_EQ(c.task.options.number("stride"), 0.25);
  EXPECT_EQ(c.task.options.number("box"), 2.0);
  const std::string text = io::to_toml(c);
  EXPECT_CONTAINS(text, "\nwalkers = 3");
  EXPECT_CONTAINS(text, "\nstride = 0.25");
  EXPECT_EQ(text.find("\nagents = "), std::string::npos);
  EXPECT_EQ(text.find("predators"), std::string::npos);
  EXPECT_TRUE(io::parse_config(text, "again", {}).task == c.task);
  // Errors name the key (and the task a foreign key belongs to).
  const auto error = [](std::vector<std::string> sets) {
    sets.insert(sets.begin(), "name=reach_target");
    return error_of([&] { io::parse_config("", "t", sets); });
  };
  EXPECT_CONTAINS(error({"agents=3"}), "env.agents belongs to cooperative_navigation, multi_goal, not reach_target");
  EXPECT_CONTAINS(error({"walkers=0"}), "env.walkers = 0 is out of range [1, 8] for reach_target");
  EXPECT_CONTAINS(error({"stride=0.5", "box=0.5"}), "env.stride = 0.5 must be < env.box");
  EXPECT_CONTAINS(error_of([] { io::parse_config("", "t", {"walkers=2"}); }),
                  "env.walkers belongs to reach_target, not cooperative_navigation");
  bool listed = false;
  for (const auto& k : io::config_reference())
    if (k.key == "env.walkers") listed = k.alias == "walkers" && k.default_value == "2";
  EXPECT_TRUE(listed);
}

TEST(RegisteredTask, DepaintTrainsIt) {
  algo::ProblemSettings problem;
  problem.horizon = 6;
  problem.seed = 3;
  problem.threads = 1;
  algo::DepaintOptions o;
  o.batch = 4;
  const env::TaskConfig task{"reach_target", {}};
  const auto topology = graph::make_topology("ring", 2);
  comm::InProcessCommunicator comm(topology.graph, topology.weights, problem.threads);
  algo::Depaint learner(problem, o, task, comm);
  const std::vector<float> start(learner.theta(0).begin(), learner.theta(0).end());
  std::vector<algo::IterationStats> stats{learner.initialise()};
  for (int t = 0; t < 3; ++t) stats.push_back(learner.iterate());
  for (const auto& s : stats) {
    EXPECT_TRUE(std::isfinite(s.objective_return));
    EXPECT_LT(s.objective_return, 0.0);  // -|x - t| summed: never positive
    EXPECT_TRUE(std::isfinite(s.constraint_violation));
  }
  EXPECT_GT(stats.back().env_steps, 0);
  const std::vector<float> end(learner.theta(0).begin(), learner.theta(0).end());
  EXPECT_NE(start, end);
}

// The normal trainer (the one `depaint train` and `depaint.train` call) trains it
// end to end, and `rollout` records the trained team.
TEST(RegisteredTask, TheLibraryTrainerTrainsItAndRolloutRecordsTheResult) {
  depaint::testing::TempDir dir;
  const auto config = depaint::io::load_config(
      "", {"env.name=reach_target", "iterations=4", "batch=3", "horizon=5", "eval_episodes=3"});
  depaint::run::TrainOptions options;
  options.out_dir = dir / "run";
  options.plot = false;
  const auto r = depaint::run::train(config, options);
  ASSERT_EQ(r.status, depaint::run::RunStatus::kCompleted);
  EXPECT_EQ(r.summary["evaluation"]["episodes"].get<int>(), 3);
  EXPECT_LT(r.summary["last_window"]["objective_return"].get<double>(), 0.0);
  const auto policy = depaint::io::read_policy_file(r.policy_path);
  EXPECT_EQ(policy.num_agents, 2);
  const viz::Rollout rollout = viz::record_rollout(config, policy.theta, 2, 5, r.policy_path);
  EXPECT_EQ(rollout.episodes.size(), 2u);
  EXPECT_EQ(rollout.header.bodies.size(), 2u);
  EXPECT_EQ(rollout.header.bodies[0].type, "walker");
}

TEST(RegisteredTask, RolloutRecordsItsBodies) {
  const io::RunConfig config = io::parse_config("", "t", {"name=reach_target", "horizon=5", "seed=2"});
  const viz::Rollout r = viz::record_rollout(config, viz::untrained_team(config), 2, 11, "random");
  EXPECT_EQ(r.header.task, "reach_target");
  ASSERT_EQ(r.header.bodies.size(), 2u);
  EXPECT_EQ(r.header.bodies[0].type, "walker");
  EXPECT_EQ(r.header.landmark_sizes.size(), 2u);
  EXPECT_EQ(r.header.goal_radius, 0.05);
  EXPECT_EQ(r.header.dt, 1.0);
  ASSERT_EQ(r.episodes.size(), 2u);
  EXPECT_EQ(r.episodes[0].initial.pos.size(), 2u);
  const std::string text = viz::to_jsonl(r);
  EXPECT_CONTAINS(text, "\"task\":\"reach_target\"");
  EXPECT_CONTAINS(text, "\"type\":\"walker\"");
  const viz::Rollout back = viz::parse_jsonl(text, "reach.jsonl");
  EXPECT_EQ(back.header.bodies[1].type, "walker");
  EXPECT_EQ(viz::to_jsonl(back), text);
}

}  // namespace
