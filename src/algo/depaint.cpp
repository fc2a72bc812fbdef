// DePAint, top to bottom. Sections are the steps 1-6 of "one iteration t at
// agent i" (docs/algorithm.md); equation names are the paper's labels.
#include "algo/depaint.hpp"
#include "algo/depaint_agent.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <exception>
#include <limits>
#include <thread>

#include "algo/advantages.hpp"
#include "algo/figures.hpp"
#include "algo/recursive_estimator.hpp"
#include "algo/team_policy.hpp"
#include "algo/work_pool.hpp"
#include "nn/categorical.hpp"
#include "util/bytes.hpp"

namespace depaint::algo {

using Eigen::Index;
using Eigen::VectorXf;

std::vector<int> policy_layer_sizes(int state_dim, int num_actions) { return {state_dim, 128, 64, num_actions}; }
std::vector<int> critic_layer_sizes(int state_dim) { return {state_dim, 128, 64, 1}; }

namespace {

bool all_finite(const VectorXf& v) { return v.allFinite(); }

// 1 where v is inf or NaN (exponent bits all set): an integer, so the fused loops that OR it vectorize.
inline std::uint32_t non_finite_bit(float v) {
  return (std::bit_cast<std::uint32_t>(v) & 0x7f800000u) == 0x7f800000u ? 1u : 0u;
}

// Which failure the error names when several agents fail: the earliest step of
// the iteration (the estimates, then round (a), then round (b)), then the
// lowest agent, then the first quantity; the same in every backend.
int failure_order(int failure, int agent, int num_agents) {
  const int step = failure <= 2 ? 0 : failure - 2;
  return (step * num_agents + agent) * kFailureKinds + failure;
}

// Mean and standard deviation of v over the alive steps.
std::pair<double, double> alive_mean_std(const std::vector<double>& v, const std::vector<std::uint8_t>& alive,
                                         std::size_t samples) {
  double n = 0, sum = 0, sq = 0;
  for (std::size_t k = 0; k < samples; ++k)
    if (alive[k]) n += 1, sum += v[k];
  if (n == 0) return {0.0, 0.0};
  const double mean = sum / n;
  for (std::size_t k = 0; k < samples; ++k)
    if (alive[k]) sq += (v[k] - mean) * (v[k] - mean);
  return {mean, std::sqrt(sq / n)};
}

// (1/n^2) sum_{i != j} ||theta_i - theta_j||_2, each squared distance summed in
// double in element order and the pairs added in (i, j) order, whatever the
// thread count. Rows i run on the pool; four pairs share a pass over theta_i so
// the four sums' additions overlap (the serial chain of one sum was the cost).
template <typename T>
double consensus_error_of(std::span<const T* const> thetas, std::size_t d, WorkPool& pool) {
  const std::size_t n = thetas.size();
  std::vector<double> sq(n * n, 0.0);
  pool.parallel_for(static_cast<int>(n), [&](int row) {
    const auto i = static_cast<std::size_t>(row);
    const T* ti = thetas[i];
    std::size_t j = i + 1;
    for (; j + 4 <= n; j += 4) {
      const T *t0 = thetas[j], *t1 = thetas[j + 1], *t2 = thetas[j + 2], *t3 = thetas[j + 3];
      double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
      for (std::size_t e = 0; e < d; ++e) {
        const double a = ti[e];
        const double d0 = a - static_cast<double>(t0[e]), d1 = a - static_cast<double>(t1[e]);
        const double d2 = a - static_cast<double>(t2[e]), d3 = a - static_cast<double>(t3[e]);
        s0 += d0 * d0, s1 += d1 * d1, s2 += d2 * d2, s3 += d3 * d3;
      }
      sq[i * n + j] = s0, sq[i * n + j + 1] = s1, sq[i * n + j + 2] = s2, sq[i * n + j + 3] = s3;
    }
    for (; j < n; ++j) {
      const T* tj = thetas[j];
      double s0 = 0;
      for (std::size_t e = 0; e < d; ++e) {
        const double d0 = static_cast<double>(ti[e]) - static_cast<double>(tj[e]);
        s0 += d0 * d0;
      }
      sq[i * n + j] = s0;
    }
  });
  double total = 0;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) total += 2.0 * std::sqrt(sq[i * n + j]);
  return total / (static_cast<double>(n) * static_cast<double>(n));
}

// A scheduled rate's factor at iteration t of T (the initialisation, t = 0, counts as t = 1).
double schedule_factor(Schedule schedule, int t, int total) {
  if (schedule == Schedule::kConstant || total < 1) return 1.0;
  return 1.0 - static_cast<double>(std::max(t, 1) - 1) / total;
}

}  // namespace

