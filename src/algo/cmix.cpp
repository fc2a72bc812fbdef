// CMIX, top to bottom: reward vector, replay, networks and loss (templated so the
// tests can check gradients in double), the trainer, and greedy evaluation.
#include "algo/cmix.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "algo/figures.hpp"
#include "algo/team_policy.hpp"

namespace depaint::algo {

using Eigen::Index;

int cmix_num_components(const CmixOptions& options, int num_agents) {
  return options.constraints == CmixConstraints::kTeam ? 2 : 1 + num_agents;
}

std::vector<int> cmix_agent_layer_sizes(const CmixOptions& options, const env::TaskShape& shape) {
  if (static_cast<int>(shape.local_observation.size()) != shape.num_agents || shape.num_agents < 1)
    throw std::invalid_argument(
        "CMIX: the task declares no local observation per agent (its agents' Q networks "
        "read their own slice of the state)");
  const int obs = shape.local_observation.front().size;
  for (int i = 1; i < shape.num_agents; ++i)
    if (shape.local_observation[static_cast<std::size_t>(i)].size != obs)
      throw std::invalid_argument("CMIX: agent " + std::to_string(i) + " observes " +
                                  std::to_string(shape.local_observation[static_cast<std::size_t>(i)].size) +
                                  " numbers but agent 0 observes " + std::to_string(obs) +
                                  " (the agents' Q networks share one layer layout)");
  return {obs, options.hidden, cmix_num_components(options, shape.num_agents) * shape.num_actions};
}

double cmix_epsilon(const CmixOptions& o, int iteration, int total_iterations) {
  const double span = o.epsilon_fraction * std::max(1, total_iterations);
  const double progress = span > 0 ? std::min(1.0, std::max(0, iteration) / span) : 1.0;
  return o.epsilon_start * std::pow(o.epsilon_end / o.epsilon_start, progress);
}

template <typename T>
int cmix_greedy_action(const T* q, int num_components, int num_actions) {
  int best = 0;
  T best_value = -std::numeric_limits<T>::infinity();
  for (int a = 0; a < num_actions; ++a) {
    T worst = q[a];
    for (int k = 1; k < num_components; ++k) worst = std::min(worst, q[k * num_actions + a]);
    if (worst > best_value) best_value = worst, best = a;  // strict: ties keep the lowest index
  }
  return best;
}
template int cmix_greedy_action<float>(const float*, int, int);
template int cmix_greedy_action<double>(const double*, int, int);

void cmix_reward_vector(const CmixOptions& o, int n, double team_reward, const double* utility,
                        const double* per_step_threshold, int peak_violations, double delta, float* out) {
  // A peak violation is taken from EVERY component, so none can look good while it lasts.
  const double peak = o.peak_weight * peak_violations;
  out[0] = static_cast<float>(team_reward - delta - peak);
  if (o.constraints == CmixConstraints::kTeam) {
    double sum = 0;
    for (int i = 0; i < n; ++i) sum += utility[i] - per_step_threshold[i];
    out[1] = static_cast<float>(sum - peak);
  } else {
    for (int i = 0; i < n; ++i) out[1 + i] = static_cast<float>(utility[i] - per_step_threshold[i] - peak);
  }
}

// ---------------------------------------------------------------- replay

ReplayBuffer::ReplayBuffer(int capacity, int state_dim, int num_agents, int num_components)
    : states(state_dim, capacity),
      next_states(state_dim, capacity),
      rewards(num_components, capacity),
      actions(static_cast<std::size_t>(capacity) * num_agents, 0),
      not_done(capacity, 0),
      capacity_(capacity),
      num_agents_(num_agents) {
  if (capacity < 1) throw std::invalid_argument("ReplayBuffer: capacity must be >= 1");
}

void ReplayBuffer::push(const float* state, const float* next_state, const int* a, const float* r, bool nd) {
  const Index S = states.rows(), K = rewards.rows();
  states.col(next_).noalias() = Eigen::Map<const Eigen::VectorXf>(state, S);
  next_states.col(next_).noalias() = Eigen::Map<const Eigen::VectorXf>(next_state, S);
  rewards.col(next_).noalias() = Eigen::Map<const Eigen::VectorXf>(r, K);
  std::copy(a, a + num_agents_, actions.begin() + static_cast<std::ptrdiff_t>(next_) * num_agents_);
  not_done[next_] = nd;
  next_ = (next_ + 1) % capacity_;
  size_ = std::min(size_ + 1, capacity_);
  ++pushed_;
}

// ---------------------------------------------------------------- model

template <typename T>
CmixModel<T>::CmixModel(const env::TaskShape& shape, const CmixOptions& o)
    : n_(shape.num_agents),
      k_(cmix_num_components(o, shape.num_agents)),
      state_dim_(shape.state_dim),
      a_(shape.num_actions),
      obs_(shape.local_observation),
      agent_(cmix_agent_layer_sizes(o, shape)),
      mixer_(shape.num_agents, shape.state_dim, cmix_num_components(o, shape.num_agents), o.mixer_embed,
             o.hyper_hidden) {}

template <typename T>
void CmixModel<T>::init(T* flat, std::mt19937_64& rng) const {
  for (int i = 0; i < n_; ++i) agent_.init(flat + i * agent_params(), rng);
  mixer_.init(flat + mixer_offset(), rng);
}

template <typename T>
void CmixModel<T>::prepare(CmixScratch<T>& s, Index capacity) const {
  s.agent_ws.resize(n_);
  for (auto& ws : s.agent_ws) agent_.prepare(ws, capacity);
  s.agent_grad.assign(n_, nn::Matrix<T>(agent_.output_dim(), capacity));
  mixer_.prepare(s.mixer_ws, capacity);
  for (auto* ev : {&s.eval_taken, &s.eval_random, &s.eval_min}) mixer_.prepare(*ev, capacity);
  for (auto* m : {&s.q_taken, &s.q_random, &s.q_min, &s.dq_taken, &s.dq_random, &s.dq_min})
    m->resize(Index{k_} * n_, capacity);
  s.argmin_k.assign(static_cast<std::size_t>(capacity) * n_, 0);
  s.greedy.assign(static_cast<std::size_t>(capacity) * n_, 0);
  s.capacity = capacity;
}

template <typename T>
void CmixModel<T>::agents_forward(const T* flat, const Eigen::Ref<const nn::Matrix<T>>& states,
                                  CmixScratch<T>& s) const {
  if (states.rows() != state_dim_ || states.cols() > s.capacity)
    throw std::invalid_argument("CmixModel: states do not match the model or the scratch");
  for (int i = 0; i < n_; ++i) agent_.forward(flat + i * agent_params(), observation(states, i), s.agent_ws[i]);
}

template <typename T>
void CmixModel<T>::greedy_qtot(const T* flat, const Eigen::Ref<const nn::Matrix<T>>& states, CmixScratch<T>& s,
                               nn::Matrix<T>& out) const {
  const Index N = states.cols();
  agents_forward(flat, states, s);
  for (int i = 0; i < n_; ++i) {
    const auto q = agent_.output(s.agent_ws[i]);
    for (Index c = 0; c < N; ++c) {
      const int a = cmix_greedy_action(q.data() + c * q.outerStride(), k_, a_);
      for (int k = 0; k < k_; ++k) s.q_taken(k * n_ + i, c) = q(k * a_ + a, c);
    }
  }
  mixer_.hyper_forward(flat + mixer_offset(), states, s.mixer_ws);
  mixer_.mix(s.mixer_ws, s.q_taken.leftCols(N), s.eval_taken);
  out = s.eval_taken.qtot.leftCols(N);
}

template <typename T>
CmixLoss CmixModel<T>::loss_and_grad(const T* flat, const CmixBatch<T>& b, double td_alpha, double loss_beta,
                                     CmixScratch<T>& s, T* grad) const {
  const Index N = b.states.cols();
  if (b.targets.rows() != k_ || b.targets.cols() != N || b.actions.size() != static_cast<std::size_t>(N) * n_ ||
      b.random_actions.size() != b.actions.size())
    throw std::invalid_argument("CmixModel::loss_and_grad: batch shapes disagree");
  agents_forward(flat, b.states, s);
  // Agent utilities fed to the mixer: taken actions (TD), random actions a~ and their
  // component-wise minimum (gap loss).
  for (int i = 0; i < n_; ++i) {
    const auto q = agent_.output(s.agent_ws[i]);
    for (Index c = 0; c < N; ++c) {
      const int a = b.actions[c * n_ + i], r = b.random_actions[c * n_ + i];
      int kmin = 0;
      for (int k = 0; k < k_; ++k) {
        s.q_taken(k * n_ + i, c) = q(k * a_ + a, c);
        s.q_random(k * n_ + i, c) = q(k * a_ + r, c);
        if (q(k * a_ + r, c) < q(kmin * a_ + r, c)) kmin = k;
      }
      s.argmin_k[c * n_ + i] = kmin;
      for (int k = 0; k < k_; ++k) s.q_min(k * n_ + i, c) = q(kmin * a_ + r, c);
    }
  }
  const T* mixer_flat = flat + mixer_offset();
  mixer_.hyper_forward(mixer_flat, b.states, s.mixer_ws);
  mixer_.mix(s.mixer_ws, s.q_taken.leftCols(N), s.eval_taken);
  mixer_.mix(s.mixer_ws, s.q_random.leftCols(N), s.eval_random);
  mixer_.mix(s.mixer_ws, s.q_min.leftCols(N), s.eval_min);

  // dL/dQtot of each evaluation, written into the evaluations' own q-sized buffers' partners.
  nn::Matrix<T> g_taken = nn::Matrix<T>::Zero(k_, N), g_random = nn::Matrix<T>::Zero(k_, N),
                g_min = nn::Matrix<T>::Zero(k_, N);
  CmixLoss loss;
  const double inv_n = 1.0 / static_cast<double>(N);
  for (Index c = 0; c < N; ++c) {
    for (int k = 0; k < k_; ++k) {
      // Optimistic weighting (OW-QMIX): full weight where Qtot underestimates the target.
      const double td = static_cast<double>(s.eval_taken.qtot(k, c)) - static_cast<double>(b.targets(k, c));
      const double w = td < 0 ? 1.0 : td_alpha;
      loss.td += w * td * td * inv_n;
      g_taken(k, c) = static_cast<T>(2.0 * w * td * inv_n);
    }
    int kr = 0, km = 0;
    for (int k = 1; k < k_; ++k) {
      if (s.eval_random.qtot(k, c) < s.eval_random.qtot(kr, c)) kr = k;
      if (s.eval_min.qtot(k, c) < s.eval_min.qtot(km, c)) km = k;
    }
    const double gap = static_cast<double>(s.eval_random.qtot(kr, c)) - static_cast<double>(s.eval_min.qtot(km, c));
    loss.gap += loss_beta * gap * gap * inv_n;
    g_random(kr, c) = static_cast<T>(2.0 * loss_beta * gap * inv_n);
    g_min(km, c) = static_cast<T>(-2.0 * loss_beta * gap * inv_n);
  }
  loss.total = loss.td + loss.gap;

  mixer_.mix_backward(s.mixer_ws, s.eval_taken, g_taken, s.dq_taken.leftCols(N));
  mixer_.mix_backward(s.mixer_ws, s.eval_random, g_random, s.dq_random.leftCols(N));
  mixer_.mix_backward(s.mixer_ws, s.eval_min, g_min, s.dq_min.leftCols(N));
  mixer_.hyper_backward(mixer_flat, b.states, s.mixer_ws, grad + mixer_offset());

  for (int i = 0; i < n_; ++i) {
    auto g = s.agent_grad[i].leftCols(N);
    g.setZero();
    for (Index c = 0; c < N; ++c) {
      const int a = b.actions[c * n_ + i], r = b.random_actions[c * n_ + i];
      T to_min = 0;
      for (int k = 0; k < k_; ++k) {
        g(k * a_ + a, c) += s.dq_taken(k * n_ + i, c);
        g(k * a_ + r, c) += s.dq_random(k * n_ + i, c);
        to_min += s.dq_min(k * n_ + i, c);  // every component was fed the same minimum
      }
      g(s.argmin_k[c * n_ + i] * a_ + r, c) += to_min;
    }
    agent_.backward(flat + i * agent_params(), observation(b.states, i), g, s.agent_ws[i], grad + i * agent_params());
  }
  return loss;
}

template class CmixModel<float>;
template class CmixModel<double>;

// ---------------------------------------------------------------- rollouts and figures

namespace {

// Epsilon-greedy on argmax_a min_k Q_i(o_i, a)_k: agent by agent, then copy by copy
// (one exploration draw per copy, a second for the random action).
class EpsilonGreedyChooser final : public ActionChooser {
 public:
  EpsilonGreedyChooser(const CmixModel<float>& model, CmixScratch<float>& scratch, std::mt19937_64& rng)
      : model_(model), scratch_(scratch), rng_(rng) {}
  void set(const float* flat, double epsilon) { flat_ = flat, epsilon_ = epsilon; }
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& states, std::span<int> actions) override {
    const int n = model_.num_agents(), K = model_.num_components(), A = model_.num_actions();
    const auto& net = model_.agent_net();
    const Index num_envs = states.cols();
    for (int i = 0; i < n; ++i) {
      net.forward(flat_ + i * model_.agent_params(), model_.observation(states, i), scratch_.agent_ws[i]);
      const auto q = net.output(scratch_.agent_ws[i]);
      for (Index b = 0; b < num_envs; ++b) {
        int a;
        if (epsilon_ > 0 && uniform01(rng_) < epsilon_)
          a = std::min(A - 1, static_cast<int>(uniform01(rng_) * A));
        else
          a = cmix_greedy_action(q.data() + b * q.outerStride(), K, A);
        actions[static_cast<std::size_t>(b) * n + i] = a;
      }
    }
  }

