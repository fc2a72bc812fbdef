// Mlp: layout and views, init, forward against a naive loop, backward against
// central finite differences (double), accumulation, and allocation-free hot path.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <random>
#include <vector>

#include "nn/categorical.hpp"
#include "nn/mlp.hpp"
#include "nn/stepwise_forward.hpp"
#include "support/nn_support.hpp"

#if defined(__SANITIZE_ADDRESS__)
#define DEPAINT_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define DEPAINT_ASAN 1
#endif
#endif

#if defined(DEPAINT_ASAN)
// Under AddressSanitizer, replacing malloc breaks its allocator (the test crashed
// at discovery): count through the sanitizer's own allocation hook instead, which
// sees every malloc, operator new and Eigen aligned allocation alike.
#include <sanitizer/allocator_interface.h>
static std::atomic<long> g_mallocs{0};
static void count_malloc(const volatile void*, std::size_t) { g_mallocs.fetch_add(1, std::memory_order_relaxed); }
static void ignore_free(const volatile void*) {}
[[maybe_unused]] static const int g_hooks_installed =
    __sanitizer_install_malloc_and_free_hooks(count_malloc, ignore_free);
#define DEPAINT_COUNT_MALLOC 1
#elif defined(__GLIBC__)
// Count every malloc in the process. Eigen allocates with std::malloc (not
// operator new), so counting operator new alone would miss its temporaries;
// libstdc++'s operator new also ends up here. glibc lets the program
// interpose malloc and still reach the real one as __libc_malloc.
extern "C" void* __libc_malloc(std::size_t);
static std::atomic<long> g_mallocs{0};
extern "C" void* malloc(std::size_t n) {
  g_mallocs.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
#define DEPAINT_COUNT_MALLOC 1
#endif

namespace {

using depaint::nn::Matrix;
using depaint::nn::Mlp;
using depaint::nn::MlpWorkspace;
using depaint::nn::Vector;

using depaint::testing::random_matrix;

// Naive reference forward, one sample and one scalar at a time.
template <typename T>
Matrix<double> naive_forward(const Mlp<T>& net, const std::vector<T>& flat, const Matrix<T>& x) {
  const auto& s = net.sizes();
  Matrix<double> out(net.output_dim(), x.cols());
  for (Eigen::Index n = 0; n < x.cols(); ++n) {
    std::vector<double> a(x.rows());
    for (Eigen::Index i = 0; i < x.rows(); ++i) a[i] = x(i, n);
    for (int l = 0; l < net.num_layers(); ++l) {
      const int in = s[l], o = s[l + 1];
      const T* W = flat.data() + net.weight_offset(l);
      const T* b = W + static_cast<std::size_t>(in) * o;
      std::vector<double> z(o);
      for (int r = 0; r < o; ++r) {
        double acc = b[r];
        for (int c = 0; c < in; ++c) acc += static_cast<double>(W[r + c * o]) * a[c];  // column-major
        z[r] = (l + 1 < net.num_layers()) ? std::max(acc, 0.0) : acc;
      }
      a = std::move(z);
    }
    for (int r = 0; r < net.output_dim(); ++r) out(r, n) = a[r];
  }
  return out;
}

// Which hidden units are active; a finite difference is only valid when the
// perturbation does not flip any of them (no ReLU kink crossed).
std::vector<bool> relu_pattern(const MlpWorkspace<double>& ws) {
  std::vector<bool> p;
  for (std::size_t l = 0; l + 1 < ws.act.size(); ++l) {
    const auto a = ws.act[l].leftCols(ws.cols);
    for (Eigen::Index i = 0; i < a.size(); ++i) p.push_back(a.data()[i] > 0.0);
  }
  return p;
}

double rel_err(double a, double b) {
  // Floor the denominator so exactly-zero gradients (dead units) compare absolutely.
  return std::abs(a - b) / std::max({std::abs(a), std::abs(b), 1e-2});
}

// Loss = sum(G .* output): backward with output_grad = G.
struct LinearLoss {
  Matrix<double> G;
  double value(const Matrix<double>& out) const { return (G.array() * out.array()).sum(); }
};

// Checks analytic parameter gradients of a scalar loss of the output against
// central differences, on the parameter indices given. Returns the number of
// indices skipped for crossing a ReLU kink.
template <typename LossFn, typename GradFn>
int check_param_grads(const Mlp<double>& net, std::vector<double> flat, const Matrix<double>& x,
                      const std::vector<Eigen::Index>& idx, LossFn loss_of_output, GradFn output_grad_of_output,
                      double tol) {
  MlpWorkspace<double> ws;
  net.prepare(ws, x.cols());
  net.forward(flat.data(), x, ws);
  const Matrix<double> out = net.output(ws);
  const Matrix<double> og = output_grad_of_output(out);
  std::vector<double> grad(net.num_params(), 0.0);
  net.backward(flat.data(), x, og, ws, grad.data());
  const auto base = relu_pattern(ws);

  const double eps = 1e-6;
  int skipped = 0;
  for (Eigen::Index i : idx) {
    const double saved = flat[i];
    flat[i] = saved + eps;
    net.forward(flat.data(), x, ws);
    const double lp = loss_of_output(Matrix<double>(net.output(ws)));
    const bool same_p = relu_pattern(ws) == base;
    flat[i] = saved - eps;
    net.forward(flat.data(), x, ws);
    const double lm = loss_of_output(Matrix<double>(net.output(ws)));
    const bool same_m = relu_pattern(ws) == base;
    flat[i] = saved;
    if (!same_p || !same_m) {
      ++skipped;
      continue;
    }
    const double fd = (lp - lm) / (2 * eps);
    EXPECT_LT(rel_err(grad[i], fd), tol) << "param " << i << " analytic " << grad[i] << " fd " << fd;
  }
  return skipped;
}

TEST(Mlp, LayoutAndParamCount) {
  Mlp<double> net({5, 7, 6, 3});
  EXPECT_EQ(net.num_layers(), 3);
  EXPECT_EQ(net.input_dim(), 5);
  EXPECT_EQ(net.output_dim(), 3);
  EXPECT_EQ(net.num_params(), 7 * 5 + 7 + 6 * 7 + 6 + 3 * 6 + 3);
  EXPECT_EQ(net.weight_offset(0), 0);
  EXPECT_EQ(net.weight_offset(1), 7 * 5 + 7);
  EXPECT_EQ(net.weight_offset(2), 7 * 5 + 7 + 6 * 7 + 6);
  Mlp<float> policy({12, 128, 64, 5});
  EXPECT_EQ(policy.num_params(), 12 * 128 + 128 + 128 * 64 + 64 + 64 * 5 + 5);
  EXPECT_DOUBLE_EQ(policy.forward_macs_per_sample(), 12.0 * 128 + 128.0 * 64 + 64.0 * 5);
}

TEST(Mlp, RejectsBadSizes) {
  EXPECT_THROW(Mlp<float>({4}), std::invalid_argument);
  EXPECT_THROW(Mlp<float>({4, 0, 2}), std::invalid_argument);
}

TEST(Mlp, ViewsAliasFlatVector) {
  Mlp<float> net({5, 7, 6, 3});
  std::vector<float> flat(net.num_params(), 0.0f);
  auto W1 = net.weight(flat.data(), 1);
  auto b1 = net.bias(flat.data(), 1);
  ASSERT_EQ(W1.rows(), 6);
  ASSERT_EQ(W1.cols(), 7);
  ASSERT_EQ(b1.size(), 6);
  W1(2, 3) = 42.0f;
  b1(4) = -7.0f;
  const Eigen::Index off = net.weight_offset(1);
  EXPECT_EQ(flat[off + 3 * 6 + 2], 42.0f);  // column-major (row 2, col 3)
  EXPECT_EQ(flat[off + 6 * 7 + 4], -7.0f);  // bias follows W
  // Const views read the same memory.
  const float* cflat = flat.data();
  EXPECT_EQ(net.weight(cflat, 1)(2, 3), 42.0f);
  EXPECT_EQ(net.bias(cflat, 1)(4), -7.0f);
  EXPECT_EQ(net.weight(cflat, 1).data(), flat.data() + off);
  // Last layer's bias ends exactly at the end of the flat vector.
  EXPECT_EQ(net.bias(cflat, 2).data() + 3, flat.data() + flat.size());
}

TEST(Mlp, InitBoundsAndDeterminism) {
  Mlp<float> net({12, 128, 64, 5});
  std::vector<float> a(net.num_params()), b(net.num_params()), c(net.num_params());
  std::mt19937_64 r1(123), r2(123), r3(124);
  net.init(a.data(), r1);
  net.init(b.data(), r2);
  net.init(c.data(), r3);
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)), 0);
  EXPECT_NE(std::memcmp(a.data(), c.data(), a.size() * sizeof(float)), 0);
  for (int l = 0; l < net.num_layers(); ++l) {
    const float bound = static_cast<float>(1.0 / std::sqrt(double(net.sizes()[l])));
    auto W = net.weight(a.data(), l);
    auto bl = net.bias(a.data(), l);
    EXPECT_LE(W.cwiseAbs().maxCoeff(), bound);
    EXPECT_LE(bl.cwiseAbs().maxCoeff(), bound);
    // Uniform over the whole interval, centred: extremes near the bound, mean near 0.
    EXPECT_GT(W.maxCoeff(), 0.9f * bound);
    EXPECT_LT(W.minCoeff(), -0.9f * bound);
    EXPECT_LT(std::abs(W.mean()), 0.05f * bound);
  }
  // Double init draws the same stream: float init is the rounded double init.
  Mlp<double> netd({12, 128, 64, 5});
  std::vector<double> d(netd.num_params());
  std::mt19937_64 r4(123);
  netd.init(d.data(), r4);
  for (std::size_t i = 0; i < d.size(); ++i) ASSERT_EQ(a[i], static_cast<float>(d[i]));
}