Depaint::Depaint(const ProblemSettings& problem, const DepaintOptions& options, const env::TaskConfig& task_config,
                 comm::Communicator& comm, PrimalDualVariant variant)
    : problem_(problem),
      options_(options),
      variant_(variant),
      task_config_(task_config),
      comm_(comm),
      policy_net_({1, 1}),
      critic_net_({1, 1}) {
  num_agents_ = comm_.num_agents();
  // The task's sizes without building it; each agent then builds its own copies.
  const env::TaskShape shape = env::task_shape(task_config_);
  if (shape.num_agents != num_agents_)
    throw std::invalid_argument("the communication graph has " + std::to_string(num_agents_) +
                                " agents but the task has " + std::to_string(shape.num_agents));
  state_dim_ = shape.state_dim;
  policy_net_ = nn::Mlp<float>(policy_layer_sizes(state_dim_, shape.num_actions));
  critic_net_ = nn::Mlp<float>(critic_layer_sizes(state_dim_));
  const Index p = policy_net_.num_params();
  const Index d = p * num_agents_;
  const int horizon = problem_.horizon, batch = options_.batch;
  const std::size_t samples = static_cast<std::size_t>(horizon) * batch;

  // theta^0: the same for every agent, drawn from the run seed alone.
  VectorXf theta0(d);
  {
    std::mt19937_64 rng(mix_seed(problem_.seed, 0x7e7a0));
    for (int j = 0; j < num_agents_; ++j) policy_net_.init(theta0.data() + j * p, rng);
  }
  const bool share_dual = !options_.private_dual;
  const Index message_len = d + (share_dual ? 1 : 0);

  for (int id : comm_.local_agents()) {
    auto a = std::make_unique<Agent>();
    a->id = id;
    a->task = env::make_task(task_config_, batch, problem_.seed, static_cast<std::uint64_t>(id));
    a->constraint = a->task->constraint(id);
    a->action_rng.seed(mix_seed(problem_.seed, static_cast<std::uint64_t>(id), 0xac7));
    a->chooser = std::make_unique<SoftmaxPolicyChooser>(policy_net_, a->action_rng);
    a->theta = theta0;
    a->theta_prev = theta0;
    a->x = VectorXf::Zero(d);
    a->uhat = VectorXf::Zero(d);
    a->uhat_prev = VectorXf::Zero(d);
    a->u = VectorXf::Zero(d);
    a->ubar = VectorXf::Zero(d);
    a->lambda = a->lambda_prev = options_.lambda_init;

    std::mt19937_64 critic_rng(mix_seed(problem_.seed, static_cast<std::uint64_t>(id), 0xc217));
    a->critic_r.resize(critic_net_.num_params());
    a->critic_c.resize(critic_net_.num_params());
    critic_net_.init(a->critic_r.data(), critic_rng);
    critic_net_.init(a->critic_c.data(), critic_rng);
    a->critic_grad.resize(critic_net_.num_params());
    nn::Adam<float>::Options adam;
    adam.lr = options_.critic_lr;
    a->adam_r = std::make_unique<nn::Adam<float>>(critic_net_.num_params(), adam);
    a->adam_c = std::make_unique<nn::Adam<float>>(critic_net_.num_params(), adam);
    critic_net_.prepare(a->critic_ws, (horizon + 1) * batch);
    a->critic_out_grad.resize(1, (horizon + 1) * batch);

    a->batch.resize(horizon, batch, num_agents_, state_dim_);
    for (auto* vec : {&a->reward, &a->chat, &a->targets, &a->adv_r, &a->adv_c, &a->logp_new, &a->logp_old})
      vec->assign(samples, 0.0);
    a->values.assign(samples + batch, 0.0);
    a->log_omega.assign(batch, 0.0);
    a->return_c.assign(batch, 0.0);
    a->ws.resize(num_agents_);
    for (int j = 0; j < num_agents_; ++j) policy_net_.prepare(a->ws[j], static_cast<Index>(samples));
    a->stepwise.resize(num_agents_);
    for (auto& stepwise : a->stepwise) stepwise.prepare(policy_net_, batch, horizon);
    a->lp_new.assign(num_agents_, Eigen::MatrixXf(policy_net_.output_dim(), samples));
    a->lp_old.assign(num_agents_, Eigen::MatrixXf(policy_net_.output_dim(), samples));
    a->logits_grad.assign(num_agents_, Eigen::MatrixXf(policy_net_.output_dim(), samples));
    a->weight.assign(samples, 0.0f);
    a->x_next = VectorXf::Zero(d);
    if (options_.step_rule == StepRule::kAdam) {
      a->step_m = VectorXf::Zero(d);
      a->step_v = VectorXf::Zero(d);
      a->step_m_next = VectorXf::Zero(d);
      a->step_v_next = VectorXf::Zero(d);
    }
    if (options_.step_rule == StepRule::kNatural) prepare_natural_step(*a);  // depaint_natural.cpp
    if (options_.entropy_coef > 0) a->entropy_weight.assign(samples, 0.0f);
    if (options_.diagnostics) a->peak_cost.assign(samples + batch, 0.0);
    a->message.resize(message_len);
    a->mixed.resize(message_len);
    agents_.push_back(std::move(a));
  }
  threads_ = problem_.threads > 0 ? problem_.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads_ = std::max(1, std::min<int>(threads_, static_cast<int>(agents_.size())));
  pool_ = std::make_unique<WorkPool>(threads_);
}

