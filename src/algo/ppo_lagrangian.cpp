// PPO-Lagrangian, top to bottom: network sizes, the two losses (templated so the
// tests check their gradients in double), the acting chooser, the learner
// (collect, advantages, minibatch updates, dual ascent), checkpoints, the saved team.
#include "algo/ppo_lagrangian.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <thread>

#include "algo/advantages.hpp"
#include "algo/team_policy.hpp"
#include "algo/work_pool.hpp"
#include "nn/categorical.hpp"
#include "util/bytes.hpp"

namespace depaint::algo {

using Eigen::Index;
using Eigen::VectorXf;

std::vector<int> ppo_actor_layer_sizes(const PpoLagrangianOptions& o, const env::TaskShape& shape) {
  if (static_cast<int>(shape.local_observation.size()) != shape.num_agents || shape.num_agents < 1)
    throw std::invalid_argument(
        "PPO-Lagrangian: the task declares no local observation per agent (each actor "
        "reads its own slice of the state)");
  const int obs = shape.local_observation.front().size;
  for (int i = 1; i < shape.num_agents; ++i)
    if (shape.local_observation[static_cast<std::size_t>(i)].size != obs)
      throw std::invalid_argument("PPO-Lagrangian: agent " + std::to_string(i) + " observes " +
                                  std::to_string(shape.local_observation[static_cast<std::size_t>(i)].size) +
                                  " numbers but agent 0 observes " + std::to_string(obs) +
                                  " (the actors share one layer layout, as policy.bin stores it)");
  return {obs, o.actor_hidden, o.actor_hidden, shape.num_actions};
}

std::vector<int> ppo_critic_layer_sizes(const PpoLagrangianOptions& o, const env::TaskShape& shape, CriticView view) {
  if (view == CriticView::kGlobalState) return {shape.state_dim, o.value_hidden, o.value_hidden, shape.num_agents};
  return {ppo_actor_layer_sizes(o, shape).front(), o.value_hidden, o.value_hidden, 1};
}

template <typename T>
PpoActorLoss ppo_actor_loss(const Eigen::Ref<const nn::Matrix<T>>& log_probs, const int* actions, const T* old_log_prob,
                            const T* advantage, double clip, double entropy_weight, T* weight, T* entropy_scratch,
                            Eigen::Ref<nn::Matrix<T>> logits_grad) {
  PpoActorLoss out;
  const Index N = log_probs.cols();
  if (N == 0) return out;
  const double inv = 1.0 / static_cast<double>(N);
  Index removed = 0;
  for (Index c = 0; c < N; ++c) {
    const double ratio = std::exp(static_cast<double>(log_probs(actions[c], c)) - static_cast<double>(old_log_prob[c]));
    const double adv = static_cast<double>(advantage[c]);
    const double plain = ratio * adv, clipped = std::clamp(ratio, 1.0 - clip, 1.0 + clip) * adv;
    out.surrogate += std::min(plain, clipped) * inv;
    // The clipped term is constant in theta: no gradient where it is the (strictly) smaller.
    const bool through_ratio = plain <= clipped;
    removed += through_ratio ? 0 : 1;
    weight[c] = through_ratio ? static_cast<T>(-ratio * adv * inv) : T(0);
    double entropy = 0;
    for (Index a = 0; a < log_probs.rows(); ++a) {
      const double lp = static_cast<double>(log_probs(a, c));
      entropy -= std::exp(lp) * lp;
    }
    out.entropy += entropy * inv;
    entropy_scratch[c] = static_cast<T>(-entropy_weight * inv);
  }
  nn::weighted_log_prob_grad<T>(log_probs, actions, 1, weight, logits_grad);
  if (entropy_weight > 0) nn::add_weighted_entropy_grad<T>(log_probs, entropy_scratch, logits_grad);
  out.total = -out.surrogate - entropy_weight * out.entropy;
  out.clipped_fraction = static_cast<double>(removed) * inv;
  return out;
}
template PpoActorLoss ppo_actor_loss<float>(const Eigen::Ref<const nn::Matrix<float>>&, const int*, const float*,
                                            const float*, double, double, float*, float*,
                                            Eigen::Ref<nn::Matrix<float>>);
template PpoActorLoss ppo_actor_loss<double>(const Eigen::Ref<const nn::Matrix<double>>&, const int*, const double*,
                                             const double*, double, double, double*, double*,
                                             Eigen::Ref<nn::Matrix<double>>);

template <typename T>
double ppo_value_loss(const Eigen::Ref<const nn::Matrix<T>>& values, const Eigen::Ref<const nn::Matrix<T>>& targets,
                      Eigen::Ref<nn::Matrix<T>> values_grad) {
  const Index N = values.cols();
  if (N == 0) return 0.0;
  const double inv = 1.0 / static_cast<double>(N);
  double loss = 0;
  for (Index c = 0; c < N; ++c)
    for (Index k = 0; k < values.rows(); ++k) {
      const double d = static_cast<double>(values(k, c)) - static_cast<double>(targets(k, c));
      loss += d * d * inv;
      values_grad(k, c) = static_cast<T>(2.0 * d * inv);
    }
  return loss;
}
template double ppo_value_loss<float>(const Eigen::Ref<const nn::Matrix<float>>&,
                                      const Eigen::Ref<const nn::Matrix<float>>&, Eigen::Ref<nn::Matrix<float>>);
template double ppo_value_loss<double>(const Eigen::Ref<const nn::Matrix<double>>&,
                                       const Eigen::Ref<const nn::Matrix<double>>&, Eigen::Ref<nn::Matrix<double>>);

double ppo_multiplier_step(double lambda, double threshold, double estimate, const PpoLagrangianOptions& o) {
  double next = std::max(0.0, lambda + o.multiplier_lr * (threshold - estimate));
  if (o.multiplier_max > 0) next = std::min(next, o.multiplier_max);
  return next;
}

namespace {
// Random streams of the learner (mix_seed(seed, purpose)).
constexpr std::uint64_t kActorStream = 0x770a, kCriticStream = 0x770c, kActionStream = 0x770e, kShuffleStream = 0x7705;
}  // namespace

std::vector<float> ppo_initial_actors(const PpoLagrangianOptions& options, const env::TaskConfig& task,
                                      std::uint64_t seed) {
  const env::TaskShape shape = env::task_shape(task);
  const nn::Mlp<float> net(ppo_actor_layer_sizes(options, shape));
  std::vector<float> flat(static_cast<std::size_t>(net.num_params()) * shape.num_agents);
  std::mt19937_64 rng(mix_seed(seed, kActorStream));
  for (int i = 0; i < shape.num_agents; ++i) net.init(flat.data() + i * net.num_params(), rng);
  return flat;
}

// ---------------------------------------------------------------- acting

void LocalSoftmaxChooser::choose(const Eigen::Ref<const Eigen::MatrixXf>& states, std::span<int> actions) {
  const int n = static_cast<int>(members_.size());
  const Index num_envs = states.cols();
  if (ws_.size() != members_.size() || (n > 0 && ws_[0].capacity < num_envs)) {
    ws_.resize(members_.size());
    for (auto& ws : ws_) net_.prepare(ws, num_envs);
    log_probs_.assign(members_.size(), Eigen::MatrixXf(net_.output_dim(), num_envs));
  }
  // Member by member (one batched forward each), then copy by copy: the draw order is part of the results.
  for (int j = 0; j < n; ++j) {
    const auto& slice = obs_[static_cast<std::size_t>(j)];
    net_.forward(members_[j], states.middleRows(slice.offset, slice.size), ws_[j]);
    nn::log_softmax<float>(net_.output(ws_[j]), log_probs_[j].leftCols(num_envs));
    for (Index b = 0; b < num_envs; ++b)
      actions[static_cast<std::size_t>(b) * n + j] = mode_actions_
                                                         ? mode_action(log_probs_[j], static_cast<int>(b))
                                                         : sample_action(log_probs_[j], static_cast<int>(b), rng_);
  }
}

// ---------------------------------------------------------------- the learner

// One agent's state (kept between iterations, checkpointed) and its scratch
// (recomputed every iteration; sized once). S = H x E samples, time-major.
struct PpoLagrangian::Agent {
  int id = 0;
  env::AgentConstraint constraint;
  VectorXf actor, actor_grad;  // P (actor parameters)
  std::unique_ptr<nn::Adam<float>> actor_adam;
  double lambda = 0;  // lambda_i >= 0
  // IPPO-L only: the agent's own critics on its observation (one head each).
  VectorXf critic_r, critic_c, critic_grad;  // Pc
  std::unique_ptr<nn::Adam<float>> adam_r, adam_c;
  nn::MlpWorkspace<float> critic_ws;  // (H+1)E columns, also minibatches