TEST(Mlp, ForwardMatchesNaiveLoop) {
  std::mt19937_64 rng(7);
  {
    Mlp<double> net({5, 7, 6, 3});
    std::vector<double> flat(net.num_params());
    net.init(flat.data(), rng);
    Matrix<double> x = random_matrix<double>(5, 9, rng);
    MlpWorkspace<double> ws;
    net.prepare(ws, 16);  // capacity larger than the batch
    net.forward(flat.data(), x, ws);
    ASSERT_EQ(net.output(ws).rows(), 3);
    ASSERT_EQ(net.output(ws).cols(), 9);
    EXPECT_LT((net.output(ws) - naive_forward(net, flat, x)).cwiseAbs().maxCoeff(), 1e-12);
    // A column block as input (fewer columns, no copy needed).
    net.forward(flat.data(), x.leftCols(4), ws);
    EXPECT_LT((net.output(ws) - naive_forward(net, flat, Matrix<double>(x.leftCols(4)))).cwiseAbs().maxCoeff(), 1e-12);
  }
  {
    Mlp<float> net({20, 128, 64, 5});
    std::vector<float> flat(net.num_params());
    net.init(flat.data(), rng);
    Matrix<float> x = random_matrix<float>(20, 33, rng);
    MlpWorkspace<float> ws;
    net.prepare(ws, 33);
    net.forward(flat.data(), x, ws);
    const Matrix<double> ref = naive_forward(net, flat, x);
    EXPECT_LT((net.output(ws).cast<double>() - ref).cwiseAbs().maxCoeff(), 1e-4 * (1 + ref.cwiseAbs().maxCoeff()));
  }
}