 private:
  const CmixModel<float>& model_;
  CmixScratch<float>& scratch_;
  std::mt19937_64& rng_;
  const float* flat_ = nullptr;
  double epsilon_ = 0;
};

// A saved CMIX team: greedy max-min Q execution, agent i on its own observation.
class CmixTeam final : public TeamPolicy {
 public:
  CmixTeam(const env::TaskConfig& task_config, const CmixOptions& options, std::span<const std::vector<float>> thetas,
           int episodes_hint, std::mt19937_64& rng)
      : model_(env::task_shape(task_config), options), chooser_(model_, scratch_, rng) {
    const int n = model_.num_agents();
    if (static_cast<int>(thetas.size()) != n)
      throw std::invalid_argument("the policy holds " + std::to_string(thetas.size()) + " agents but the task has " +
                                  std::to_string(n));
    const Index p = model_.agent_params();
    // Rebuild one flat agent block from member j of copy j (decentralized execution).
    flat_.resize(static_cast<std::size_t>(p) * n);
    for (int j = 0; j < n; ++j) {
      if (static_cast<Index>(thetas[j].size()) != p * n)
        throw std::invalid_argument("agent " + std::to_string(j) + "'s copy has " + std::to_string(thetas[j].size()) +
                                    " parameters, expected " + std::to_string(p * n));
      std::copy_n(thetas[j].begin() + j * p, p, flat_.begin() + j * p);
    }
    model_.prepare(scratch_, episodes_hint);
    chooser_.set(flat_.data(), 0.0);  // greedy
  }
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& states, std::span<int> actions) override {
    if (states.cols() > scratch_.capacity) model_.prepare(scratch_, states.cols());
    chooser_.choose(states, actions);
    last_.assign(actions.begin(), actions.end());  // sized once: no allocation after the first step
  }
  void probabilities(int member, int copy, std::span<double> out) const override {
    const int a = last_.at(static_cast<std::size_t>(copy) * model_.num_agents() + member);
    for (std::size_t k = 0; k < out.size(); ++k) out[k] = static_cast<int>(k) == a ? 1.0 : 0.0;
  }

