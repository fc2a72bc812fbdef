// The episode stepper (env/episodes.hpp): which copies run, end, are cut at the
// horizon and read 0 afterwards; stepping allocates nothing.
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "support/count_allocations.hpp"

#include "env/episodes.hpp"

using depaint::env::EpisodeStepper;

namespace {

std::vector<int> as_ints(std::span<const std::uint8_t> v) { return {v.begin(), v.end()}; }

TEST(EnvEpisodes, TerminationEndsACopyAndTheHorizonCutsTheRest) {
  EpisodeStepper e(3, 3);
  EXPECT_EQ(e.t(), 0);
  EXPECT_FALSE(e.over());
  EXPECT_EQ(as_ints(e.ended()), (std::vector<int>{0, 0, 0}));

  const std::vector<std::uint8_t> step1{0, 1, 0};  // copy 1 terminates
  e.advance(step1);
  EXPECT_EQ(as_ints(e.alive()), (std::vector<int>{1, 1, 1}));
  EXPECT_EQ(as_ints(e.terminated()), (std::vector<int>{0, 1, 0}));
  EXPECT_EQ(as_ints(e.truncated()), (std::vector<int>{0, 0, 0}));
  EXPECT_EQ(as_ints(e.ended()), (std::vector<int>{0, 1, 0}));
  EXPECT_EQ(e.alive_count(), 3);

  const std::vector<std::uint8_t> step2{0, 1, 0};  // an ended copy stepped on: still done, no longer alive
  e.advance(step2);
  EXPECT_EQ(as_ints(e.alive()), (std::vector<int>{1, 0, 1}));
  EXPECT_EQ(as_ints(e.terminated()), (std::vector<int>{0, 0, 0}));
  EXPECT_EQ(e.alive_count(), 2);
  EXPECT_FALSE(e.over());

  const std::vector<std::uint8_t> step3{1, 0, 0};  // last step: copy 0 terminates, copy 2 is cut
  e.advance(step3);
  EXPECT_EQ(as_ints(e.terminated()), (std::vector<int>{1, 0, 0}));
  EXPECT_EQ(as_ints(e.truncated()), (std::vector<int>{0, 0, 1}));
  EXPECT_EQ(as_ints(e.ended()), (std::vector<int>{1, 1, 1}));
  EXPECT_TRUE(e.over());
  EXPECT_THROW(e.advance(step3), std::logic_error);  // past the horizon

  e.start();
  EXPECT_EQ(e.t(), 0);
  EXPECT_FALSE(e.over());
  EXPECT_EQ(as_ints(e.ended()), (std::vector<int>{0, 0, 0}));
}

TEST(EnvEpisodes, OverOnceEveryCopyHasEndedBeforeTheHorizon) {
  EpisodeStepper e(2, 10);
  const std::vector<std::uint8_t> both{1, 1};
  e.advance(both);
  EXPECT_TRUE(e.over());
  EXPECT_EQ(e.t(), 1);
}

TEST(EnvEpisodes, MaskZeroesTheRowsOfCopiesNotAlive) {
  EpisodeStepper e(3, 5);
  const std::vector<std::uint8_t> first{0, 1, 0};
  const std::vector<std::uint8_t> none{0, 0, 0};
  e.advance(first);
  e.advance(none);                                  // copy 1 is over now
  const std::vector<double> src{1, 2, 3, 4, 5, 6};  // 3 copies x 2 agents
  std::vector<double> dst(6, -1);
  e.mask(src, 2, dst);
  EXPECT_EQ(dst, (std::vector<double>{1, 2, 0, 0, 5, 6}));
  EXPECT_EQ(e.masked(1, 7.0), 0.0);
  EXPECT_EQ(e.masked(2, 7.0), 7.0);
}

TEST(EnvEpisodes, AnEnvironmentsOwnTruncationEndsTheEpisodeOnlyBeforeTheHorizon) {
  EpisodeStepper e(1, 2);
  EXPECT_TRUE(e.ends_episode(true, false));   // step 1 of 2: the environment's own cut ends it
  EXPECT_FALSE(e.ends_episode(false, true));  // some agents still run
  const std::vector<std::uint8_t> none{0};
  e.advance(none);
  EXPECT_FALSE(e.ends_episode(true, false));  // step 2 of 2: the cut at the horizon is the stepper's
  EXPECT_TRUE(e.ends_episode(true, true));    // a termination is one whenever it comes
}

TEST(EnvEpisodes, BadSizesAndLengthsAreRefused) {
  EXPECT_THROW(EpisodeStepper(0, 5), std::invalid_argument);
  EXPECT_THROW(EpisodeStepper(2, 0), std::invalid_argument);
  EpisodeStepper e(2, 5);
  const std::vector<std::uint8_t> three{0, 0, 0};
  EXPECT_THROW(e.advance(three), std::logic_error);
}

TEST(EnvEpisodes, SteppingAllocatesNothing) {
  const int copies = 16, agents = 4, horizon = 50;
  std::vector<std::uint8_t> done(copies, 0);
  std::vector<double> src(copies * agents, 1.5), dst(copies * agents);
  const long long start = g_allocations.load();
  EpisodeStepper e(copies, horizon);  // sizing allocates: proves the counter counts
  const long long before = g_allocations.load();
  EXPECT_GT(before - start, 0);
  for (int episode = 0; episode < 3; ++episode) {
    e.start();
    for (int t = 0; t < horizon; ++t) {
      done[t % copies] = 1;
      e.advance(done);
      e.mask(src, agents, dst);
    }
    std::fill(done.begin(), done.end(), 0);
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
}

}  // namespace