TEST(Mlp, ForwardRejectsBadShapes) {
  Mlp<float> net({3, 4, 2});
  std::vector<float> flat(net.num_params(), 0.1f);
  MlpWorkspace<float> ws;
  net.prepare(ws, 4);
  Matrix<float> too_many(3, 5), wrong_rows(2, 4);
  too_many.setZero();
  wrong_rows.setZero();
  EXPECT_THROW(net.forward(flat.data(), too_many, ws), std::invalid_argument);
  EXPECT_THROW(net.forward(flat.data(), wrong_rows, ws), std::invalid_argument);
}

TEST(Mlp, BackwardMatchesFiniteDifferencesSmallNet) {
  std::mt19937_64 rng(11);
  Mlp<double> net({5, 7, 6, 3});
  std::vector<double> flat(net.num_params());
  net.init(flat.data(), rng);
  const Matrix<double> x = random_matrix<double>(5, 6, rng);
  LinearLoss loss{random_matrix<double>(3, 6, rng)};
  std::vector<Eigen::Index> all(net.num_params());
  for (Eigen::Index i = 0; i < net.num_params(); ++i) all[i] = i;
  const int skipped = check_param_grads(
      net, flat, x, all, [&](const Matrix<double>& o) { return loss.value(o); },
      [&](const Matrix<double>&) { return loss.G; }, 1e-6);
  EXPECT_LE(skipped, 2) << "too many ReLU kinks crossed; the check would be vacuous";
}