 private:
  CmixModel<float> model_;
  CmixScratch<float> scratch_;
  EpsilonGreedyChooser chooser_;
  std::vector<float> flat_;
  std::vector<int> last_;
};

}  // namespace

std::unique_ptr<TeamPolicy> cmix_team_policy(const env::TaskConfig& task_config, const CmixOptions& options,
                                             std::span<const std::vector<float>> thetas, int episodes,
                                             std::mt19937_64& rng) {
  return std::make_unique<CmixTeam>(task_config, options, thetas, episodes, rng);
}

// ---------------------------------------------------------------- trainer

Cmix::Cmix(const ProblemSettings& problem, const CmixOptions& options, const env::TaskConfig& task_config)
    : options_(options), problem_(problem), task_config_(task_config), model_(env::task_shape(task_config), options) {
  task_ = env::make_task(task_config_, options_.episodes, problem_.seed, 0);
  num_agents_ = task_->num_agents();
  state_dim_ = task_->state_dim();
  for (int i = 0; i < num_agents_; ++i) all_agents_.push_back(i);
  components_ = model_.num_components();

  params_.resize(model_.num_params());
  {
    std::mt19937_64 rng(mix_seed(problem_.seed, 0xc3170));
    model_.init(params_.data(), rng);
  }
  target_params_ = params_;
  grad_.resize(params_.size());
  if (options_.optimizer == CmixOptimizer::kAdam) {
    nn::Adam<float>::Options o;
    o.lr = options_.lr;
    adam_ = std::make_unique<nn::Adam<float>>(params_.size(), o);
  } else {
    rmsprop_ = std::make_unique<nn::RmsProp<float>>(
        params_.size(), nn::RmsProp<float>::Options{options_.lr, options_.rms_alpha, options_.rms_eps});
  }
  replay_ = std::make_unique<ReplayBuffer>(options_.buffer_size, state_dim_, num_agents_, components_);
  model_.prepare(scratch_, options_.minibatch);
  model_.prepare(act_scratch_, options_.episodes);
  minibatch_.states.resize(state_dim_, options_.minibatch);
  minibatch_.actions.assign(static_cast<std::size_t>(options_.minibatch) * num_agents_, 0);
  minibatch_.random_actions = minibatch_.actions;
  minibatch_.targets.resize(components_, options_.minibatch);
  next_states_.resize(state_dim_, options_.minibatch);  // s' go through the target networks in one batch
  batch_.resize(problem_.horizon, options_.episodes, num_agents_, state_dim_);
  // c_i / sum_{h<H} gamma^h: the per-step share of the discounted threshold.
  double discount_sum = 0, g = 1;
  for (int h = 0; h < problem_.horizon; ++h) discount_sum += g, g *= problem_.gamma;
  for (int i = 0; i < num_agents_; ++i) {
    const auto& c = task_->constraint(i);
    per_step_threshold_.push_back(c.has_average ? c.average_threshold / discount_sum : 0.0);
  }
  explore_rng_.seed(mix_seed(problem_.seed, 0xe5b1));
  update_rng_.seed(mix_seed(problem_.seed, 0x0bda7e));
  delta_ = options_.delta_init;
}