Depaint::~Depaint() = default;

std::span<const float> Depaint::theta(int local_index) const {
  const auto& t = agents_.at(local_index)->theta;
  return {t.data(), static_cast<std::size_t>(t.size())};
}
double Depaint::lambda(int local_index) const { return agents_.at(local_index)->lambda; }
std::span<const float> Depaint::tracking(int local_index) const {
  const auto& x = agents_.at(local_index)->x;
  return {x.data(), static_cast<std::size_t>(x.size())};
}
std::span<const float> Depaint::momentum_estimate(int local_index) const {
  // After an update, uhat^t has moved to uhat_prev (the value the next round subtracts).
  const auto& u = agents_.at(local_index)->uhat_prev;
  return {u.data(), static_cast<std::size_t>(u.size())};
}

std::vector<float> Depaint::policy_copy(int local_index) const {
  const auto t = theta(local_index);
  return {t.begin(), t.end()};
}

AgentFigures Depaint::own_figures(int local_index) const {
  const Agent& a = *agents_.at(local_index);
  AgentFigures f = a.figures;
  f.lambda = a.lambda;
  return f;
}

// Steps 1-4 at one agent: sample, fit critics, estimate u, v and their momentum
// versions with the iteration's weight a_t (algo/recursive_estimator.hpp); a_t < 1 adds
// the importance-weighted estimate at theta^(t-1), a_t = 1 (and the initialisation) skips it.
void Depaint::sample_and_estimate(Agent& a, double weight) {
  const bool with_previous = weight < 1.0;
  const int n = num_agents_;
  const Index p = policy_net_.num_params();
  const int horizon = problem_.horizon, num_traj = options_.batch;
  const BatchShape shape{horizon, num_traj};
  const std::size_t samples = static_cast<std::size_t>(horizon) * num_traj;
  const Index cols = static_cast<Index>(samples);
  const double gamma = problem_.gamma;
  const double entropy_coef =
      options_.entropy_coef * schedule_factor(options_.entropy_schedule, iteration_, problem_.iterations);

  // 1. Sample B trajectories, every member acting from this agent's own theta_i^t.
  std::vector<const float*> members(n);
  for (int j = 0; j < n; ++j) members[j] = a.theta.data() + j * p;
  a.chooser->set_members(members);
  a.chooser->start_recording(a.ws, a.lp_new);  // the pass at theta^t that step 3 needs
  sample_episodes(*a.task, *a.chooser, a.batch, a.episodes);
  a.chooser->stop_recording();
  const RolloutBuffer& batch = a.batch;
  for (std::size_t k = 0; k < samples; ++k) a.reward[k] = batch.reward[k * n + a.id];
  penalised_utility(batch, a.id, a.constraint, problem_.peak_penalty, a.chat);
  a.figures = agent_figures(batch, a.id, a.constraint, gamma, a.chat);  // logged at the problem's M
  // What the agent learns from: Chat with factor x M (with the indicator or its ramp), or C alone
  // without the fold (Safe Dec-PG as its paper states it).
  const double learned_penalty = variant_.fold_peak ? problem_.peak_penalty * options_.peak_penalty_factor : 0.0;
  const double ramp = learned_penalty > 0 ? options_.peak_ramp : 0.0;
  if (learned_penalty != problem_.peak_penalty || ramp > 0)
    penalised_utility(batch, a.id, a.constraint, learned_penalty, a.chat, ramp);

  // 2. Critics: TD(0) regression, full batch, Adam. Then their values for the advantages.
  auto fit_and_evaluate = [&](VectorXf& params, nn::Adam<float>& adam, const std::vector<double>& x,
                              std::vector<double>& advantages) {
    const auto& states = batch.states;  // (H+1)B columns
    auto read_values = [&]() {
      critic_net_.forward(params.data(), states, a.critic_ws);
      const auto out = critic_net_.output(a.critic_ws);
      for (Index k = 0; k < out.cols(); ++k) a.values[k] = out(0, k);
    };
    for (int epoch = 0; epoch < options_.critic_epochs; ++epoch) {
      read_values();
      // REINFORCE subtracts V from a finite-horizon return-to-go, so its critic
      // treats the horizon as the end; GAE bootstraps truncated trajectories.
      td0_targets(shape, gamma, x, a.values, batch.terminal, options_.advantage == Advantage::kGae, a.targets);
      double alive = 0;
      for (std::size_t k = 0; k < samples; ++k) alive += batch.alive[k];
      if (options_.diagnostics && epoch == 0) {  // the critic's error before this iteration's fit
        double sq = 0;
        for (std::size_t k = 0; k < samples; ++k)
          if (batch.alive[k]) sq += (a.values[k] - a.targets[k]) * (a.values[k] - a.targets[k]);
        a.diag[&params == &a.critic_r ? kDiagCriticRMse : kDiagCriticCMse] = alive > 0 ? sq / alive : 0.0;
      }
      a.critic_out_grad.setZero();
      for (std::size_t k = 0; k < samples; ++k)
        if (batch.alive[k]) a.critic_out_grad(0, k) = static_cast<float>(2.0 * (a.values[k] - a.targets[k]) / alive);
      a.critic_grad.setZero();
      critic_net_.backward(params.data(), states, a.critic_out_grad, a.critic_ws, a.critic_grad.data());
      adam.step(params.data(), a.critic_grad.data());
    }
    read_values();
    if (options_.advantage == Advantage::kGae)
      gae_advantages(shape, gamma, options_.gae_lambda, x, a.values, batch.alive, batch.terminal, advantages);
    else
      reinforce_advantages(shape, gamma, x, a.values, batch.alive, advantages);
  };
  fit_and_evaluate(a.critic_r, *a.adam_r, a.reward, a.adv_r);
  fit_and_evaluate(a.critic_c, *a.adam_c, a.chat, a.adv_c);
  if (options_.diagnostics || options_.normalize_advantages) {
    const auto [mean_r, std_r] = alive_mean_std(a.adv_r, batch.alive, samples);
    const auto [mean_c, std_c] = alive_mean_std(a.adv_c, batch.alive, samples);
    a.diag[kDiagAdvRStd] = std_r;
    a.diag[kDiagAdvCStd] = std_c;
    if (options_.normalize_advantages)  // each estimator's own scale; the multiplier still weighs them
      for (std::size_t k = 0; k < samples; ++k) {
        a.adv_r[k] = (a.adv_r[k] - mean_r) / (std_r + 1e-8);
        a.adv_c[k] = (a.adv_c[k] - mean_c) / (std_c + 1e-8);
      }
  }

  // 3. Gradient estimates at theta^t (eq. obj_grad_est, util_grad_est,
  //    lagrange_grad_theta_est): u = (1/B) sum_b sum_h grad log pi(a_h|s_h) (A^R_h + lambda A^C_h).
  const auto states = batch.states.leftCols(cols);
  // Members are independent (own workspace, log-probs, gradient block) and run
  // on the pool; the joint log-probability is then summed over members in order.
  // At theta^t the sampling steps recorded the pass; only the columns whose rounding
  // differs from one pass over all samples are recomputed (nn/stepwise_forward.hpp).
  auto log_probs_of = [&](const VectorXf& theta, std::vector<Eigen::MatrixXf>& lp, std::vector<double>& joint,
                          bool recorded) {
    pool_->parallel_for(n, [&](int j) {
      if (recorded) {
        a.stepwise[j].complete(policy_net_, theta.data() + j * p, states, a.ws[j]);
        const auto logits = policy_net_.output(a.ws[j]);
        for (const Index c : a.stepwise[j].recomputed()) nn::log_softmax<float>(logits.col(c), lp[j].col(c));
      } else {
        policy_net_.forward(theta.data() + j * p, states, a.ws[j]);
        nn::log_softmax<float>(policy_net_.output(a.ws[j]), lp[j]);
      }
    });
    std::fill(joint.begin(), joint.end(), 0.0);
    for (int j = 0; j < n; ++j)
      for (std::size_t k = 0; k < samples; ++k) joint[k] += lp[j](batch.actions[k * n + j], static_cast<Index>(k));
  };
  // credit = own: only member a.id's block of the estimate is computed. The other members' blocks of
  // u and ubar are zero from the constructor and nothing else writes them, so they are not cleared.
  const bool own_credit = options_.credit == Credit::kOwn;
  auto accumulate_gradient = [&](const VectorXf& theta, std::vector<Eigen::MatrixXf>& lp, VectorXf& grad) {
    pool_->parallel_for(n, [&](int j) {
      if (own_credit && j != a.id) return;
      grad.segment(j * p, p).setZero();
      nn::weighted_log_prob_grad<float>(lp[j], batch.actions.data() + j, n, a.weight.data(), a.logits_grad[j]);
      if (options_.entropy_coef > 0)  // + coef * grad of the mean entropy (nn/categorical.hpp)
        nn::add_weighted_entropy_grad<float>(lp[j], a.entropy_weight.data(), a.logits_grad[j]);
      policy_net_.backward(theta.data() + j * p, states, a.logits_grad[j], a.ws[j], grad.data() + j * p);
    });
  };
  log_probs_of(a.theta, a.lp_new, a.logp_new, true);
  for (std::size_t k = 0; k < samples; ++k)
    a.weight[k] = batch.alive[k] ? static_cast<float>((a.adv_r[k] + a.lambda * a.adv_c[k]) / num_traj) : 0.0f;
  if (options_.entropy_coef > 0)
    for (std::size_t k = 0; k < samples; ++k)
      a.entropy_weight[k] = batch.alive[k] ? static_cast<float>(entropy_coef / num_traj) : 0.0f;
  accumulate_gradient(a.theta, a.lp_new, a.u);
  if (options_.diagnostics) record_gradient_diagnostics(a);  // depaint_diagnostics.cpp
  // v = Jhat^C - c (eq. lagrange_grad_lambda_est).
  discounted_returns(shape, gamma, a.chat, batch.alive, a.return_c);
  double mean_return_c = 0;
  for (double r : a.return_c) mean_return_c += r;
  mean_return_c /= num_traj;
  const double threshold = a.constraint.has_average ? a.constraint.average_threshold : 0.0;
  a.v = mean_return_c - threshold;
  if (variant_.dual_perturbation > 0) a.v += variant_.dual_perturbation * a.lambda;  // d/dlambda (delta/2) lambda^2

  // 4. Momentum-based variance reduction (eq. momentum_obj_grad, momentum_util_grad).
  if (!with_previous) {
    // Initialisation (uhat^0 = u^0) or beta = 1 (no momentum): uhat = u exactly.
    a.vhat = a.v;
  } else {
    // The same estimator at theta^(t-1), lambda^(t-1), on the NEW trajectories,
    // each weighted by omega(tau) = prod_h pi_{t-1}(a_h|s_h) / pi_t(a_h|s_h),
    // kept in log space and clipped there.
    log_probs_of(a.theta_prev, a.lp_old, a.logp_old, false);
    const double log_min = std::log(options_.omega_min), log_max = std::log(options_.omega_max);
    int clipped = 0;
    for (int b = 0; b < num_traj; ++b) {
      double log_w = 0;
      for (int h = 0; h < horizon; ++h) {
        const std::size_t k = batch.index(h, b);
        if (batch.alive[k]) log_w += a.logp_old[k] - a.logp_new[k];
      }
      a.log_omega[b] = std::clamp(log_w, log_min, log_max);
      if (options_.diagnostics) clipped += (log_w < log_min || log_w > log_max) ? 1 : 0;
    }
    if (options_.diagnostics) a.diag[kDiagOmegaClipRate] = static_cast<double>(clipped) / num_traj;
    double vbar_sum = 0;
    for (int b = 0; b < num_traj; ++b) vbar_sum += std::exp(a.log_omega[b]) * a.return_c[b];
    a.vbar = vbar_sum / num_traj - threshold;
    if (variant_.dual_perturbation > 0) a.vbar += variant_.dual_perturbation * a.lambda_prev;
    for (std::size_t k = 0; k < samples; ++k) {
      const double omega = std::exp(a.log_omega[k % num_traj]);
      a.weight[k] =
          batch.alive[k] ? static_cast<float>(omega * (a.adv_r[k] + a.lambda_prev * a.adv_c[k]) / num_traj) : 0.0f;
      if (options_.entropy_coef > 0)
        a.entropy_weight[k] = batch.alive[k] ? static_cast<float>(omega * entropy_coef / num_traj) : 0.0f;
    }
    accumulate_gradient(a.theta_prev, a.lp_old, a.ubar);
    a.vhat = weight * a.v + (1.0 - weight) * (a.vhat_prev + a.v - a.vbar);
  }
  const bool uhat_finite = momentum_and_tracking_message(a, weight);
  if (options_.diagnostics) a.diag[kDiagUhatNorm] = a.uhat.norm();
  // Noted, not thrown: under MPI this agent's neighbours wait for its messages,
  // so it still sends them and every agent stops together before the commit.
  // A non-finite u makes uhat non-finite (beta > 0), so u is read again only then, to name it.
  a.failure = !uhat_finite ? (!all_finite(a.u) ? 0 : 1) : !std::isfinite(a.vhat) ? 2 : -1;
}