  std::vector<double> reward, utility;         // S: R_i, and Chat_i (fold_peak) or C_i
  std::vector<double> values_r, values_c;      // (H+1)E: V(s_h), h = 0..H
  std::vector<double> adv_r, adv_c;            // S: GAE advantages
  std::vector<float> target_r, target_c;       // S: value targets A + V
  std::vector<float> old_log_prob, advantage;  // S: log pi_old(a|o), A^R + lambda A^C
  nn::MlpWorkspace<float> actor_ws;            // S columns (old log-probs), also minibatches
  Eigen::MatrixXf log_probs;                   // |A| x S
  // Minibatch (cap columns).
  Eigen::MatrixXf mb_obs, mb_logits_grad, mb_targets, mb_values_grad;  // |o| x cap, |A| x cap, 1 x cap, 1 x cap
  std::vector<int> mb_actions;                                         // cap
  std::vector<float> mb_old, mb_adv, mb_weight, mb_entropy;            // cap
  PpoActorLoss last_loss;
  double discounted_utility = 0;  // Jhat_i of the dual step
};

namespace {

// Scale v down to L2 norm `limit` (<= 0: no clip); the norm summed in double in element order.
void clip_norm(VectorXf& v, double limit) {
  if (limit <= 0) return;
  double sq = 0;
  for (Index e = 0; e < v.size(); ++e) sq += static_cast<double>(v[e]) * v[e];
  const double norm = std::sqrt(sq);
  if (norm > limit) v *= static_cast<float>(limit / norm);
}

// Mean 0 and standard deviation 1 over the alive samples.
void standardize(std::vector<double>& v, const std::vector<std::uint8_t>& alive) {
  double n = 0, sum = 0, sq = 0;
  for (std::size_t k = 0; k < v.size(); ++k)
    if (alive[k]) n += 1, sum += v[k];
  if (n == 0) return;
  const double mean = sum / n;
  for (std::size_t k = 0; k < v.size(); ++k)
    if (alive[k]) sq += (v[k] - mean) * (v[k] - mean);
  const double scale = 1.0 / (std::sqrt(sq / n) + 1e-8);
  for (std::size_t k = 0; k < v.size(); ++k) v[k] = alive[k] ? (v[k] - mean) * scale : 0.0;
}

nn::Adam<float>::Options adam_options(double lr) {
  nn::Adam<float>::Options o;
  o.lr = lr;
  return o;
}

}  // namespace

PpoLagrangian::PpoLagrangian(CriticView view, const ProblemSettings& problem, const PpoLagrangianOptions& options,
                             const env::TaskConfig& task_config)
    : view_(view),
      problem_(problem),
      options_(options),
      task_config_(task_config),
      actor_net_(ppo_actor_layer_sizes(options, env::task_shape(task_config))),
      critic_net_(ppo_critic_layer_sizes(options, env::task_shape(task_config), view)) {
  const env::TaskShape shape = env::task_shape(task_config_);
  n_ = shape.num_agents;
  state_dim_ = shape.state_dim;
  num_actions_ = shape.num_actions;
  obs_ = shape.local_observation;
  const int H = problem_.horizon, E = options_.rollouts;
  const std::size_t S = static_cast<std::size_t>(H) * E;
  const Index cols = static_cast<Index>(H + 1) * E;
  const Index cap = (static_cast<Index>(S) + options_.minibatches - 1) / options_.minibatches;
  task_ = env::make_task(task_config_, E, problem_.seed, 0);
  batch_.resize(H, E, n_, state_dim_);
  alive_samples_.reserve(S);
  for (int i = 0; i < n_; ++i) all_agents_.push_back(i);

  const std::vector<float> actors = ppo_initial_actors(options_, task_config_, problem_.seed);
  const Index p = actor_net_.num_params(), pc = critic_net_.num_params();
  const int obs = actor_net_.input_dim();
  std::mt19937_64 critic_rng(mix_seed(problem_.seed, kCriticStream));
  if (view_ == CriticView::kGlobalState) {
    critic_r_.resize(pc);
    critic_c_.resize(pc);
    critic_net_.init(critic_r_.data(), critic_rng);
    critic_net_.init(critic_c_.data(), critic_rng);
    critic_grad_.resize(pc);
    adam_r_ = std::make_unique<nn::Adam<float>>(pc, adam_options(options_.value_lr));
    adam_c_ = std::make_unique<nn::Adam<float>>(pc, adam_options(options_.value_lr));
    critic_net_.prepare(critic_ws_, std::max(cols, cap));
    mb_states_.resize(state_dim_, cap);
    mb_targets_.resize(n_, cap);
    mb_values_grad_.resize(n_, cap);
  }
  for (int i = 0; i < n_; ++i) {
    auto a = std::make_unique<Agent>();
    a->id = i;
    a->constraint = task_->constraint(i);
    a->actor = Eigen::Map<const VectorXf>(actors.data() + i * p, p);
    a->actor_grad.resize(p);
    a->actor_adam = std::make_unique<nn::Adam<float>>(p, adam_options(options_.actor_lr));
    a->lambda = options_.multiplier_init;
    if (view_ == CriticView::kOwnObservation) {
      a->critic_r.resize(pc);
      a->critic_c.resize(pc);
      critic_net_.init(a->critic_r.data(), critic_rng);
      critic_net_.init(a->critic_c.data(), critic_rng);
      a->critic_grad.resize(pc);
      a->adam_r = std::make_unique<nn::Adam<float>>(pc, adam_options(options_.value_lr));
      a->adam_c = std::make_unique<nn::Adam<float>>(pc, adam_options(options_.value_lr));
      critic_net_.prepare(a->critic_ws, std::max(cols, cap));
      a->mb_targets.resize(1, cap);
      a->mb_values_grad.resize(1, cap);
    }
    for (auto* v : {&a->reward, &a->utility, &a->adv_r, &a->adv_c}) v->assign(S, 0.0);
    for (auto* v : {&a->values_r, &a->values_c}) v->assign(static_cast<std::size_t>(cols), 0.0);
    for (auto* v : {&a->target_r, &a->target_c, &a->old_log_prob, &a->advantage}) v->assign(S, 0.0f);
    actor_net_.prepare(a->actor_ws, std::max(static_cast<Index>(S), cap));
    a->log_probs.resize(num_actions_, static_cast<Index>(S));
    a->mb_obs.resize(obs, cap);
    a->mb_logits_grad.resize(num_actions_, cap);
    a->mb_actions.assign(static_cast<std::size_t>(cap), 0);
    for (auto* v : {&a->mb_old, &a->mb_adv, &a->mb_weight, &a->mb_entropy})
      v->assign(static_cast<std::size_t>(cap), 0.0f);
    agents_.push_back(std::move(a));
  }
  action_rng_.seed(mix_seed(problem_.seed, kActionStream));
  shuffle_rng_.seed(mix_seed(problem_.seed, kShuffleStream));
  chooser_ = std::make_unique<LocalSoftmaxChooser>(actor_net_, obs_, action_rng_);
  std::vector<const float*> members;
  for (auto& a : agents_) members.push_back(a->actor.data());  // stable: the vectors are never resized
  chooser_->set_members(members);
  int threads = problem_.threads > 0 ? problem_.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::max(1, std::min(threads, n_));
  pool_ = std::make_unique<WorkPool>(threads);
  update_agent_ = [this](int i) { update_agent(i); };
}

PpoLagrangian::~PpoLagrangian() = default;

double PpoLagrangian::lambda(int agent) const { return agents_.at(static_cast<std::size_t>(agent))->lambda; }
const PpoActorLoss& PpoLagrangian::last_actor_loss(int agent) const {
  return agents_.at(static_cast<std::size_t>(agent))->last_loss;
}

std::vector<float> PpoLagrangian::policy_copy(int) const {
  std::vector<float> flat;
  flat.reserve(static_cast<std::size_t>(actor_net_.num_params()) * n_);
  for (const auto& a : agents_) flat.insert(flat.end(), a->actor.data(), a->actor.data() + a->actor.size());
  return flat;
}

AgentFigures PpoLagrangian::own_figures(int local_index) const {
  // Scored as every learner is: the peak penalty M in Chat whatever fold_peak says.
  std::vector<double> chat(static_cast<std::size_t>(batch_.horizon) * batch_.batch);
  const auto& constraint = task_->constraint(local_index);
  penalised_utility(batch_, local_index, constraint, problem_.peak_penalty, chat);
  AgentFigures f = agent_figures(batch_, local_index, constraint, problem_.gamma, chat);
  f.lambda = agents_.at(static_cast<std::size_t>(local_index))->lambda;
  return f;
}

void PpoLagrangian::collect() {
  sample_episodes(*task_, *chooser_, batch_, episode_scratch_);
  env_steps_ += batch_.steps_taken;  // joint steps, as CMIX counts them
}

// Per agent: costs, critic values, GAE advantages and value targets, the hybrid
// advantage at this iteration's lambda, the old log-probabilities, Jhat_i.
void PpoLagrangian::estimate_advantages() {
  const int H = problem_.horizon, E = options_.rollouts;
  const std::size_t S = static_cast<std::size_t>(H) * E;
  const BatchShape shape{H, E};
  const double gamma = problem_.gamma;
  const auto& states = batch_.states;  // state_dim x (H+1)E
  if (view_ == CriticView::kGlobalState) {
    critic_net_.forward(critic_r_.data(), states, critic_ws_);
    for (int i = 0; i < n_; ++i) {
      const auto out = critic_net_.output(critic_ws_);
      auto& v = agents_[i]->values_r;
      for (Index k = 0; k < out.cols(); ++k) v[k] = out(i, k);
    }
    critic_net_.forward(critic_c_.data(), states, critic_ws_);
    for (int i = 0; i < n_; ++i) {
      const auto out = critic_net_.output(critic_ws_);
      auto& v = agents_[i]->values_c;
      for (Index k = 0; k < out.cols(); ++k) v[k] = out(i, k);
    }
  }
  pool_->parallel_for(n_, [&](int i) {
    Agent& a = *agents_[i];
    const auto& slice = obs_[static_cast<std::size_t>(i)];
    const auto own = states.middleRows(slice.offset, slice.size);
    for (std::size_t k = 0; k < S; ++k) a.reward[k] = batch_.reward[k * n_ + i];
    penalised_utility(batch_, i, a.constraint, options_.fold_peak ? problem_.peak_penalty : 0.0, a.utility);
    if (view_ == CriticView::kOwnObservation) {
      for (auto [params, values] : {std::pair{&a.critic_r, &a.values_r}, std::pair{&a.critic_c, &a.values_c}}) {
        critic_net_.forward(params->data(), own, a.critic_ws);
        const auto out = critic_net_.output(a.critic_ws);
        for (Index k = 0; k < out.cols(); ++k) (*values)[k] = out(0, k);
      }
    }
    gae_advantages(shape, gamma, options_.advantage_lambda, a.reward, a.values_r, batch_.alive, batch_.terminal,
                   a.adv_r);
    gae_advantages(shape, gamma, options_.advantage_lambda, a.utility, a.values_c, batch_.alive, batch_.terminal,
                   a.adv_c);
    for (std::size_t k = 0; k < S; ++k) {
      a.target_r[k] = static_cast<float>(a.adv_r[k] + a.values_r[k]);
      a.target_c[k] = static_cast<float>(a.adv_c[k] + a.values_c[k]);
    }
    if (options_.standardize_advantages) {
      standardize(a.adv_r, batch_.alive);
      standardize(a.adv_c, batch_.alive);
    }
    // A^R - lambda A^cost with cost = -Chat: the ascent direction of R + lambda (C - c).
    for (std::size_t k = 0; k < S; ++k) a.advantage[k] = static_cast<float>(a.adv_r[k] + a.lambda * a.adv_c[k]);
    actor_net_.forward(a.actor.data(), own.leftCols(static_cast<Index>(S)), a.actor_ws);
    nn::log_softmax<float>(actor_net_.output(a.actor_ws), a.log_probs);
    for (std::size_t k = 0; k < S; ++k)
      a.old_log_prob[k] = a.log_probs(batch_.actions[k * n_ + i], static_cast<Index>(k));
    double j = 0, discount = 1;
    for (int h = 0; h < H; ++h, discount *= gamma)
      for (int b = 0; b < E; ++b) j += discount * a.utility[batch_.index(h, b)];  // 0 where not alive
    a.discounted_utility = j / E;
  });
}

// One agent's minibatch step: its actor, and with IPPO-L its two critics, on its own buffers.
void PpoLagrangian::update_agent(int i) {
  const std::span<const int> samples = minibatch_;
  const Index N = static_cast<Index>(samples.size());
  Agent& a = *agents_[i];
  const auto& slice = obs_[static_cast<std::size_t>(i)];
  for (Index c = 0; c < N; ++c) {
    const auto k = static_cast<std::size_t>(samples[c]);
    a.mb_obs.col(c) = batch_.states.col(static_cast<Index>(k)).segment(slice.offset, slice.size);
    a.mb_actions[c] = batch_.actions[k * n_ + i];
    a.mb_old[c] = a.old_log_prob[k];
    a.mb_adv[c] = a.advantage[k];
  }
  const auto obs = a.mb_obs.leftCols(N);
  actor_net_.forward(a.actor.data(), obs, a.actor_ws);
  auto lp = a.log_probs.leftCols(N);
  nn::log_softmax<float>(actor_net_.output(a.actor_ws), lp);
  a.last_loss = ppo_actor_loss<float>(lp, a.mb_actions.data(), a.mb_old.data(), a.mb_adv.data(), options_.clip,
                                      options_.entropy_weight, a.mb_weight.data(), a.mb_entropy.data(),
                                      a.mb_logits_grad.leftCols(N));
  a.actor_grad.setZero();
  actor_net_.backward(a.actor.data(), obs, a.mb_logits_grad.leftCols(N), a.actor_ws, a.actor_grad.data());
  if (!std::isfinite(a.last_loss.total) || !a.actor_grad.allFinite())
    throw NonFiniteError(i, iteration_, "PPO-Lagrangian actor loss or gradient");
  clip_norm(a.actor_grad, options_.max_grad_norm);
  a.actor_adam->step(a.actor.data(), a.actor_grad.data());
  if (view_ != CriticView::kOwnObservation) return;
  for (auto [params, adam, targets] :
       {std::tuple{&a.critic_r, a.adam_r.get(), &a.target_r}, std::tuple{&a.critic_c, a.adam_c.get(), &a.target_c}}) {
    for (Index c = 0; c < N; ++c) a.mb_targets(0, c) = (*targets)[static_cast<std::size_t>(samples[c])];
    critic_net_.forward(params->data(), obs, a.critic_ws);
    const double loss =
        ppo_value_loss<float>(critic_net_.output(a.critic_ws), a.mb_targets.leftCols(N), a.mb_values_grad.leftCols(N));
    a.critic_grad.setZero();
    critic_net_.backward(params->data(), obs, a.mb_values_grad.leftCols(N), a.critic_ws, a.critic_grad.data());
    if (!std::isfinite(loss) || !a.critic_grad.allFinite())
      throw NonFiniteError(i, iteration_, "IPPO-Lagrangian critic loss or gradient");
    clip_norm(a.critic_grad, options_.max_grad_norm);
    adam->step(params->data(), a.critic_grad.data());
  }
}

// One minibatch: every agent's actor (and IPPO-L's critics) on the pool, each on
// its own buffers; MAPPO-L's centralized critics after, on this thread.
void PpoLagrangian::update_minibatch(std::span<const int> samples) {
  const Index N = static_cast<Index>(samples.size());
  if (N == 0) return;
  minibatch_ = samples;
  pool_->parallel_for(n_, update_agent_);  // built once: no allocation per minibatch
  if (view_ != CriticView::kGlobalState) return;
  for (Index c = 0; c < N; ++c) mb_states_.col(c) = batch_.states.col(samples[c]);
  const auto states = mb_states_.leftCols(N);
  for (auto [params, adam, reward] :
       {std::tuple{&critic_r_, adam_r_.get(), true}, std::tuple{&critic_c_, adam_c_.get(), false}}) {
    for (int i = 0; i < n_; ++i) {
      const auto& t = reward ? agents_[i]->target_r : agents_[i]->target_c;
      for (Index c = 0; c < N; ++c) mb_targets_(i, c) = t[static_cast<std::size_t>(samples[c])];
    }
    critic_net_.forward(params->data(), states, critic_ws_);
    const double loss =
        ppo_value_loss<float>(critic_net_.output(critic_ws_), mb_targets_.leftCols(N), mb_values_grad_.leftCols(N));
    critic_grad_.setZero();
    critic_net_.backward(params->data(), states, mb_values_grad_.leftCols(N), critic_ws_, critic_grad_.data());
    if (!std::isfinite(loss) || !critic_grad_.allFinite())
      throw NonFiniteError(-1, iteration_, "MAPPO-Lagrangian centralized critic loss or gradient");
    clip_norm(critic_grad_, options_.max_grad_norm);
    adam->step(params->data(), critic_grad_.data());
  }
}

void PpoLagrangian::update_multipliers() {
  for (auto& a : agents_) {
    const double threshold = a->constraint.has_average ? a->constraint.average_threshold : 0.0;
    a->lambda = ppo_multiplier_step(a->lambda, threshold, a->discounted_utility, options_);
  }
}

IterationStats PpoLagrangian::run_iteration() {
  collect();
  const TeamFigures figures = team_figures_of_batch(batch_, *task_, problem_.peak_penalty, problem_.gamma);
  estimate_advantages();
  alive_samples_.clear();
  const int S = problem_.horizon * options_.rollouts;
  for (int k = 0; k < S; ++k)
    if (batch_.alive[static_cast<std::size_t>(k)]) alive_samples_.push_back(k);
  const std::size_t N = alive_samples_.size(), M = static_cast<std::size_t>(options_.minibatches);
  for (int epoch = 0; epoch < options_.epochs; ++epoch) {
    // Fisher-Yates with the portable uniform01, so every platform draws the same order.
    for (std::size_t k = N; k > 1; --k) {
      const auto j = std::min(k - 1, static_cast<std::size_t>(uniform01(shuffle_rng_) * static_cast<double>(k)));
      std::swap(alive_samples_[k - 1], alive_samples_[j]);
    }
    for (std::size_t m = 0; m < M; ++m) {
      const std::size_t begin = N * m / M, end = N * (m + 1) / M;
      update_minibatch(std::span<const int>(alive_samples_.data() + begin, end - begin));
    }
  }
  update_multipliers();
  IterationStats s;
  s.iteration = iteration_;
  s.env_steps = env_steps_;
  assign_team_figures(figures, s);
  s.consensus_error = 0;  // no copies to agree on: every actor is its own agent's
  double lambda_sum = 0;
  for (const auto& a : agents_) lambda_sum += a->lambda;
  s.lambda_mean = lambda_sum / n_;
  return s;
}

IterationStats PpoLagrangian::initialise() {
  if (iteration_ >= 0) throw std::logic_error("PpoLagrangian::initialise called twice");
  iteration_ = 0;
  return run_iteration();
}

IterationStats PpoLagrangian::iterate() {
  if (iteration_ < 0) throw std::logic_error("PpoLagrangian::iterate before initialise");
  ++iteration_;
  return run_iteration();
}

// ---------------------------------------------------------------- checkpoints

namespace {

constexpr std::uint32_t kRecordTag = 0x70706c31;  // "ppl1"

struct FieldWriter {
  util::ByteWriter w;
  void operator()(VectorXf& v) { w.array(v.data(), static_cast<std::size_t>(v.size())); }
  void operator()(nn::Adam<float>& a) {
    (*this)(a.first_moment());
    (*this)(a.second_moment());
    w.pod<long>(a.steps_taken());
  }
  void operator()(double& d) { w.pod(d); }
  void operator()(int& i) { w.pod(i); }
  void operator()(long long& i) { w.pod(i); }
  void operator()(std::mt19937_64& g) { w.rng(g); }
  void operator()(env::BatchedTask& t) { w.blob(t.save_state()); }
};

struct FieldReader {
  util::ByteReader r;
  void operator()(VectorXf& v) { r.array(v.data(), static_cast<std::size_t>(v.size())); }
  void operator()(nn::Adam<float>& a) {
    (*this)(a.first_moment());
    (*this)(a.second_moment());
    a.set_steps_taken(r.pod<long>());
  }
  void operator()(double& d) { d = r.pod<double>(); }
  void operator()(int& i) { i = r.pod<int>(); }
  void operator()(long long& i) { i = r.pod<long long>(); }
  void operator()(std::mt19937_64& g) { r.rng(g); }
  void operator()(env::BatchedTask& t) { t.load_state(r.blob()); }
};

}  // namespace

// The one list of what the team's record holds (agent 0's checkpoint), for saving and loading.
template <class Visit>
void PpoLagrangian::visit_team_fields(Visit& visit) {
  visit(iteration_);
  visit(env_steps_);
  visit(*task_);
  visit(action_rng_);
  visit(shuffle_rng_);
  if (view_ == CriticView::kGlobalState) {
    visit(critic_r_);
    visit(critic_c_);
    visit(*adam_r_);
    visit(*adam_c_);
  }
}

// The one list of what agent a's own record holds.
template <class Visit>
void PpoLagrangian::visit_agent_fields(Agent& a, Visit& visit) {
  visit(a.actor);
  visit(*a.actor_adam);
  visit(a.lambda);
  if (view_ == CriticView::kOwnObservation) {
    visit(a.critic_r);
    visit(a.critic_c);
    visit(*a.adam_r);
    visit(*a.adam_c);
  }
}

std::string PpoLagrangian::save_agent_state(int local_index) const {
  auto& self = const_cast<PpoLagrangian&>(*this);  // the visitors only read when writing
  FieldWriter writer;
  writer.w.pod(kRecordTag);
  writer.w.pod(static_cast<int>(view_));
  writer.w.pod(local_index);
  if (local_index == 0) self.visit_team_fields(writer);
  self.visit_agent_fields(*self.agents_.at(static_cast<std::size_t>(local_index)), writer);
  return writer.w.take();
}

void PpoLagrangian::load_agent_state(int local_index, std::string_view bytes) {
  const std::string what = "PPO-Lagrangian checkpoint of agent " + std::to_string(local_index);
  FieldReader reader{util::ByteReader(bytes, what)};
  if (reader.r.pod<std::uint32_t>() != kRecordTag || reader.r.pod<int>() != static_cast<int>(view_) ||
      reader.r.pod<int>() != local_index)
    throw std::runtime_error(what + ": not a record of this learner and agent");
  if (local_index == 0) visit_team_fields(reader);
  visit_agent_fields(*agents_.at(static_cast<std::size_t>(local_index)), reader);
  reader.r.expect_end();
}

// ---------------------------------------------------------------- the saved team

namespace {

class PpoTeam final : public TeamPolicy {
 public:
  PpoTeam(const env::TaskShape& shape, const PpoLagrangianOptions& options, std::span<const std::vector<float>> thetas,
          bool mode_actions, std::mt19937_64& rng)
      : net_(ppo_actor_layer_sizes(options, shape)), chooser_(net_, shape.local_observation, rng) {
    chooser_.set_mode_actions(mode_actions);
    chooser_.set_members(member_blocks(thetas, shape.num_agents, net_.num_params()));
  }
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& states, std::span<int> actions) override {
    chooser_.choose(states, actions);
  }
  void probabilities(int member, int copy, std::span<double> out) const override {
    for (std::size_t a = 0; a < out.size(); ++a)
      out[a] = std::exp(static_cast<double>(chooser_.log_probs(member)(static_cast<Index>(a), copy)));
  }

 private:
  nn::Mlp<float> net_;
  LocalSoftmaxChooser chooser_;
};

}  // namespace

std::unique_ptr<TeamPolicy> ppo_team_policy(const env::TaskConfig& task_config, const PpoLagrangianOptions& options,
                                            std::span<const std::vector<float>> thetas, bool mode_actions,
                                            std::mt19937_64& rng) {
  return std::make_unique<PpoTeam>(env::task_shape(task_config), options, thetas, mode_actions, rng);
}

}  // namespace depaint::algo