Cmix::~Cmix() = default;

std::vector<float> Cmix::agent_params() const { return {params_.data(), params_.data() + model_.mixer_offset()}; }

void Cmix::collect() {
  EpsilonGreedyChooser chooser(model_, act_scratch_, explore_rng_);
  chooser.set(params_.data(), epsilon_);
  sample_episodes(*task_, chooser, batch_, episode_scratch_);
  const int n = num_agents_, B = options_.episodes;
  std::vector<float> reward(components_);
  std::vector<double> utility(n);
  for (int h = 0; h < batch_.horizon; ++h)
    for (int b = 0; b < B; ++b) {
      const std::size_t k = batch_.index(h, b);
      if (!batch_.alive[k]) continue;
      double team = 0;
      int violations = 0;
      for (int i = 0; i < n; ++i) {
        const std::size_t idx = k * n + i;
        const auto& c = task_->constraint(i);
        team += batch_.reward[idx];
        utility[i] = c.has_average ? batch_.utility[idx] : 0.0;
        if (batch_.peak_margin[idx] < c.peak_threshold) ++violations;
      }
      cmix_reward_vector(options_, n, team, utility.data(), per_step_threshold_.data(), violations, delta_,
                         reward.data());
      delta_ = options_.delta_tau * delta_ + (1.0 - options_.delta_tau) * team;
      const Index col = static_cast<Index>(k);
      // A time-limit truncation is not a termination: the target bootstraps there.
      replay_->push(batch_.states.col(col).data(), batch_.states.col(col + B).data(), batch_.actions.data() + k * n,
                    reward.data(), !batch_.terminal[k]);
    }
}