// uhat = a_t u + (1 - a_t)(uhat^(t-1) + u - ubar) (eq. momentum_obj_grad with a_t = beta; uhat = u
// when a_t = 1), then ONE pass builds round (a)'s message x + uhat - uhat^(t-1) and checks uhat.
// uhat stays one Eigen expression: GCC contracts a * b + c * d into an FMA, and which product it
// fuses depends on the code's shape, so a hand-written loop could round otherwise (measured: the
// seeded digests moved). The message is additions only, the same bits in any loop.
bool Depaint::momentum_and_tracking_message(Agent& a, double weight) const {
  if (weight < 1.0) {
    const float w = static_cast<float>(weight);
    a.uhat = w * a.u + (1.0f - w) * (a.uhat_prev + a.u - a.ubar);
  } else {
    a.uhat = a.u;
  }
  return tracking_message(a);
}

bool Depaint::tracking_message(Agent& a) const {
  const Index d = a.theta.size();
  const float *uhat = a.uhat.data(), *uhat_prev = a.uhat_prev.data(), *x = a.x.data();
  float* message = a.message.data();
  std::uint32_t bad = 0;
  for (Index k = 0; k < d; ++k) {
    message[k] = x[k] + uhat[k] - uhat_prev[k];
    bad |= non_finite_bit(uhat[k]);
  }
  if (!options_.private_dual) a.message[d] = static_cast<float>(a.y + a.vhat - a.vhat_prev);
  return bad == 0;
}

