// The work pool under DePAint's iteration: every unit of a loop runs exactly once,
// nested loops (an agent's members inside the loop over agents) complete on any
// thread count, and the lowest-index exception is rethrown after all units ran.
#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <string>
#include <vector>

#include "algo/work_pool.hpp"

namespace depaint::algo {
namespace {

TEST(WorkPool, NestedLoopsRunEveryUnitOnceOnAnyThreadCount) {
  for (int threads : {1, 2, 3, 5}) {
    WorkPool pool(threads);
    EXPECT_EQ(pool.threads(), threads);
    constexpr int kOuter = 7, kInner = 11;
    for (int repeat = 0; repeat < 20; ++repeat) {
      std::vector<std::atomic<int>> hits(kOuter * kInner);
      pool.parallel_for(kOuter,
                        [&](int i) { pool.parallel_for(kInner, [&](int j) { hits[i * kInner + j].fetch_add(1); }); });
      for (int k = 0; k < kOuter * kInner; ++k) ASSERT_EQ(hits[k].load(), 1) << "threads " << threads << " unit " << k;
    }
  }
}

TEST(WorkPool, TheLowestIndexErrorIsRethrownAfterEveryUnitRan) {
  for (int threads : {1, 2, 3}) {
    WorkPool pool(threads);
    std::atomic<int> ran{0};
    try {
      pool.parallel_for(9, [&](int k) {
        ran.fetch_add(1);
        if (k == 3 || k == 6) throw std::runtime_error("unit " + std::to_string(k));
      });
      ADD_FAILURE() << "no exception with " << threads << " threads";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "unit 3");
    }
    EXPECT_EQ(ran.load(), 9);
    // The pool is still usable afterwards.
    std::atomic<int> sum{0};
    pool.parallel_for(4, [&](int k) { sum.fetch_add(k); });
    EXPECT_EQ(sum.load(), 6);
  }
}

}  // namespace
}  // namespace depaint::algo