void Cmix::update() {
  const int n = num_agents_, N = options_.minibatch, size = replay_->size();
  std::vector<std::uint8_t> not_done(N);
  for (int c = 0; c < N; ++c) {
    const int slot = std::min(size - 1, static_cast<int>(uniform01(update_rng_) * size));
    minibatch_.states.col(c) = replay_->states.col(slot);
    std::copy_n(replay_->actions.begin() + static_cast<std::ptrdiff_t>(slot) * n, n,
                minibatch_.actions.begin() + static_cast<std::ptrdiff_t>(c) * n);
    minibatch_.targets.col(c) = replay_->rewards.col(slot);
    not_done[c] = replay_->not_done[slot];
    next_states_.col(c) = replay_->next_states.col(slot);
  }
  const int A = model_.num_actions();
  for (auto& a : minibatch_.random_actions) a = std::min(A - 1, static_cast<int>(uniform01(update_rng_) * A));
  // y_k = r_k + gamma * not_done * Qtot_k^target(s', a'), a' the target agents' greedy choice.
  model_.greedy_qtot(target_params_.data(), next_states_, scratch_, next_qtot_);
  for (int c = 0; c < N; ++c)
    if (not_done[c]) minibatch_.targets.col(c) += static_cast<float>(options_.discount) * next_qtot_.col(c);

  grad_.setZero();
  last_loss_ =
      model_.loss_and_grad(params_.data(), minibatch_, options_.td_alpha, options_.loss_beta, scratch_, grad_.data());
  if (!std::isfinite(last_loss_.total) || !grad_.allFinite())
    throw NonFiniteError(-1, iteration_, "CMIX loss or gradient (centralized learner)");
  if (options_.grad_clip > 0) {
    const double norm = grad_.cast<double>().norm();
    if (norm > options_.grad_clip) grad_ *= static_cast<float>(options_.grad_clip / norm);
  }
  if (adam_)
    adam_->step(params_.data(), grad_.data());
  else
    rmsprop_->step(params_.data(), grad_.data());
  if (!params_.allFinite()) throw NonFiniteError(-1, iteration_, "CMIX parameters (centralized learner)");
  ++updates_;
  if (updates_ % options_.target_interval == 0) target_params_ = params_;
}