// Steps 5-6: the two neighbour exchanges, then the commit of the new state.
void Depaint::exchange_and_update(double primal_lr) {
  const Index d = agents_.front()->theta.size();
  const bool share_dual = !options_.private_dual;
  const std::size_t len = static_cast<std::size_t>(d + (share_dual ? 1 : 0));
  std::vector<const float*> sends;
  std::vector<float*> receives;
  for (auto& a : agents_) {
    sends.push_back(a->message.data());
    receives.push_back(a->mixed.data());
  }
  auto clip = [](double value, double limit) { return limit > 0 ? std::clamp(value, -limit, limit) : value; };

  // 5. Gradient tracking (eq. theta_tracking, lambda_tracking), round (a): each agent's
  //    message x + uhat - uhat^(t-1) was built with uhat (momentum_and_tracking_message).
  comm_.mix(comm::Round::kTracking, sends, receives, len);

  // 6. Parameter update (eq. theta_update, lambda_update), round (b):
  //    theta ascends along the (clipped) tracked step; lambda descends and is projected.
  //    With step_rule = sgd one pass takes x^(t+1) out of the mix, checks it and builds the message.
  const double limit_x = options_.primal_clip, limit_y = options_.dual_clip;
  const double dual_lr = options_.eta2 * schedule_factor(options_.eta2_schedule, iteration_, problem_.iterations);
  const bool sgd = options_.step_rule == StepRule::kSgd;
  if (options_.step_rule == StepRule::kNatural) {  // its solve reads every agent's x^(t+1) first
    for (auto& a : agents_) a->x_next = a->mixed.head(d);
    natural_steps(primal_lr);  // depaint_natural.cpp
  }
  for (std::size_t k = 0; k < agents_.size(); ++k) {
    Agent& a = *agents_[k];
    a.y_next = share_dual ? static_cast<double>(a.mixed[d]) : 0.0;
    std::uint32_t bad = 0;
    if (sgd) {
      const float lr = static_cast<float>(primal_lr), hi = static_cast<float>(limit_x), lo = -hi;
      const float *mixed = a.mixed.data(), *theta = a.theta.data();
      float *x_next = a.x_next.data(), *message = a.message.data();
      if (limit_x > 0)
        for (Index e = 0; e < d; ++e) {
          const float xe = mixed[e];
          x_next[e] = xe;
          bad |= non_finite_bit(xe);
          message[e] = theta[e] + lr * std::min(std::max(xe, lo), hi);
        }
      else
        for (Index e = 0; e < d; ++e) {
          const float xe = mixed[e];
          x_next[e] = xe;
          bad |= non_finite_bit(xe);
          message[e] = theta[e] + lr * xe;
        }
    } else {
      if (options_.step_rule != StepRule::kNatural) a.x_next = a.mixed.head(d);  // natural: taken out above
      bad = all_finite(a.x_next) ? 0 : 1;
    }
    if (a.failure < 0 && bad != 0) a.failure = 3;
    if (options_.diagnostics) {
      a.diag[kDiagXNorm] = a.x_next.norm();
      a.diag[kDiagTrackingGap] = (a.x_next - a.uhat).norm();
      a.diag[kDiagClipRate] =
          limit_x > 0 ? static_cast<double>((a.x_next.array().abs() > static_cast<float>(limit_x)).count()) / d : 0.0;
    }
    if (options_.step_rule == StepRule::kAdam)
      a.message.head(d) = a.theta + static_cast<float>(primal_lr) * adam_direction(a, limit_x);
    else if (options_.step_rule == StepRule::kNatural)
      a.message.head(d) = a.theta + a.natural_step;
    if (share_dual) a.message[d] = static_cast<float>(a.lambda - dual_lr * clip(a.y_next, limit_y));
  }
  comm_.mix(comm::Round::kParameters, sends, receives, len);
  if (options_.diagnostics)
    for (auto& a : agents_)
      a->diag[kDiagStepRms] = (a->mixed.head(d) - a->theta).norm() / std::sqrt(static_cast<double>(d));

  // Check every agent, in every process, before committing any, so a failure
  // leaves all of them at theta^t (the last good state, which the run saves).
  const int n = comm_.num_agents();
  int first_failure = std::numeric_limits<int>::max();
  for (auto& a : agents_) {
    if (a->failure < 0 && !a->mixed.allFinite()) a->failure = 4;
    if (a->failure >= 0) first_failure = std::min(first_failure, failure_order(a->failure, a->id, n));
  }
  first_failure = comm_.min_over_processes(first_failure);
  if (first_failure != std::numeric_limits<int>::max()) {
    const int failure = first_failure % kFailureKinds, agent = first_failure % (n * kFailureKinds) / kFailureKinds;
    throw NonFiniteError(agent, iteration_, kFailureNames[failure]);
  }
  for (std::size_t k = 0; k < agents_.size(); ++k) {
    Agent& a = *agents_[k];
    if (a.skipping) continue;  // a straggler keeps theta, lambda, x, y and its momentum
    const double lambda_half =
        share_dual ? static_cast<double>(a.mixed[d]) : a.lambda - dual_lr * clip(a.vhat, limit_y);  // private_dual
    // Projection onto Lambda (eq. lambda_update): [0, inf), or [0, lambda_max] when bounded.
    double lambda_next = std::max(0.0, lambda_half);
    if (options_.lambda_max > 0) lambda_next = std::min(lambda_next, options_.lambda_max);
    a.theta_prev.swap(a.theta);
    a.theta = a.mixed.head(d);
    a.lambda_prev = a.lambda;
    a.lambda = lambda_next;
    a.uhat_prev.swap(a.uhat);
    a.vhat_prev = a.vhat;
    a.x.swap(a.x_next);
    a.y = a.y_next;
    if (options_.step_rule == StepRule::kAdam) {
      a.step_m.swap(a.step_m_next);
      a.step_v.swap(a.step_v_next);
      ++a.step_count;
    }
  }
}

