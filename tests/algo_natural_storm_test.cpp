// DePAint with issue 24's options, step_rule = natural, recursive_estimator = storm or page and
// eta2_schedule: the same seed gives the same bits whatever the thread count, a checkpoint resumes bit
// for bit, the options do move the numbers, and the defaults are the paper's estimator (its weight is beta).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <span>
#include <string>
#include <vector>

#include "algo/recursive_estimator.hpp"
#include "support/depaint_team.hpp"

namespace depaint::algo {
namespace {

using testing::DepaintSetup;
using testing::TeamRun;

DepaintSetup natural_storm(int threads, Estimator estimator = Estimator::kStorm) {
  DepaintSetup o = testing::small_options();
  o.threads = threads;
  o.step_rule = StepRule::kNatural;
  o.natural_cg_iterations = 4;
  o.recursive_estimator = estimator;
  if (estimator == Estimator::kStorm)
    o.storm_c = 0.8;  // a_1 = 0.8 < 1: the importance-weighted pass runs from the first iteration
  else
    o.page_probability = 0.5;  // iterations 1-6 hold both a refresh and a recursion (checked below)
  return o;
}

// PAGE's coins of iterations 1-6 for this setup: some 1, some 0, so both paths run.
void expect_both_coins(const DepaintSetup& o) {
  if (o.recursive_estimator != Estimator::kPage) return;
  int ones = 0;
  for (int t = 1; t <= 6; ++t) ones += estimator_weight(o, o.seed, t) == 1.0 ? 1 : 0;
  ASSERT_GT(ones, 0);
  ASSERT_LT(ones, 6);
}

TeamRun start(const DepaintSetup& o, int agents = 4) {
  env::TaskConfig task;
  task.set("agents", agents);
  return testing::start_team(o, task, "ring");  // a ring of 4: the copies differ between agents
}

bool same_bits(std::span<const float> a, std::span<const float> b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

TEST(NaturalStorm, SameSeedSameBitsWhateverTheThreadCount) {
  for (Estimator estimator : {Estimator::kStorm, Estimator::kPage}) {
    SCOPED_TRACE(estimator == Estimator::kStorm ? "storm" : "page");
    expect_both_coins(natural_storm(1, estimator));
    std::vector<TeamRun> runs;
    for (int threads : {1, 2, 1}) {
      runs.push_back(start(natural_storm(threads, estimator)));
      for (int t = 0; t < 6; ++t) runs.back().stats.push_back(runs.back().learner->iterate());
    }
    for (std::size_t r = 1; r < runs.size(); ++r) {
      for (int k = 0; k < 4; ++k) {
        EXPECT_TRUE(same_bits(runs[0].learner->theta(k), runs[r].learner->theta(k))) << "run " << r << " agent " << k;
        EXPECT_EQ(runs[0].learner->lambda(k), runs[r].learner->lambda(k));
      }
      for (std::size_t t = 0; t < runs[0].stats.size(); ++t) {
        EXPECT_EQ(runs[0].stats[t].objective_return, runs[r].stats[t].objective_return);
        EXPECT_EQ(runs[0].stats[t].consensus_error, runs[r].stats[t].consensus_error);
      }
    }
  }
}

TEST(NaturalStorm, CheckpointResumesBitForBit) {
  for (Estimator estimator : {Estimator::kStorm, Estimator::kPage}) {
    SCOPED_TRACE(estimator == Estimator::kStorm ? "storm" : "page");
    const DepaintSetup o = natural_storm(1, estimator);
    TeamRun full = start(o);
    for (int t = 1; t <= 3; ++t) full.learner->iterate();
    std::vector<std::string> saved;
    for (int k = 0; k < 4; ++k) saved.push_back(full.learner->save_agent_state(k));
    std::vector<IterationStats> tail;
    for (int t = 4; t <= 6; ++t) tail.push_back(full.learner->iterate());

    env::TaskConfig task;
    task.set("agents", 4);
    const auto topo = graph::make_topology("ring", 4);
    comm::InProcessCommunicator comm(topo.graph, topo.weights, 1);
    Depaint resumed(o, o, task, comm);
    for (int k = 0; k < 4; ++k) resumed.load_agent_state(k, saved[k]);
    for (int t = 4; t <= 6; ++t) {
      const IterationStats s = resumed.iterate();
      EXPECT_EQ(0, std::memcmp(&s.objective_return, &tail[t - 4].objective_return, sizeof(double)));
      EXPECT_EQ(0, std::memcmp(&s.consensus_error, &tail[t - 4].consensus_error, sizeof(double)));
    }
    for (int k = 0; k < 4; ++k) {
      EXPECT_TRUE(same_bits(full.learner->theta(k), resumed.theta(k))) << "agent " << k;
      EXPECT_EQ(full.learner->lambda(k), resumed.lambda(k));
    }
  }
}

// Each option alone changes the run (so it is really on), and the step stays finite.
TEST(NaturalStorm, EachOptionMovesTheNumbers) {
  DepaintSetup base = testing::small_options();
  DepaintSetup natural = base, storm = base, page = base;
  natural.step_rule = StepRule::kNatural;
  storm.recursive_estimator = Estimator::kStorm;
  storm.storm_c = 0.5;
  page.recursive_estimator = Estimator::kPage;
  std::vector<TeamRun> runs;
  for (const DepaintSetup& o : {base, natural, storm, page}) {
    runs.push_back(start(o));
    for (int t = 0; t < 3; ++t) runs.back().learner->iterate();
  }
  for (std::size_t r = 1; r < runs.size(); ++r) {
    EXPECT_FALSE(same_bits(runs[0].learner->theta(0), runs[r].learner->theta(0))) << "run " << r;
    for (float x : runs[r].learner->theta(0)) ASSERT_TRUE(std::isfinite(x));
  }
}

// eta2_schedule = linear: the initialisation and iteration 1 step the multiplier at eta2 (the same bits
// as the constant schedule), iteration t at eta2 (1 - (t - 1)/T) (so the multipliers part from then on).
TEST(NaturalStorm, DualScheduleStartsAtEta2ThenDecays) {
  DepaintSetup constant = testing::small_options();
  constant.iterations = 3;
  constant.eta2 = 1.0;  // a multiplier that moves visibly in 3 iterations
  constant.lambda_max = 0.0;
  DepaintSetup linear = constant;
  linear.eta2_schedule = Schedule::kLinear;
  TeamRun c = start(constant), l = start(linear);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(c.learner->lambda(k), l.learner->lambda(k)) << "initialisation";
  c.learner->iterate();
  l.learner->iterate();
  for (int k = 0; k < 4; ++k) EXPECT_EQ(c.learner->lambda(k), l.learner->lambda(k)) << "iteration 1";
  bool parted = false;
  for (int t = 2; t <= 3; ++t) {
    c.learner->iterate();
    l.learner->iterate();
  }
  for (int k = 0; k < 4; ++k) parted = parted || c.learner->lambda(k) != l.learner->lambda(k);
  EXPECT_TRUE(parted) << "the linear dual schedule changed no multiplier by iteration 3";
}

// PAGE's coin: a_t is 1 or 0; the share of 1s is the probability; the draw depends on the seed and t
// only; at probability 1 every estimate is the fresh one, the same bits as beta = 1 (no recursion).
TEST(NaturalStorm, PageCoinIsSeededAndHasItsProbability) {
  DepaintOptions o;
  o.recursive_estimator = Estimator::kPage;
  for (double p : {0.05, 0.2, 0.5}) {
    o.page_probability = p;
    int ones = 0;
    const int draws = 20000;
    for (int t = 1; t <= draws; ++t) {
      const double w = estimator_weight(o, 11, t);
      ASSERT_TRUE(w == 0.0 || w == 1.0) << w;
      ones += w == 1.0 ? 1 : 0;
      ASSERT_EQ(w, estimator_weight(o, 11, t));  // a function of (seed, t): the same on every call
    }
    // Binomial(20000, p): 5 standard deviations at most 0.018.
    EXPECT_NEAR(static_cast<double>(ones) / draws, p, 0.018) << "p = " << p;
  }
  int differ = 0;  // another seed draws other coins
  o.page_probability = 0.5;
  for (int t = 1; t <= 200; ++t) differ += estimator_weight(o, 11, t) != estimator_weight(o, 12, t) ? 1 : 0;
  EXPECT_GT(differ, 50);
}

TEST(NaturalStorm, PageAtProbabilityOneIsNoRecursion) {
  DepaintSetup page = testing::small_options(), fresh = page;
  page.recursive_estimator = Estimator::kPage;
  page.page_probability = 1.0;
  fresh.beta = 1.0;
  TeamRun a = start(page), b = start(fresh);
  for (int t = 0; t < 3; ++t) {
    a.learner->iterate();
    b.learner->iterate();
  }
  for (int k = 0; k < 4; ++k) {
    EXPECT_TRUE(same_bits(a.learner->theta(k), b.learner->theta(k))) << "agent " << k;
    EXPECT_EQ(a.learner->lambda(k), b.learner->lambda(k));
  }
}

// The natural step's trust region: a step's KL grows linearly with natural_kl (its length as
// sqrt(natural_kl)). Seen through theta^1 - theta^0 on the complete graph of 3 (W = J/3: theta^1 is
// theta^0 plus the mean of the three agents' steps), the KL measured on fixed random states.
double first_step_kl(double natural_kl) {
  DepaintSetup o = testing::small_options();
  o.step_rule = StepRule::kNatural;
  o.natural_cg_iterations = 20;
  o.natural_kl = natural_kl;
  o.eta1_init = o.eta1;  // the first step at the full trust region
  env::TaskConfig task;
  task.set("agents", 3);
  TeamRun run = testing::start_team(o, task, "dense");
  const auto theta1 = run.learner->theta(0);
  const auto topo = graph::make_topology("dense", 3);
  comm::InProcessCommunicator comm(topo.graph, topo.weights, 1);
  const Depaint fresh(o, o, task, comm);  // theta^0: the same for the same seed
  const auto theta0 = fresh.theta(0);
  const nn::Mlp<float>& net = fresh.policy_net();
  const Eigen::Index p = net.num_params();
  std::mt19937_64 rng(3);
  std::normal_distribution<float> normal;
  const Eigen::MatrixXf states = Eigen::MatrixXf::NullaryExpr(net.input_dim(), 256, [&] { return normal(rng); });
  nn::MlpWorkspace<float> w0, w1;
  net.prepare(w0, states.cols());
  net.prepare(w1, states.cols());
  auto log_softmax = [](const Eigen::VectorXd& z) -> Eigen::ArrayXd {
    return z.array() - (z.maxCoeff() + std::log((z.array() - z.maxCoeff()).exp().sum()));
  };
  double kl = 0;  // of the joint policy: the members' KLs add up
  for (int j = 0; j < 3; ++j) {
    net.forward(theta0.data() + j * p, states, w0);
    net.forward(theta1.data() + j * p, states, w1);
    for (Eigen::Index k = 0; k < states.cols(); ++k) {
      const Eigen::ArrayXd l0 = log_softmax(net.output(w0).col(k).cast<double>());
      const Eigen::ArrayXd l1 = log_softmax(net.output(w1).col(k).cast<double>());
      kl += (l0.exp() * (l0 - l1)).sum() / static_cast<double>(states.cols());
    }
  }
  return kl;
}

TEST(NaturalStorm, TrustRegionScalesTheStep) {
  const double small = first_step_kl(0.005), large = first_step_kl(0.02);
  RecordProperty("kl", std::to_string(small) + " " + std::to_string(large));
  EXPECT_GT(small, 0.0);
  // Quadratic in the step length: 4x the bound gives about 4x the KL (not 2x, not 16x).
  EXPECT_NEAR(large / small, 4.0, 0.6) << small << " " << large;
  // The bound holds on the agents' batches; these off-batch states see the same order of magnitude.
  EXPECT_LT(large, 5 * 0.02) << large;
}

TEST(NaturalStorm, DefaultEstimatorWeightIsBeta) {
  DepaintOptions o;
  for (double beta : {0.2, 0.7, 1.0}) {
    o.beta = beta;
    for (int t : {1, 5, 1000}) EXPECT_EQ(estimator_weight(o, 7, t), beta);
  }
  o.recursive_estimator = Estimator::kStorm;
  o.storm_c = 1.0;
  EXPECT_EQ(estimator_weight(o, 7, 1), 1.0);
  EXPECT_NEAR(estimator_weight(o, 7, 8), 0.25, 1e-15);
  EXPECT_NEAR(estimator_weight(o, 7, 1000), 0.01, 1e-15);
  o.storm_c = 3.0;
  EXPECT_EQ(estimator_weight(o, 7, 1), 1.0);  // capped at 1
}

}  // namespace
}  // namespace depaint::algo
