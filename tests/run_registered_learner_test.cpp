// A third learner that lives only in this file: registered with
// algo::register_learner, it is configured by io::parse_config (its own
// [random_search] keys), trained by the library trainer (run::train), evaluated
// (run::evaluate), recorded (viz::record_rollout) and planned and run as a sweep
// (exp::plan_runs), without a line of it in a shared file.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "algo/figures.hpp"
#include "algo/learner.hpp"
#include "algo/rollout.hpp"
#include "algo/team_policy.hpp"
#include "env/task.hpp"
#include "exp/sweep.hpp"
#include "io/config.hpp"
#include "io/policy_file.hpp"
#include "nn/mlp.hpp"
#include "run/trainer.hpp"
#include "viz/rollout.hpp"

namespace depaint {
namespace {

namespace fs = std::filesystem;

// Random search over one linear softmax policy per agent: each iteration tries
// a perturbation of the team's parameters and keeps it when its episodes score better.
struct SearchOptions {
  int candidates = 3;       // episodes that score a candidate
  double step_size = 0.05;  // standard deviation of the perturbation
};

std::vector<int> member_sizes(const algo::LearnerSettings& s) {
  const env::TaskShape shape = env::task_shape(s.task);
  return {shape.state_dim, shape.num_actions};
}

// Member j acts from block j of copy j, sampling from its softmax or taking its mode.
class LinearTeam final : public algo::TeamPolicy {
 public:
  LinearTeam(const algo::LearnerSettings& s, std::span<const std::vector<float>> thetas, bool mode,
             std::mt19937_64& rng)
      : net_(member_sizes(s)), chooser_(net_, rng) {
    const int n = env::task_shape(s.task).num_agents;
    if (static_cast<int>(thetas.size()) != n) throw std::invalid_argument("random_search: wrong team size");
    for (int j = 0; j < n; ++j) {
      if (static_cast<Eigen::Index>(thetas[j].size()) != net_.num_params() * n)
        throw std::invalid_argument("random_search: wrong copy size");
      members_.push_back(thetas[j].data() + j * net_.num_params());
    }
    chooser_.set_mode_actions(mode);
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
  algo::SoftmaxPolicyChooser chooser_;
  std::vector<const float*> members_;
};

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
    LinearTeam policy(settings_, team, false, batch.action_rng());
    env_steps_ += static_cast<long long>(options_.candidates) * settings_.problem.horizon;
    return batch.run(policy);
  }
  algo::IterationStats stats(const algo::EvaluationResult& r) const {
    algo::IterationStats s;
    s.iteration = iteration_;
    s.env_steps = env_steps_;
    s.objective_return = r.objective_return;
    s.utility_return = r.utility_return;
    s.constraint_violation = r.constraint_violation;
    s.peak_violation_rate = r.peak_violation_rate;
    s.per_type = r.per_type;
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
    return std::make_unique<LinearTeam>(s, thetas, rule != algo::ActionRule::kSample, rng);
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

// Registered before main, as a learner outside src/ would be.
const bool kRegistered = [] {
  algo::register_learner(random_search_spec());
  return true;
}();

class RegisteredLearner : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("depaint_registered_learner_" +
                                        std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

io::RunConfig small(std::vector<std::string> more = {}) {
  std::vector<std::string> sets{"algorithm=random_search", "iterations=4", "horizon=6", "eval_episodes=5", "seed=3"};
  sets.insert(sets.end(), more.begin(), more.end());
  return io::parse_config("", "test", sets);
}

TEST_F(RegisteredLearner, ItsKeysAreConfigKeys) {
  ASSERT_TRUE(kRegistered);
  const io::RunConfig c = small({"step_size=0.5", "random_search.candidates=2"});
  EXPECT_EQ(c.options<SearchOptions>().step_size, 0.5);
  EXPECT_EQ(c.options<SearchOptions>().candidates, 2);
  const std::string text = io::to_toml(c);
  EXPECT_NE(text.find("\n[random_search]\ncandidates = 2"), std::string::npos) << text;
  const io::RunConfig back = io::parse_config(text, "roundtrip", {});
  EXPECT_EQ(back.options<SearchOptions>().step_size, 0.5);
  EXPECT_EQ(io::to_toml(back), text);
  bool listed = false;
  for (const auto& k : io::config_reference())
    if (k.key == "random_search.step_size") listed = k.alias == "step_size" && k.default_value == "0.05";
  EXPECT_TRUE(listed);
  // Its keys belong to it; another learner's are refused, naming the owner.
  try {
    io::parse_config("", "t", {"step_size=0.5"});
    ADD_FAILURE() << "a random_search key on a DePAint run was accepted";
  } catch (const io::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("belongs to algorithm = \"random_search\""), std::string::npos) << e.what();
  }
  EXPECT_THROW(small({"step_size=0"}), io::ConfigError);  // its own range
  EXPECT_THROW(small({"batch=2"}), io::ConfigError);      // DePAint's key
  // Its facts: no communicator, so no MPI and no link model.
  EXPECT_THROW(small({"link_drop_rate=0.1"}), io::ConfigError);
}

TEST_F(RegisteredLearner, TrainsEvaluatesAndRecords) {
  const io::RunConfig config = small();
  run::TrainOptions options;
  options.out_dir = dir_.string();
  options.plot = false;
  options.catch_signals = false;
  const run::TrainResult r = run::train(config, options, nullptr);
  ASSERT_EQ(r.status, run::RunStatus::kCompleted) << r.message;
  EXPECT_EQ(r.iterations_done, 4);
  // The saved team loads and is evaluated by the learner's own team policy, reproducibly.
  const run::SavedTeam saved = run::load_saved_team(r.policy_path);
  EXPECT_EQ(saved.config.algorithm, "random_search");
  EXPECT_EQ(saved.policy.layer_sizes,
            (std::vector<int>{env::task_shape(config.task).state_dim, env::task_shape(config.task).num_actions}));
  const auto eval = run::evaluate(saved.config, saved.policy.theta, 5, config.problem.seed + 1000003);
  EXPECT_DOUBLE_EQ(eval.objective_return, r.summary["evaluation"]["objective_return"].get<double>());
  const auto again = run::evaluate(saved.config, saved.policy.theta, 5, config.problem.seed + 1000003);
  EXPECT_EQ(eval.objective_return, again.objective_return);
  // A rollout of it: the episodes eval scores, with each member's probabilities.
  const viz::Rollout rollout =
      viz::record_rollout(saved.config, saved.policy.theta, 5, config.problem.seed + 1000003, r.policy_path);
  ASSERT_EQ(rollout.episodes.size(), 5u);
  double returns = 0;
  for (const auto& ep : rollout.episodes) {
    returns += viz::team_return(ep, ep.steps.size());
    for (const auto& step : ep.steps)
      for (const auto& pr : step.prob) {
        double sum = 0;
        for (double p : pr) sum += p;
        EXPECT_NEAR(sum, 1.0, 1e-5);
      }
  }
  EXPECT_NEAR(returns / 5.0, eval.objective_return, 1e-9 * (1 + std::abs(returns)));
  // The untrained team is the learner's initial one.
  const auto untrained = viz::untrained_team(config);
  ASSERT_EQ(untrained.size(), 3u);
  EXPECT_EQ(untrained[0], RandomSearch::initial(config.learner_settings()));
}

TEST_F(RegisteredLearner, RunsAsASweep) {
  const auto spec = exp::parse_sweep(
      "algorithm = \"random_search\"\niterations = 2\nhorizon = 5\neval_episodes = 3\n"
      "[sweep]\nname = \"search\"\nseeds = [1, 2]\n[[sweep.axis]]\nname = \"step\"\n"
      "values = [{ label = \"small\", set = { random_search.step_size = 0.01 } },\n"
      "          { label = \"large\", set = { random_search.step_size = 0.3 } }]\n",
      "search.toml");
  exp::PlanOptions plan;
  plan.out_dir = dir_.string();
  const auto runs = exp::plan_runs(spec, plan);
  ASSERT_EQ(runs.size(), 4u);
  for (const auto& planned : runs) {
    const io::RunConfig c = io::load_config("", planned.overrides);
    EXPECT_EQ(c.algorithm, "random_search");
    run::TrainOptions options;
    options.out_dir = planned.dir;
    options.plot = false;
    options.catch_signals = false;
    const run::TrainResult r = run::train(c, options, nullptr);
    ASSERT_EQ(r.status, run::RunStatus::kCompleted) << r.message;
  }
  // Planned again: every run is complete (its config.toml reads back as the planned config).
  for (const auto& planned : exp::plan_runs(spec, plan)) EXPECT_TRUE(planned.complete) << planned.dir;
}

}  // namespace
}  // namespace depaint
