#include "algo/rollout.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "nn/categorical.hpp"

namespace depaint::algo {

void RolloutBuffer::resize(int h, int b, int n, int state_dim) {
  horizon = h;
  batch = b;
  num_agents = n;
  const std::size_t steps = static_cast<std::size_t>(h) * b;
  states.resize(state_dim, (h + 1) * b);
  actions.assign(steps * n, 0);
  reward.assign(steps * n, 0.0);
  utility.assign(steps * n, 0.0);
  peak_margin.assign(steps * n, 0.0);
  alive.assign(steps, 0);
  terminal.assign(steps, 0);
  figures.assign(steps * num_figures, 0.0);
}

int sample_action(const Eigen::MatrixXf& log_probs, int col, std::mt19937_64& rng) {
  const double u = uniform01(rng);
  double cumulative = 0.0;
  const int num_actions = static_cast<int>(log_probs.rows());
  for (int a = 0; a < num_actions - 1; ++a) {
    cumulative += std::exp(static_cast<double>(log_probs(a, col)));
    if (u < cumulative) return a;
  }
  return num_actions - 1;  // also absorbs rounding when the probabilities sum to just under 1
}

int mode_action(const Eigen::MatrixXf& log_probs, int col) {
  int best = 0;
  for (int a = 1; a < static_cast<int>(log_probs.rows()); ++a)
    if (log_probs(a, col) > log_probs(best, col)) best = a;
  return best;
}

void SoftmaxPolicyChooser::set_members(std::span<const float* const> member_params) {
  members_.assign(member_params.begin(), member_params.end());
}

void SoftmaxPolicyChooser::start_recording(std::span<nn::MlpWorkspace<float>> ws,
                                           std::span<Eigen::MatrixXf> log_probs) {
  if (ws.size() != members_.size() || log_probs.size() != members_.size())
    throw std::invalid_argument("SoftmaxPolicyChooser::start_recording: one workspace and log-prob matrix per member");
  record_ws_ = ws;
  record_log_probs_ = log_probs;
  record_cols_ = 0;
}

void SoftmaxPolicyChooser::choose(const Eigen::Ref<const Eigen::MatrixXf>& states, std::span<int> actions) {
  const int n = static_cast<int>(members_.size());
  const Eigen::Index num_envs = states.cols();
  const bool recording = !record_ws_.empty();
  if (!recording && (ws_.size() != members_.size() || (n > 0 && ws_[0].capacity < num_envs))) {
    ws_.resize(members_.size());
    for (auto& ws : ws_) net_.prepare(ws, num_envs);
    log_probs_.assign(members_.size(), Eigen::MatrixXf(net_.output_dim(), num_envs));
  }
  // Member by member (one batched forward each), then copy by copy: the draw order is part of the results.
  const Eigen::Index first = recording ? record_cols_ : 0;
  for (int j = 0; j < n; ++j) {
    Eigen::MatrixXf& log_probs = recording ? record_log_probs_[j] : log_probs_[j];
    if (recording) {
      if (first + num_envs > log_probs.cols())
        throw std::logic_error("SoftmaxPolicyChooser: more steps than the recording was prepared for");
      net_.forward(members_[j], states, record_ws_[j], first);
      nn::log_softmax<float>(record_ws_[j].act.back().middleCols(first, num_envs),
                             log_probs.middleCols(first, num_envs));
    } else {
      net_.forward(members_[j], states, ws_[j]);
      nn::log_softmax<float>(net_.output(ws_[j]), log_probs);
    }
    for (Eigen::Index b = 0; b < num_envs; ++b) {
      const int col = static_cast<int>(first + b);
      actions[static_cast<std::size_t>(b) * n + j] =
          mode_actions_ ? mode_action(log_probs, col) : sample_action(log_probs, col, rng_);
    }
  }
  if (recording) record_cols_ += num_envs;
}

void sample_episodes(env::BatchedTask& task, ActionChooser& chooser, RolloutBuffer& out, EpisodeScratch& scratch,
                     StepObserver* observer) {
  const int n = task.num_agents();
  const int num_envs = task.num_envs();
  const int horizon = out.horizon;
  const std::size_t row = static_cast<std::size_t>(num_envs) * n;  // one step's B x n values
  env::EpisodeStepper& episodes = scratch.episodes;
  const int nf = static_cast<int>(task.step_figures().size());
  if (episodes.num_envs() != num_envs || episodes.horizon() != horizon || scratch.step_actions.size() != row ||
      scratch.step_out.figures.size() != static_cast<std::size_t>(num_envs) * nf) {
    scratch.step_actions.assign(row, 0);
    episodes.resize(num_envs, horizon);
    scratch.step_out.resize(num_envs, n, nf);
  }
  if (out.num_figures != nf) {  // first use with this task: the figures' width is the task's
    out.num_figures = nf;
    out.figures.assign(static_cast<std::size_t>(horizon) * num_envs * nf, 0.0);
  }
  task.reset();
  episodes.start();
  out.steps_taken = 0;
  if (observer != nullptr) observer->after_reset(task);

  const env::StepOutput& step = scratch.step_out;
  for (int h = 0; h < horizon; ++h) {
    auto state_block = out.states.middleCols(static_cast<Eigen::Index>(h) * num_envs, num_envs);
    task.observe(state_block);
    chooser.choose(state_block, scratch.step_actions);
    episodes.step(task, scratch.step_actions.data(), scratch.step_out);
    if (observer != nullptr) observer->after_step(h, task, scratch.step_actions, step, episodes);

    // Step h of every copy is the block out.index(h, 0) * n .. + B * n, laid out as the task's B x n.
    const std::size_t at = out.index(h, 0) * n;
    std::copy(scratch.step_actions.begin(), scratch.step_actions.end(), out.actions.begin() + at);
    episodes.mask(step.reward, n, std::span(out.reward).subspan(at, row));
    episodes.mask(step.utility, n, std::span(out.utility).subspan(at, row));
    std::copy(step.peak_margin.begin(), step.peak_margin.end(),
              out.peak_margin.begin() + at);  // not masked: read with `alive`
    for (int b = 0; b < num_envs; ++b) {
      const std::size_t k = out.index(h, b);
      out.alive[k] = episodes.alive()[b];
      out.terminal[k] = episodes.terminated()[b];
      for (int f = 0; f < nf; ++f)
        out.figures[k * nf + f] = episodes.masked(b, step.figures[static_cast<std::size_t>(b) * nf + f]);
    }
    out.steps_taken += episodes.alive_count();
  }
  task.observe(out.states.middleCols(static_cast<Eigen::Index>(horizon) * num_envs, num_envs));
}

}  // namespace depaint::algo
