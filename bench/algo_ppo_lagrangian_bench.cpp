// One MAPPO-L and one IPPO-L iteration (E = 32 episodes of H = 20 steps, 5 epochs
// of 4 minibatches, every actor and critic updated) beside one DePAint iteration
// (B = 10, H = 20, momentum) in the same program, so one run compares them.
// Counters: environment steps per second as each learner counts them (joint
// steps for the PPO learners, agent-environment steps n x B x H for DePAint).
#include <benchmark/benchmark.h>

#include <memory>

#include "algo/depaint.hpp"
#include "algo/ppo_lagrangian.hpp"
#include "comm/in_process.hpp"
#include "graph/mixing.hpp"

namespace {

using namespace depaint;

algo::ProblemSettings problem(int threads) {
  algo::ProblemSettings p;
  p.horizon = 20;
  p.threads = threads;
  return p;
}

void BM_PpoLagrangianIteration(benchmark::State& state, algo::CriticView view) {
  const int agents = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  env::TaskConfig task;
  task.set("agents", agents);
  const algo::PpoLagrangianOptions options;  // the defaults: E = 32, 5 epochs x 4 minibatches, 64 hidden
  algo::PpoLagrangian learner(view, problem(threads), options, task);
  learner.initialise();
  for (auto _ : state) benchmark::DoNotOptimize(learner.iterate());
  state.counters["env_steps/s"] =
      benchmark::Counter(static_cast<double>(options.rollouts) * 20, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_DepaintIterationBeside(benchmark::State& state) {
  const int agents = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  algo::DepaintOptions options;  // the paper's: B = 10, beta = 0.2
  env::TaskConfig task;
  task.set("agents", agents);
  auto topology = graph::make_topology("ring", agents);
  comm::InProcessCommunicator comm(topology.graph, topology.weights, threads);
  algo::Depaint learner(problem(threads), options, task, comm);
  learner.initialise();
  for (auto _ : state) benchmark::DoNotOptimize(learner.iterate());
  state.counters["env_steps/s"] = benchmark::Counter(static_cast<double>(agents) * options.batch * 20,
                                                     benchmark::Counter::kIsIterationInvariantRate);
}

void Args(benchmark::internal::Benchmark* b) {
  for (int agents : {3, 5})
    for (int threads : {1, 2}) b->Args({agents, threads});
}

}  // namespace

BENCHMARK_CAPTURE(BM_PpoLagrangianIteration, mappo_lagrangian, algo::CriticView::kGlobalState)
    ->ArgNames({"agents", "threads"})
    ->Apply(Args)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_PpoLagrangianIteration, ippo_lagrangian, algo::CriticView::kOwnObservation)
    ->ArgNames({"agents", "threads"})
    ->Apply(Args)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_DepaintIterationBeside)
    ->ArgNames({"agents", "threads"})
    ->Apply(Args)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