TEST(Mlp, InputGradientMatchesFiniteDifferences) {
  std::mt19937_64 rng(12);
  Mlp<double> net({5, 7, 6, 3});
  std::vector<double> flat(net.num_params());
  net.init(flat.data(), rng);
  Matrix<double> x = random_matrix<double>(5, 4, rng);
  const Matrix<double> G = random_matrix<double>(3, 4, rng);
  MlpWorkspace<double> ws;
  net.prepare(ws, 8);
  net.forward(flat.data(), x, ws);
  std::vector<double> grad(net.num_params(), 0.0);
  net.backward(flat.data(), x, G, ws, grad.data(), /*want_input_grad=*/true);
  const Matrix<double> dx = net.input_grad(ws);
  ASSERT_EQ(dx.rows(), 5);
  ASSERT_EQ(dx.cols(), 4);
  const auto base = relu_pattern(ws);
  const double eps = 1e-6;
  int skipped = 0;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double saved = x.data()[i];
    x.data()[i] = saved + eps;
    net.forward(flat.data(), x, ws);
    const double lp = (G.array() * net.output(ws).array()).sum();
    const bool ok_p = relu_pattern(ws) == base;
    x.data()[i] = saved - eps;
    net.forward(flat.data(), x, ws);
    const double lm = (G.array() * net.output(ws).array()).sum();
    const bool ok_m = relu_pattern(ws) == base;
    x.data()[i] = saved;
    if (!ok_p || !ok_m) {
      ++skipped;
      continue;
    }
    EXPECT_LT(rel_err(dx.data()[i], (lp - lm) / (2 * eps)), 1e-6) << "input " << i;
  }
  EXPECT_LE(skipped, 1);
}

// Policy loss L = sum_n w_n log softmax(f(x_n))[a_n], gradient through
// weighted_log_prob_grad then backward. Actions are read as agent 1's column
// of a row-major (N x 3) joint-action array.
TEST(Mlp, PolicyLossGradientMatchesFiniteDifferences) {
  std::mt19937_64 rng(13);
  Mlp<double> net({5, 7, 6, 4});
  std::vector<double> flat(net.num_params());
  net.init(flat.data(), rng);
  const int N = 6, agents = 3, j = 1;
  const Matrix<double> x = random_matrix<double>(5, N, rng);
  std::vector<int> joint(N * agents);
  for (auto& a : joint) a = static_cast<int>(rng() % 4);
  std::vector<double> w(N);
  for (auto& v : w) v = std::normal_distribution<double>(0, 1)(rng);

  auto loss = [&](const Matrix<double>& logits) {
    Matrix<double> lp(logits.rows(), logits.cols());
    depaint::nn::log_softmax<double>(logits, lp);
    double L = 0;
    for (int n = 0; n < N; ++n) L += w[n] * lp(joint[n * agents + j], n);
    return L;
  };
  auto grad = [&](const Matrix<double>& logits) {
    Matrix<double> lp(logits.rows(), logits.cols()), g(logits.rows(), logits.cols());
    depaint::nn::log_softmax<double>(logits, lp);
    depaint::nn::weighted_log_prob_grad<double>(lp, joint.data() + j, agents, w.data(), g);
    return g;
  };
  std::vector<Eigen::Index> all(net.num_params());
  for (Eigen::Index i = 0; i < net.num_params(); ++i) all[i] = i;
  const int skipped = check_param_grads(net, flat, x, all, loss, grad, 1e-6);
  EXPECT_LE(skipped, 2);
}

TEST(Mlp, BackwardMatchesFiniteDifferencesPaperSizes) {
  std::mt19937_64 rng(14);
  Mlp<double> net({12, 128, 64, 5});
  std::vector<double> flat(net.num_params());
  net.init(flat.data(), rng);
  const Matrix<double> x = random_matrix<double>(12, 8, rng);
  LinearLoss loss{random_matrix<double>(5, 8, rng)};
  // Random subset plus every layer's first and last weight and bias entry.
  std::vector<Eigen::Index> idx;
  for (int i = 0; i < 300; ++i) idx.push_back(static_cast<Eigen::Index>(rng() % net.num_params()));
  for (int l = 0; l < net.num_layers(); ++l) {
    const Eigen::Index off = net.weight_offset(l);
    const Eigen::Index wsz = Eigen::Index{net.sizes()[l]} * net.sizes()[l + 1];
    idx.insert(idx.end(), {off, off + wsz - 1, off + wsz, off + wsz + net.sizes()[l + 1] - 1});
  }
  const int skipped = check_param_grads(
      net, flat, x, idx, [&](const Matrix<double>& o) { return loss.value(o); },
      [&](const Matrix<double>&) { return loss.G; }, 1e-6);
  EXPECT_LE(skipped, 10);
}

