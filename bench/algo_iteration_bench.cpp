// One DePAint iteration (all agents: sample, critics, gradients, momentum,
// two mixing rounds) at the paper's sizes, single thread and both cores.
#include <benchmark/benchmark.h>

#include <memory>

#include "algo/depaint.hpp"
#include "algo/safe_dec_pg.hpp"
#include "comm/in_process.hpp"
#include "graph/mixing.hpp"

namespace {

using namespace depaint;

void BM_DepaintIteration(benchmark::State& state) {
  const int agents = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const bool momentum = state.range(2) != 0;
  algo::ProblemSettings problem;
  problem.horizon = 20;
  problem.threads = threads;
  algo::DepaintOptions options;
  options.batch = 10;
  options.beta = momentum ? 0.2 : 1.0;
  env::TaskConfig task;
  task.set("agents", agents);
  auto topology = graph::make_topology("ring", agents);
  comm::InProcessCommunicator comm(topology.graph, topology.weights, threads);
  algo::Depaint learner(problem, options, task, comm);
  learner.initialise();
  for (auto _ : state) benchmark::DoNotOptimize(learner.iterate());
  state.counters["env_steps/s"] = benchmark::Counter(static_cast<double>(agents) * options.batch * problem.horizon,
                                                     benchmark::Counter::kIsIterationInvariantRate);
}

// One Safe Dec-PG iteration at the same sizes (docs/baselines.md): DePAint's engine without momentum.
void BM_SafeDecPgIteration(benchmark::State& state) {
  const int agents = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  algo::ProblemSettings problem;
  problem.horizon = 20;
  problem.threads = threads;
  algo::SafeDecPgOptions options;
  options.trajectories = 10;
  env::TaskConfig task;
  task.set("agents", agents);
  auto topology = graph::make_topology("ring", agents);
  comm::InProcessCommunicator comm(topology.graph, topology.weights, threads);
  algo::SafeDecPg learner(problem, options, task, comm);
  learner.initialise();
  for (auto _ : state) benchmark::DoNotOptimize(learner.iterate());
  state.counters["env_steps/s"] =
      benchmark::Counter(static_cast<double>(agents) * options.trajectories * problem.horizon,
                         benchmark::Counter::kIsIterationInvariantRate);
}

}  // namespace

// args: agents, threads, momentum. UseRealTime: with 2 threads CPU time would overstate the cost.
// The team sizes of configs/scale.toml; one iteration of 16 agents is about a quarter second.
static void IterationArgs(benchmark::internal::Benchmark* b) {
  for (int agents : {3, 5, 8, 12, 16})
    for (int threads : {1, 2}) b->Args({agents, threads, 1});
  b->Args({5, 1, 0});
}
BENCHMARK(BM_DepaintIteration)
    ->ArgNames({"agents", "threads", "momentum"})
    ->Apply(IterationArgs)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_SafeDecPgIteration)
    ->ArgNames({"agents", "threads"})
    ->Args({3, 1})
    ->Args({5, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