IterationStats Cmix::run_iteration() {
  epsilon_ = cmix_epsilon(options_, iteration_, problem_.iterations);
  collect();
  if (replay_->size() >= options_.minibatch)
    for (int u = 0; u < options_.updates_per_iteration; ++u) update();
  const TeamFigures f = team_figures_of_batch(batch_, *task_, problem_.peak_penalty, problem_.gamma);
  env_steps_ += batch_.steps_taken;  // one per joint step
  IterationStats s;
  s.iteration = iteration_;
  s.env_steps = env_steps_;
  assign_team_figures(f, s);
  s.consensus_error = 0;  // one centralized learner: nothing to agree on
  s.lambda_mean = 0;      // no Lagrange multiplier: constraints are reward components
  return s;
}

AgentFigures Cmix::own_figures(int local_index) const {
  std::vector<double> chat(static_cast<std::size_t>(batch_.horizon) * batch_.batch);
  const auto& constraint = task_->constraint(local_index);
  penalised_utility(batch_, local_index, constraint, problem_.peak_penalty, chat);
  return agent_figures(batch_, local_index, constraint, problem_.gamma, chat);
}

IterationStats Cmix::initialise() {
  if (iteration_ >= 0) throw std::logic_error("Cmix::initialise called twice");
  iteration_ = 0;
  return run_iteration();
}

IterationStats Cmix::iterate() {
  if (iteration_ < 0) throw std::logic_error("Cmix::iterate before initialise");
  ++iteration_;
  return run_iteration();
}

// ---------------------------------------------------------------- evaluation

EvaluationResult evaluate_cmix(const env::TaskConfig& task_config, const ProblemSettings& problem,
                               const CmixOptions& options, std::span<const std::vector<float>> thetas, int episodes,
                               std::uint64_t seed) {
  // The same evaluation streams as every saved team's, so all face the same start states.
  EvaluationBatch batch(task_config, problem, episodes, seed);
  CmixTeam team(task_config, options, thetas, episodes, batch.action_rng());
  return batch.run(team);
}

}  // namespace depaint::algo