TEST(Mlp, BackwardAccumulates) {
  std::mt19937_64 rng(15);
  Mlp<double> net({5, 7, 6, 3});
  std::vector<double> flat(net.num_params());
  net.init(flat.data(), rng);
  const Matrix<double> x = random_matrix<double>(5, 4, rng);
  const Matrix<double> G = random_matrix<double>(3, 4, rng);
  MlpWorkspace<double> ws;
  net.prepare(ws, 4);
  net.forward(flat.data(), x, ws);
  std::vector<double> fresh(net.num_params(), 0.0), pre(net.num_params(), 0.5);
  net.backward(flat.data(), x, G, ws, fresh.data());
  net.backward(flat.data(), x, G, ws, pre.data());
  for (std::size_t i = 0; i < fresh.size(); ++i) EXPECT_NEAR(pre[i], 0.5 + fresh[i], 1e-12);
  // Backward leaves the activations intact, so a second call adds the same again.
  net.backward(flat.data(), x, G, ws, fresh.data());
  net.forward(flat.data(), x, ws);
  std::vector<double> once(net.num_params(), 0.0);
  net.backward(flat.data(), x, G, ws, once.data());
  for (std::size_t i = 0; i < fresh.size(); ++i) EXPECT_NEAR(fresh[i], 2 * once[i], 1e-12);
}

TEST(Mlp, BackwardRejectsMismatchedGrad) {
  Mlp<double> net({3, 4, 2});
  std::vector<double> flat(net.num_params(), 0.1), grad(net.num_params(), 0.0);
  MlpWorkspace<double> ws;
  net.prepare(ws, 4);
  Matrix<double> x = Matrix<double>::Ones(3, 4);
  net.forward(flat.data(), x, ws);
  EXPECT_THROW(net.backward(flat.data(), x, Matrix<double>::Ones(2, 3), ws, grad.data()), std::invalid_argument);
  EXPECT_THROW(net.backward(flat.data(), x.leftCols(2), Matrix<double>::Ones(2, 4), ws, grad.data()),
               std::invalid_argument);
}

#if defined(DEPAINT_COUNT_MALLOC)
template <typename T>
void expect_no_alloc(const std::vector<int>& sizes, Eigen::Index capacity) {
  std::mt19937_64 rng(16);
  Mlp<T> net(sizes);
  std::vector<T> flat(net.num_params()), grad(net.num_params(), T(0));
  net.init(flat.data(), rng);
  MlpWorkspace<T> ws;
  net.prepare(ws, capacity);
  const Matrix<T> x = random_matrix<T>(net.input_dim(), capacity, rng);
  const Matrix<T> G = random_matrix<T>(net.output_dim(), capacity, rng);
  for (Eigen::Index n : {capacity, Eigen::Index{1}, capacity / 2 + 1}) {
    const long before = g_mallocs.load();
    net.forward(flat.data(), x.leftCols(n), ws);
    net.backward(flat.data(), x.leftCols(n), G.leftCols(n), ws, grad.data(), /*want_input_grad=*/true);
    const long after = g_mallocs.load();
    EXPECT_EQ(after - before, 0) << "columns " << n;
  }
  // The policy-gradient head on the same workspace: log-softmax into a
  // preallocated block, then the logits gradient.
  Matrix<T> lp(net.output_dim(), capacity), dlogits(net.output_dim(), capacity);
  std::vector<int> actions(capacity, 0);
  std::vector<T> w(capacity, T(1));
  net.forward(flat.data(), x, ws);
  const long before = g_mallocs.load();
  depaint::nn::log_softmax<T>(net.output(ws), lp);
  depaint::nn::weighted_log_prob_grad<T>(lp, actions.data(), 1, w.data(), dlogits);
  net.backward(flat.data(), x, dlogits, ws, grad.data());
  EXPECT_EQ(g_mallocs.load() - before, 0);
}

