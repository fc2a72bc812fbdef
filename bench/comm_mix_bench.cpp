// One neighbour exchange of the 5-agent ring, each message one agent's full
// parameter copy (56345 floats), with 1 and 2 OpenMP threads.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "comm/in_process.hpp"
#include "graph/mixing.hpp"
#include "graph/topology.hpp"

namespace {

void BM_MixRing5(benchmark::State& state) {
  const int n = 5;
  const std::size_t len = 56345;
  const auto g = depaint::graph::ring(n);
  depaint::comm::InProcessCommunicator comm(g, depaint::graph::metropolis_hastings(g),
                                            static_cast<int>(state.range(0)));
  std::mt19937 rng(0);
  std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
  std::vector<std::vector<float>> in(n, std::vector<float>(len)), out(n, std::vector<float>(len));
  std::vector<const float*> msgs;
  std::vector<float*> outs;
  for (int i = 0; i < n; ++i) {
    for (auto& x : in[i]) x = dist(rng);
    msgs.push_back(in[i].data());
    outs.push_back(out[i].data());
  }
  for (auto _ : state) {
    comm.mix(depaint::comm::Round::kParameters, msgs, outs, len);
    benchmark::DoNotOptimize(out[0].data());
    benchmark::ClobberMemory();
  }
  // Floats read (3 per output) and written, per call.
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * n * len * 4 * sizeof(float));
  state.counters["floats_sent/call"] = static_cast<double>(comm.floats_sent()) / state.iterations();
}

BENCHMARK(BM_MixRing5)->Arg(1)->Arg(2)->ArgName("threads")->UseRealTime()->Unit(benchmark::kMicrosecond);

}  // namespace
