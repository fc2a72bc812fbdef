// Policy-network forward+backward throughput against Eigen's large SGEMM, in
// one program so both numbers come from the same run and machine state.
//
// FLOPs counted: forward 2*N*sum(in*out); backward 2*N*sum(in*out) for the dW
// products plus 2*N*sum_{l>0}(in*out) for the dIn products (none for the first
// layer: no input gradient is requested). Bias adds, ReLU and masks excluded.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "nn/mlp.hpp"

namespace {

using depaint::nn::Matrix;
using depaint::nn::Mlp;
using depaint::nn::MlpWorkspace;

template <typename T>
void BM_PolicyForwardBackward(benchmark::State& state) {
  const Eigen::Index N = state.range(0);
  const int in = static_cast<int>(state.range(1));
  Mlp<T> net({in, 128, 64, 5});
  std::mt19937_64 rng(1);
  std::vector<T> flat(net.num_params()), grad(net.num_params(), T(0));
  net.init(flat.data(), rng);
  MlpWorkspace<T> ws;
  net.prepare(ws, N);
  const Matrix<T> x = Matrix<T>::Random(in, N);
  const Matrix<T> g = Matrix<T>::Random(5, N);
  for (auto _ : state) {
    net.forward(flat.data(), x, ws);
    net.backward(flat.data(), x, g, ws, grad.data());
    benchmark::DoNotOptimize(grad.data());
    benchmark::ClobberMemory();
  }
  const double macs = net.forward_macs_per_sample();
  const double first = double(in) * 128;
  const double flops = 2.0 * double(N) * (macs + macs + (macs - first));
  state.counters["FLOP/s"] =
      benchmark::Counter(flops, benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
  state.counters["samples/s"] = benchmark::Counter(double(N), benchmark::Counter::kIsIterationInvariantRate);
}

template <typename T>
void BM_PolicyForward(benchmark::State& state) {
  const Eigen::Index N = state.range(0);
  const int in = static_cast<int>(state.range(1));
  Mlp<T> net({in, 128, 64, 5});
  std::mt19937_64 rng(1);
  std::vector<T> flat(net.num_params());
  net.init(flat.data(), rng);
  MlpWorkspace<T> ws;
  net.prepare(ws, N);
  const Matrix<T> x = Matrix<T>::Random(in, N);
  for (auto _ : state) {
    net.forward(flat.data(), x, ws);
    benchmark::DoNotOptimize(ws.act.back().data());
    benchmark::ClobberMemory();
  }
  state.counters["FLOP/s"] =
      benchmark::Counter(2.0 * double(N) * net.forward_macs_per_sample(), benchmark::Counter::kIsIterationInvariantRate,
                         benchmark::Counter::kIs1000);
}

template <typename T>
void BM_Gemm(benchmark::State& state) {
  const Eigen::Index n = state.range(0);
  const Matrix<T> a = Matrix<T>::Random(n, n), b = Matrix<T>::Random(n, n);
  Matrix<T> c(n, n);
  for (auto _ : state) {
    c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
    benchmark::ClobberMemory();
  }
  state.counters["FLOP/s"] = benchmark::Counter(2.0 * double(n) * n * n, benchmark::Counter::kIsIterationInvariantRate,
                                                benchmark::Counter::kIs1000);
}

// Args: {columns N, input dim}. N = 200 is one agent's B*H batch, N = 10 one rollout step.
BENCHMARK(BM_PolicyForwardBackward<float>)->Args({200, 20})->Args({10, 20})->Args({200, 12});
BENCHMARK(BM_PolicyForwardBackward<double>)->Args({200, 20})->Args({10, 20});
BENCHMARK(BM_PolicyForward<float>)->Args({200, 20})->Args({10, 20})->Args({1, 20});
BENCHMARK(BM_Gemm<float>)->Arg(1024)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Gemm<double>)->Arg(1024)->Unit(benchmark::kMillisecond);

}  // namespace