// step_rule = adam: Adam's moments of the agent's own (clipped) tracked direction g = clip(x^(t+1)),
// m = b1 m + (1 - b1) g, v = b2 v + (1 - b2) g^2 (kept as m_next, v_next until the commit), and the
// bias-corrected step m^ / (sqrt(v^) + eps) that theta ascends along with the primal rate.
VectorXf Depaint::adam_direction(Agent& a, double limit_x) const {
  const float b1 = static_cast<float>(options_.adam_beta1), b2 = static_cast<float>(options_.adam_beta2);
  const auto g = limit_x > 0
                     ? VectorXf(a.x_next.cwiseMax(static_cast<float>(-limit_x)).cwiseMin(static_cast<float>(limit_x)))
                     : a.x_next;
  a.step_m_next = b1 * a.step_m + (1.0f - b1) * g;
  a.step_v_next = b2 * a.step_v + (1.0f - b2) * g.cwiseProduct(g);
  const double t = static_cast<double>(a.step_count + 1);
  const float c1 = static_cast<float>(1.0 - std::pow(options_.adam_beta1, t));
  const float c2 = static_cast<float>(1.0 - std::pow(options_.adam_beta2, t));
  const float eps = static_cast<float>(options_.adam_eps);
  return ((a.step_m_next / c1).array() / ((a.step_v_next / c2).array().sqrt() + eps)).matrix();
}

