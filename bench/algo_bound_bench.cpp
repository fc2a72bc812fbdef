// One DePAint iteration against its matrix-product bound, measured in ONE run
// (issue 27): each benchmark iteration times one learner iteration, then the
// same GEMM shapes run as bare Eigen SGEMMs on preallocated matrices, each on
// this thread's CPU clock, so the ratio is of two figures taken side by side
// (the machine is shared; a ratio from two separate runs would mostly measure
// the load). One thread, momentum on, B = 10, H = 20, ring.
//
// The bound counts the products the algorithm needs per agent i and member j:
// the sampling steps' forward passes (H calls of B columns), both critics'
// passes over (H + 1) B columns (forward for each epoch and once more, one
// backward per epoch), the backward pass at theta^t and the forward and backward
// pass at theta^(t-1) (H B columns). "redundant" adds the second forward pass at
// theta^t that main did up to issue 27. Bias, ReLU, softmax, the environment and
// the d-long vector passes are what the ratio charges for.
#include <benchmark/benchmark.h>

#include <time.h>

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "algo/depaint.hpp"
#include "comm/in_process.hpp"
#include "env/task.hpp"
#include "graph/mixing.hpp"

namespace {

using namespace depaint;
using Eigen::Index;
using Eigen::MatrixXf;

double thread_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// consensus_error_every where the learner has it (the bench also builds against older trees).
template <class Options>
bool set_consensus_every(Options& o, int every) {
  if constexpr (requires { o.consensus_error_every; }) {
    o.consensus_error_every = every;
    return true;
  }
  return every == 1;
}

// One network's products over `cols` columns: forward W_l * in_l, backward dW_l += d_l * in_l^T
// and (l > 0) d_(l-1) = W_l^T d_l. Matrices sized once.
struct NetProducts {
  std::vector<MatrixXf> w, in, out, dw;
  NetProducts(const std::vector<int>& sizes, Index cols) {
    for (std::size_t l = 0; l + 1 < sizes.size(); ++l) {
      w.push_back(MatrixXf::Random(sizes[l + 1], sizes[l]) * 0.1f);
      in.push_back(MatrixXf::Random(sizes[l], cols));
      out.push_back(MatrixXf::Zero(sizes[l + 1], cols));
      dw.push_back(MatrixXf::Zero(sizes[l + 1], sizes[l]));
    }
  }
  void forward() {
    for (std::size_t l = 0; l < w.size(); ++l) out[l].noalias() = w[l] * in[l];
  }
  void backward() {
    for (std::size_t l = w.size(); l-- > 0;) {
      dw[l].noalias() += out[l] * in[l].transpose();
      if (l > 0) in[l].noalias() = w[l].transpose() * out[l];
    }
  }
  // Multiply-adds of one forward pass (a backward pass is 2x minus the first layer's input gradient).
  double forward_macs() const {
    double m = 0;
    for (std::size_t l = 0; l < w.size(); ++l) m += static_cast<double>(w[l].size()) * in[l].cols();
    return m;
  }
  double backward_macs() const {
    double m = 0;
    for (std::size_t l = 0; l < w.size(); ++l) m += static_cast<double>(w[l].size()) * in[l].cols() * (l > 0 ? 2 : 1);
    return m;
  }
};

struct Bound {
  int agents, horizon, batch, critic_epochs;
  NetProducts step, samples, critic;
  Bound(int n, int state_dim, int num_actions, int horizon, int batch, int critic_epochs)
      : agents(n),
        horizon(horizon),
        batch(batch),
        critic_epochs(critic_epochs),
        step(algo::policy_layer_sizes(state_dim, num_actions), batch),
        samples(algo::policy_layer_sizes(state_dim, num_actions), static_cast<Index>(horizon) * batch),
        critic(algo::critic_layer_sizes(state_dim), static_cast<Index>(horizon + 1) * batch) {}
  // The needed products of one iteration (all agents), plus the redundant pass when asked.
  void run(bool redundant) {
    for (int i = 0; i < agents; ++i) {
      for (int c = 0; c < 2; ++c) {
        for (int e = 0; e < critic_epochs; ++e) critic.forward(), critic.backward();
        critic.forward();
      }
      for (int j = 0; j < agents; ++j) {
        for (int h = 0; h < horizon; ++h) step.forward();
        if (redundant) samples.forward();
        samples.backward();                     // at theta^t
        samples.forward(), samples.backward();  // at theta^(t-1)
      }
    }
    benchmark::DoNotOptimize(samples.dw.back().data());
  }
  double macs(bool redundant) const {
    const double n = agents;
    return n * (2 * ((critic_epochs + 1) * critic.forward_macs() + critic_epochs * critic.backward_macs())) +
           n * n *
               (horizon * step.forward_macs() + (redundant ? 2 : 1) * samples.forward_macs() +
                2 * samples.backward_macs());
  }
};

// args: agents, consensus_error_every.
void BM_IterationAgainstBound(benchmark::State& state) {
  const int agents = static_cast<int>(state.range(0));
  algo::ProblemSettings problem;
  problem.horizon = 20;
  problem.threads = 1;
  algo::DepaintOptions options;
  options.batch = 10;
  options.beta = 0.2;
  if (!set_consensus_every(options, static_cast<int>(state.range(1)))) {
    state.SkipWithError("this tree has no consensus_error_every");
    return;
  }
  env::TaskConfig task;
  task.set("agents", agents);
  auto topology = graph::make_topology("ring", agents);
  comm::InProcessCommunicator comm(topology.graph, topology.weights, 1);
  algo::Depaint learner(problem, options, task, comm);
  learner.initialise();
  const env::TaskShape shape = env::task_shape(task);
  Bound bound(agents, shape.state_dim, shape.num_actions, problem.horizon, options.batch, options.critic_epochs);
  bound.run(true);  // warm
  double iteration = 0, needed = 0, with_redundant = 0;
  long count = 0;
  for (auto _ : state) {
    // Interleaved: the three figures of one benchmark iteration share the load of the moment.
    double t0 = thread_seconds();
    benchmark::DoNotOptimize(learner.iterate());
    double t1 = thread_seconds();
    bound.run(false);
    double t2 = thread_seconds();
    bound.run(true);
    double t3 = thread_seconds();
    iteration += t1 - t0, needed += t2 - t1, with_redundant += t3 - t2;
    ++count;
  }
  const double k = static_cast<double>(count);
  state.counters["iter_ms"] = 1e3 * iteration / k;
  state.counters["bound_ms"] = 1e3 * needed / k;
  state.counters["ratio"] = iteration / needed;
  state.counters["bound_redundant_ms"] = 1e3 * with_redundant / k;
  state.counters["ratio_redundant"] = iteration / with_redundant;
  state.counters["iter_GFLOPs"] = 2 * bound.macs(false) * k / iteration * 1e-9;  // needed FLOPs / iteration time
  state.counters["bound_GFLOPs"] = 2 * bound.macs(false) * k / needed * 1e-9;
}

}  // namespace

// CPU time of this thread (the learner runs inline on one thread); the counters are per iteration.
BENCHMARK(BM_IterationAgainstBound)
    ->ArgNames({"agents", "consensus_every"})
    ->Args({3, 1})
    ->Args({5, 1})
    ->Args({8, 1})
    ->Args({12, 1})
    ->Args({16, 1})
    ->Args({3, 10})
    ->Args({16, 10})
    ->Unit(benchmark::kMillisecond);
