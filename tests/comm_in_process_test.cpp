#include "comm/in_process.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "graph/mixing.hpp"
#include "graph/topology.hpp"

using depaint::comm::InProcessCommunicator;
using depaint::comm::Round;
using depaint::graph::Graph;

namespace {

// n agent buffers of len floats plus the pointer views mix() takes.
struct Buffers {
  Buffers(int n, std::size_t len) : data(static_cast<std::size_t>(n), std::vector<float>(len)) {
    for (auto& d : data) {
      cptr.push_back(d.data());
      ptr.push_back(d.data());
    }
  }
  std::vector<std::vector<float>> data;
  std::vector<const float*> cptr;
  std::vector<float*> ptr;
};

Buffers random_buffers(int n, std::size_t len, unsigned seed) {
  Buffers b(n, len);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(-10.0f, 10.0f);
  for (auto& d : b.data)
    for (auto& x : d) x = dist(rng);
  return b;
}

InProcessCommunicator make_comm(const std::string& name, int n, int threads) {
  const Graph g = depaint::graph::named_topology(name, n);
  return InProcessCommunicator(g, depaint::graph::metropolis_hastings(g), threads);
}

// The documented reduction, written independently: ascending j over {i} + N_i,
// double accumulator from +0.0, one rounding to float.
std::vector<float> naive_mix_row(const Eigen::MatrixXd& w, const Graph& g, const Buffers& in, int i) {
  const std::size_t len = in.data[0].size();
  std::vector<float> out(len);
  for (std::size_t k = 0; k < len; ++k) {
    double acc = 0.0;
    for (int j = 0; j < g.num_nodes; ++j) {
      if (j != i && !g.has_edge(i, j)) continue;
#if defined(FP_FAST_FMA)
      acc = std::fma(w(i, j), static_cast<double>(in.data[j][k]), acc);
#else
      acc = acc + w(i, j) * static_cast<double>(in.data[j][k]);
#endif
    }
    out[k] = static_cast<float>(acc);
  }
  return out;
}

template <class Fn>
void expect_invalid_with(Fn&& fn, const std::string& part) {
  try {
    fn();
    ADD_FAILURE() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(Round, Names) {
  EXPECT_STREQ(depaint::comm::round_name(Round::kTracking), "tracking");
  EXPECT_STREQ(depaint::comm::round_name(Round::kParameters), "parameters");
}

TEST(InProcess, AllAgentsAreLocal) {
  auto comm = make_comm("ring", 4, 1);
  EXPECT_EQ(comm.num_agents(), 4);
  EXPECT_EQ(comm.local_agents(), (std::vector<int>{0, 1, 2, 3}));
  EXPECT_EQ(comm.floats_sent(), 0u);
}

TEST(InProcess, MixMatchesNaiveDoubleComputation) {
  const std::size_t len = 1037;  // not a multiple of the kernel's chunk
  for (const char* name : {"ring", "dense", "bipartite"}) {
    for (int n : {2, 5, 7}) {
      SCOPED_TRACE(std::string(name) + " n=" + std::to_string(n));
      const Graph g = depaint::graph::named_topology(name, n);
      const Eigen::MatrixXd w = depaint::graph::metropolis_hastings(g);
      InProcessCommunicator comm(g, w, 1);
      const Buffers in = random_buffers(n, len, 17u + static_cast<unsigned>(n));
      Buffers out(n, len);
      comm.mix(Round::kTracking, in.cptr, out.ptr, len);
      // Eigen's W * X in double, independent of summation order: agree to float rounding.
      Eigen::MatrixXd x(n, static_cast<Eigen::Index>(len));
      for (int j = 0; j < n; ++j)
        for (std::size_t k = 0; k < len; ++k) x(j, static_cast<Eigen::Index>(k)) = in.data[j][k];
      const Eigen::MatrixXd wx = w * x;
      for (int i = 0; i < n; ++i) {
        EXPECT_EQ(out.data[i], naive_mix_row(w, g, in, i)) << "agent " << i;
        for (std::size_t k = 0; k < len; ++k) {
          const double ref = wx(i, static_cast<Eigen::Index>(k));
          ASSERT_NEAR(out.data[i][k], ref, 1e-6 * std::max(1.0, std::abs(ref))) << i << "," << k;
        }
      }
    }
  }
}

TEST(InProcess, MixIsBitIdenticalAcrossThreadCounts) {
  const std::size_t len = 56345;  // large enough for the parallel path
  const int n = 5;
  const Buffers in = random_buffers(n, len, 3u);
  std::vector<std::vector<std::vector<float>>> results;
  for (int threads : {1, 2, 0}) {
    auto comm = make_comm("ring", n, threads);
    Buffers out(n, len);
    comm.mix(Round::kParameters, in.cptr, out.ptr, len);
    results.push_back(out.data);
  }
  for (std::size_t r = 1; r < results.size(); ++r) {
    for (int i = 0; i < n; ++i) {
      ASSERT_EQ(std::memcmp(results[0][i].data(), results[r][i].data(), len * sizeof(float)), 0)
          << "run " << r << " agent " << i;
    }
  }
}

TEST(InProcess, RepeatedMixingReachesConsensus) {
  const int n = 6;
  const std::size_t len = 16;
  auto comm = make_comm("ring", n, 2);
  Buffers a = random_buffers(n, len, 11u);
  Buffers b(n, len);
  std::vector<double> average(len, 0.0);
  for (int i = 0; i < n; ++i)
    for (std::size_t k = 0; k < len; ++k) average[k] += a.data[i][k] / n;
  // Ring of 6 with MH weights: SLEM = 2/3, so 200 rounds shrink disagreement by ~1e-35.
  for (int step = 0; step < 100; ++step) {
    comm.mix(Round::kParameters, a.cptr, b.ptr, len);
    comm.mix(Round::kParameters, b.cptr, a.ptr, len);
  }
  for (int i = 0; i < n; ++i)
    for (std::size_t k = 0; k < len; ++k) EXPECT_NEAR(a.data[i][k], average[k], 1e-4) << i << "," << k;
}

TEST(InProcess, FloatsSentCountsWhatWouldCrossTheNetwork) {
  auto ring = make_comm("ring", 5, 1);  // degree sum 10
  Buffers in(5, 7), out(5, 7);
  ring.mix(Round::kTracking, in.cptr, out.ptr, 7);
  EXPECT_EQ(ring.floats_sent(), 70u);
  ring.mix(Round::kParameters, in.cptr, out.ptr, 3);
  EXPECT_EQ(ring.floats_sent(), 100u);
  ring.mix(Round::kParameters, in.cptr, out.ptr, 0);
  EXPECT_EQ(ring.floats_sent(), 100u);

  auto dense = make_comm("dense", 4, 1);  // degree sum 12
  Buffers in4(4, 5), out4(4, 5);
  dense.mix(Round::kTracking, in4.cptr, out4.ptr, 5);
  EXPECT_EQ(dense.floats_sent(), 60u);
}

TEST(InProcess, MixRejectsBadBuffers) {
  auto comm = make_comm("ring", 3, 1);
  Buffers in(3, 4), out(3, 4), small(2, 4);
  expect_invalid_with([&] { comm.mix(Round::kTracking, small.cptr, out.ptr, 4); }, "expected 3");
  expect_invalid_with([&] { comm.mix(Round::kTracking, in.cptr, small.ptr, 4); }, "expected 3");
  std::vector<float*> aliased = {in.ptr[0], out.ptr[1], out.ptr[2]};
  expect_invalid_with([&] { comm.mix(Round::kTracking, in.cptr, aliased, 4); }, "overlaps");
  std::vector<float*> same_out = {out.ptr[0], out.ptr[0], out.ptr[2]};
  expect_invalid_with([&] { comm.mix(Round::kTracking, in.cptr, same_out, 4); }, "overlaps");
  std::vector<const float*> null_in = {in.cptr[0], nullptr, in.cptr[2]};
  expect_invalid_with([&] { comm.mix(Round::kTracking, null_in, out.ptr, 4); }, "null buffer for agent 1");
  EXPECT_EQ(comm.floats_sent(), 0u);
}

TEST(InProcess, ConstructorRejectsInconsistentInputs) {
  const Graph ring = depaint::graph::ring(4);
  expect_invalid_with([&] { InProcessCommunicator(ring, Eigen::MatrixXd::Identity(3, 3), 1); }, "graph has 4 agents");
  const Eigen::MatrixXd dense_w = depaint::graph::metropolis_hastings(depaint::graph::dense(4));
  expect_invalid_with([&] { InProcessCommunicator(ring, dense_w, 1); }, "weight outside the graph's edges");
  expect_invalid_with([&] { InProcessCommunicator(ring, depaint::graph::metropolis_hastings(ring), -1); },
                      "num_threads");
}

TEST(InProcess, GatherForLoggingIsAgentMajor) {
  auto comm = make_comm("bipartite", 3, 1);
  const std::vector<double> a = {1, 2}, b = {3, 4}, c = {5, 6};
  const std::vector<const double*> local = {a.data(), b.data(), c.data()};
  std::vector<double> all(6, -1.0);
  comm.gather_for_logging(local, 2, all.data());
  EXPECT_EQ(all, (std::vector<double>{1, 2, 3, 4, 5, 6}));
  const std::vector<const double*> two = {a.data(), b.data()};
  expect_invalid_with([&] { comm.gather_for_logging(two, 2, all.data()); }, "expected 3");
  EXPECT_EQ(comm.floats_sent(), 0u);  // logging is not learning traffic
}

TEST(WeightedSum, DoubleAccumulationRoundedOnce) {
  // In float, 1 + 2^-24 + 2^-24 rounds to 1 twice; in double the sum is
  // 1 + 2^-23, which is a float.
  const float one = 1.0f, tiny = std::ldexp(1.0f, -24);
  const std::vector<const float*> vectors = {&one, &tiny, &tiny};
  const std::vector<double> weights = {1.0, 1.0, 1.0};
  float out = 0.0f;
  depaint::comm::weighted_sum(weights, vectors, &out, 1);
  EXPECT_EQ(out, 1.0f + std::ldexp(1.0f, -23));
  const std::vector<double> two = {1.0, 1.0};
  expect_invalid_with([&] { depaint::comm::weighted_sum(two, vectors, &out, 1); }, "2 weights for 3 vectors");
}