IterationStats Depaint::gather_stats() {
  // Logging only: team sums of private figures. Never fed back into learning.
  const std::vector<env::StepFigure>& step_figures = agents_.front()->task->step_figures();
  const std::size_t kFields = 6 + step_figures.size();  // then the task's step figures
  std::vector<std::vector<double>> local(agents_.size());
  std::vector<const double*> local_ptrs;
  for (std::size_t k = 0; k < agents_.size(); ++k) {
    const AgentFigures f = own_figures(static_cast<int>(k));
    local[k] = {f.objective, f.utility, f.constraint_violation, f.peak_violations, f.alive_steps, f.lambda};
    local[k].insert(local[k].end(), f.figures.begin(), f.figures.end());
    local_ptrs.push_back(local[k].data());
  }
  std::vector<double> all(static_cast<std::size_t>(num_agents_) * kFields);
  comm_.gather_for_logging(local_ptrs, kFields, all.data());
  std::vector<AgentFigures> team(num_agents_);
  std::vector<std::string> types(num_agents_);
  for (int i = 0; i < num_agents_; ++i) {
    const double* f = all.data() + static_cast<std::size_t>(i) * kFields;
    AgentFigures& t = team[i];
    t.objective = f[0], t.utility = f[1], t.constraint_violation = f[2], t.peak_violations = f[3];
    t.alive_steps = f[4], t.lambda = f[5];
    t.figures.assign(f + 6, f + kFields);
    types[i] = agents_.front()->task->agent_type(i);
  }
  const TeamFigures figures = combine_team_figures(team, types, step_figures, false);

  IterationStats s;
  s.iteration = iteration_;
  assign_team_figures(figures, s);
  s.lambda_mean = figures.lambda_mean;
  if (options_.diagnostics) {  // a second gather, only then: the default run's messages are unchanged
    std::vector<const double*> diag_ptrs;
    for (auto& a : agents_) diag_ptrs.push_back(a->diag.data());
    std::vector<double> diag_all(static_cast<std::size_t>(num_agents_) * kDiagnostics);
    comm_.gather_for_logging(diag_ptrs, kDiagnostics, diag_all.data());
    for (std::size_t f = 0; f < kDiagnostics; ++f) {
      double sum = 0;
      for (int i = 0; i < num_agents_; ++i) sum += diag_all[static_cast<std::size_t>(i) * kDiagnostics + f];
      s.per_type.emplace_back(kDiagNames[f], sum / num_agents_);
    }
  }
  env_steps_ += static_cast<long long>(figures.alive_steps);
  s.env_steps = env_steps_;

  // Consensus error (1/n^2) sum_ij ||theta_i - theta_j||_2 of the updated copies, on its
  // schedule (logging only; every process skips the same iterations, so the gather too).
  const int every = options_.consensus_error_every;
  if (every > 1 && iteration_ % every != 0 && iteration_ != problem_.iterations) {
    s.consensus_error = std::numeric_limits<double>::quiet_NaN();
    return s;
  }
  const std::size_t d = static_cast<std::size_t>(agents_.front()->theta.size());
  const auto n = static_cast<std::size_t>(num_agents_);
  if (agents_.size() == n) {
    // Every copy is here (in-process): read the float copies directly, no gather.
    std::vector<const float*> thetas(n);
    for (std::size_t i = 0; i < n; ++i) thetas[i] = agents_[i]->theta.data();
    s.consensus_error = consensus_error_of(std::span<const float* const>(thetas), d, *pool_);
  } else {
    // Buffers are kept between iterations: reallocating megabytes every
    // iteration cost a fifth of its time in page faults (measured with perf).
    logging_local_.resize(agents_.size() * d);
    logging_all_.resize(n * d);
    std::vector<const double*> mine_ptrs;
    for (std::size_t k = 0; k < agents_.size(); ++k) {
      double* mine = logging_local_.data() + k * d;
      for (std::size_t e = 0; e < d; ++e) mine[e] = agents_[k]->theta[static_cast<Index>(e)];
      mine_ptrs.push_back(mine);
    }
    comm_.gather_for_logging(mine_ptrs, d, logging_all_.data());
    std::vector<const double*> thetas(n);
    for (std::size_t i = 0; i < n; ++i) thetas[i] = logging_all_.data() + i * d;
    s.consensus_error = consensus_error_of(std::span<const double* const>(thetas), d, *pool_);
  }
  return s;
}