// The sampling loop's per-step passes, written into one workspace and completed,
// give the one-call pass bit for bit: every shape DePAint's tasks and batch sizes
// take here (B = 1 is all matrix-vector products; B = 10 leaves 2 columns per step
// to recompute; B % 4 == 0 leaves none unless H * B % 4 != 0).
TEST(StepwiseForward, StepsThenCompleteEqualOneCallBitForBit) {
  std::mt19937_64 rng(17);
  int recomputed_some = 0;
  for (int in : {7, 12, 20, 36, 64, 100})
    for (int block : {1, 2, 3, 4, 5, 7, 8, 10, 13, 16, 33})
      for (int steps : {1, 3, 20, 25}) {
        Mlp<float> net({in, 128, 64, 5});
        std::vector<float> flat(net.num_params());
        net.init(flat.data(), rng);
        const Eigen::Index cols = static_cast<Eigen::Index>(block) * steps;
        const Matrix<float> x = random_matrix<float>(in, cols, rng);
        MlpWorkspace<float> whole, assembled;
        net.prepare(whole, cols);
        net.prepare(assembled, cols);
        net.forward(flat.data(), x, whole);
        for (int t = 0; t < steps; ++t)
          net.forward(flat.data(), x.middleCols(static_cast<Eigen::Index>(t) * block, block), assembled,
                      static_cast<Eigen::Index>(t) * block);
        depaint::nn::StepwiseForward<float> stepwise;
        stepwise.prepare(net, block, steps);
        stepwise.complete(net, flat.data(), x, assembled);
        recomputed_some += stepwise.recomputed().empty() ? 0 : 1;
        ASSERT_EQ(assembled.cols, cols);
        for (int l = 0; l < net.num_layers(); ++l)
          ASSERT_EQ(std::memcmp(whole.act[l].data(), assembled.act[l].data(),
                                sizeof(float) * static_cast<std::size_t>(whole.act[l].rows() * cols)),
                    0)
              << "in " << in << " block " << block << " steps " << steps << " layer " << l;
      }
  EXPECT_GT(recomputed_some, 0);  // the repair was exercised, not only shapes that need none
}

TEST(StepwiseForward, RecomputesOnlyColumnsOnAnotherPath) {
  Mlp<float> net({4, 8, 3});
  depaint::nn::StepwiseForward<float> stepwise;
  stepwise.prepare(net, 10, 20);  // 200 columns, all in panels; each step's columns 8, 9 were not
  ASSERT_EQ(stepwise.recomputed().size(), 40u);
  EXPECT_EQ(stepwise.recomputed()[0], 8);
  EXPECT_EQ(stepwise.recomputed()[1], 9);
  EXPECT_EQ(stepwise.recomputed()[39], 199);
  stepwise.prepare(net, 8, 20);  // panels in both
  EXPECT_TRUE(stepwise.recomputed().empty());
  stepwise.prepare(net, 1, 6);  // matrix-vector steps: all 6 columns
  EXPECT_EQ(stepwise.recomputed().size(), 6u);
}

TEST(Mlp, NoAllocationInForwardBackward) {
  // The counter must be live, or a zero count would prove nothing.
  const long before = g_mallocs.load();
  {
    Matrix<float> m(64, 64);
    m.setZero();
    EXPECT_EQ(m.sum(), 0.0f);
  }
  ASSERT_GT(g_mallocs.load(), before);

  expect_no_alloc<float>({20, 128, 64, 5}, 200);
  expect_no_alloc<float>({20, 128, 64, 1}, 200);
  expect_no_alloc<double>({20, 128, 64, 5}, 200);
  expect_no_alloc<float>({12, 128, 64, 5}, 10);
  expect_no_alloc<double>({5, 7, 6, 3}, 6);

  // The steps' passes into one workspace and their completion allocate nothing once prepared.
  std::mt19937_64 rng(3);
  Mlp<float> net({12, 128, 64, 5});
  std::vector<float> flat(net.num_params());
  net.init(flat.data(), rng);
  const Matrix<float> x = random_matrix<float>(12, 200, rng);
  MlpWorkspace<float> ws;
  net.prepare(ws, 200);
  depaint::nn::StepwiseForward<float> stepwise;
  stepwise.prepare(net, 10, 20);
  const long start = g_mallocs.load();
  for (int t = 0; t < 20; ++t) net.forward(flat.data(), x.middleCols(10 * t, 10), ws, 10 * t);
  stepwise.complete(net, flat.data(), x, ws);
  EXPECT_EQ(g_mallocs.load() - start, 0);
  EXPECT_EQ(stepwise.recomputed().size(), 40u);
}
#endif

}  // namespace
