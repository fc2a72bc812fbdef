// The episode loop (algo::sample_episodes) on a scripted task: masking after an
// episode ends, the cut at the horizon as the observer sees it, and no
// allocation once the buffers are sized.
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "support/count_allocations.hpp"

#include "algo/rollout.hpp"

using namespace depaint;

namespace {

// Copy b's episode terminates at step b + 1 (copy B-1 and later: never); every
// step pays reward 1 and utility 2 to every agent, peak margin 3.
class CountdownTask final : public env::BatchedTask {
 public:
  CountdownTask(int num_envs, int num_agents) : b_(num_envs), n_(num_agents) {}
  std::string name() const override { return "countdown"; }
  int num_agents() const override { return n_; }
  int num_envs() const override { return b_; }
  int state_dim() const override { return 1; }
  const env::AgentConstraint& constraint(int) const override { return constraint_; }
  std::string agent_type(int) const override { return "agent"; }
  const std::vector<env::StepFigure>& step_figures() const override { return figures_; }
  void reset() override { t_ = 0; }
  void observe(Eigen::Ref<Eigen::MatrixXf> states) const override { states.setConstant(static_cast<float>(t_)); }
  void step(const int*, env::StepOutput& out) override {
    if (out.episode_done.size() != static_cast<std::size_t>(b_)) out.resize(b_, n_, 1);
    ++t_;
    for (int b = 0; b < b_; ++b) {
      out.episode_done[b] = b + 1 <= t_ && b < b_ - 1;
      out.figures[b] = 1;
      for (int i = 0; i < n_; ++i) {
        const std::size_t k = static_cast<std::size_t>(b) * n_ + i;
        out.reward[k] = 1;
        out.utility[k] = 2;
        out.peak_margin[k] = 3;
        out.agent_done[k] = out.episode_done[b];
      }
    }
  }

 private:
  int b_, n_, t_ = 0;
  env::AgentConstraint constraint_;
  std::vector<env::StepFigure> figures_{{"ticks", "ticks_per_episode", "steps each copy ran"}};
};

class NoOp final : public algo::ActionChooser {
 public:
  void choose(const Eigen::Ref<const Eigen::MatrixXf>&, std::span<int> actions) override {
    std::fill(actions.begin(), actions.end(), 4);
  }
};

// Per step h, the copies the observer is told were alive / terminated / truncated.
class Seen final : public algo::StepObserver {
 public:
  std::vector<std::vector<int>> alive, terminated, truncated;
  void after_reset(const env::BatchedTask&) override { alive.clear(), terminated.clear(), truncated.clear(); }
  void after_step(int, const env::BatchedTask&, std::span<const int>, const env::StepOutput&,
                  const env::EpisodeStepper& e) override {
    alive.emplace_back(e.alive().begin(), e.alive().end());
    terminated.emplace_back(e.terminated().begin(), e.terminated().end());
    truncated.emplace_back(e.truncated().begin(), e.truncated().end());
  }
};

TEST(AlgoEpisodes, StepsAfterAnEpisodeEndsAreMaskedAndTheHorizonCutsTheRest) {
  const int B = 3, n = 2, H = 3;
  CountdownTask task(B, n);  // copy 0 ends at step 1, copy 1 at step 2, copy 2 runs to the horizon
  NoOp chooser;
  algo::RolloutBuffer buf;
  buf.resize(H, B, n, 1);
  algo::EpisodeScratch scratch;
  Seen seen;
  algo::sample_episodes(task, chooser, buf, scratch, &seen);

  EXPECT_EQ(buf.steps_taken, 1 + 2 + 3);
  for (int h = 0; h < H; ++h)
    for (int b = 0; b < B; ++b) {
      const std::size_t k = buf.index(h, b);
      const bool alive = h <= b;  // copy b runs steps 0..b
      EXPECT_EQ(buf.alive[k], alive) << h << " " << b;
      EXPECT_EQ(buf.terminal[k], h == b && b < B - 1) << h << " " << b;
      EXPECT_EQ(buf.figures[k], alive ? 1.0 : 0.0);  // its one step figure, masked as the rewards
      for (int i = 0; i < n; ++i) {
        EXPECT_EQ(buf.reward[k * n + i], alive ? 1.0 : 0.0);
        EXPECT_EQ(buf.utility[k * n + i], alive ? 2.0 : 0.0);
        EXPECT_EQ(buf.peak_margin[k * n + i], 3.0);  // read with `alive` by the figures
        EXPECT_EQ(buf.actions[k * n + i], 4);
      }
    }
  ASSERT_EQ(seen.truncated.size(), static_cast<std::size_t>(H));
  EXPECT_EQ(seen.alive[2], (std::vector<int>{0, 0, 1}));
  EXPECT_EQ(seen.terminated[1], (std::vector<int>{0, 1, 0}));
  EXPECT_EQ(seen.truncated[0], (std::vector<int>{0, 0, 0}));
  EXPECT_EQ(seen.truncated[2], (std::vector<int>{0, 0, 1}));  // the cut at the horizon, not a termination
  EXPECT_FLOAT_EQ(buf.states(0, static_cast<Eigen::Index>(H) * B), static_cast<float>(H));  // state after the last step
}

TEST(AlgoEpisodes, ASizedLoopAllocatesNothing) {
  const int B = 8, n = 3, H = 25;
  CountdownTask task(B, n);
  NoOp chooser;
  algo::RolloutBuffer buf;
  buf.resize(H, B, n, 1);
  algo::EpisodeScratch scratch;
  const long long start = g_allocations.load();
  algo::sample_episodes(task, chooser, buf, scratch);  // sizes the scratch: proves the counter counts
  const long long before = g_allocations.load();
  EXPECT_GT(before - start, 0);
  for (int k = 0; k < 5; ++k) algo::sample_episodes(task, chooser, buf, scratch);
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_EQ(buf.steps_taken, 1 + 2 + 3 + 4 + 5 + 6 + 7 + H);
}

}  // namespace