namespace {
// Run body(k) for every local agent on the pool (any agent on any thread; an
// agent's member loops inside body go to idle threads), then rethrow the first
// error by agent index. Every agent runs even when another fails, as before.
// Plain threads, not an OpenMP team: OpenMP's spinning workers cost more than the
// work on a busy 2-core machine (measured: 2 threads 3x slower than 1 under load).
template <typename Body>
void for_each_agent(int count, WorkPool& pool, Body body) {
  std::vector<std::exception_ptr> errors(count);
  pool.parallel_for(count, [&](int k) {
    try {
      body(k);
    } catch (...) {
      errors[k] = std::current_exception();
    }
  });
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
}
}  // namespace

IterationStats Depaint::initialise() {
  if (iteration_ >= 0) throw std::logic_error("Depaint::initialise called twice");
  iteration_ = 0;
  // One batch at theta^0: uhat^0 = u^0, vhat^0 = v^0; x^0 = y^0 = 0 and uhat^(-1) = 0,
  // so round (a) sends exactly uhat^0 and gives x^1 = sum_j W_ij uhat_j^0.
  for_each_agent(static_cast<int>(agents_.size()), *pool_, [&](int k) { sample_and_estimate(*agents_[k], 1.0); });
  exchange_and_update(options_.eta1_init);
  return gather_stats();
}

IterationStats Depaint::iterate() {
  if (iteration_ < 0) throw std::logic_error("Depaint::iterate before initialise");
  ++iteration_;
  const double weight = estimator_weight(options_, problem_.seed, iteration_);  // a_t: beta, storm's or page's
  for_each_agent(static_cast<int>(agents_.size()), *pool_, [&](int k) {
    Agent& a = *agents_[k];
    // A straggler (link model, comm/link_model.hpp) skips the iteration: no new
    // estimate (uhat = uhat^(t-1), so its tracking message is x itself) and no commit.
    a.skipping = comm_.skips_iteration(a.id);
    if (!a.skipping) {
      sample_and_estimate(a, weight);
    } else {
      a.uhat = a.uhat_prev;
      a.vhat = a.vhat_prev;
      a.failure = -1;
      tracking_message(a);  // x itself: uhat^(t-1) was finite, or the run had stopped
    }
  });
  exchange_and_update(options_.eta1 * schedule_factor(options_.eta1_schedule, iteration_, problem_.iterations));
  return gather_stats();
}

std::unique_ptr<TeamPolicy> depaint_team_policy(const env::TaskConfig& task_config,
                                                std::span<const std::vector<float>> thetas, bool mode_actions,
                                                std::mt19937_64& rng) {
  const env::TaskShape shape = env::task_shape(task_config);
  return softmax_team_policy(policy_layer_sizes(shape.state_dim, shape.num_actions), shape.num_agents, thetas,
                             mode_actions, rng);
}

EvaluationResult evaluate_team(const env::TaskConfig& task_config, const ProblemSettings& problem,
                               const DepaintOptions& options, std::span<const std::vector<float>> thetas, int episodes,
                               std::uint64_t seed) {
  EvaluationBatch batch(task_config, problem, episodes, seed);
  const auto team = depaint_team_policy(task_config, thetas, options.eval_mode_actions, batch.action_rng());
  return batch.run(*team);
}

}  // namespace depaint::algo
