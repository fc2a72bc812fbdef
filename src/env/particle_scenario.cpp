// The particle scenario base: the loops, checkpoints and views every particle task shares.
#include "env/particle_scenario.hpp"

#include <algorithm>
#include <stdexcept>

#include "env/state_bytes.hpp"
#include "util/random.hpp"

namespace depaint::env {

namespace {

// Unit force direction per discrete action (0:-x 1:+x 2:-y 3:+y 4:none), for
// turning the learners' actions into forces when scripted bodies add their own.
constexpr double kDir[kParticleActions][2] = {{-1, 0}, {1, 0}, {0, -1}, {0, 1}, {0, 0}};

}  // namespace

ParticleScenario::ParticleScenario(std::string name, int num_envs, std::uint64_t seed, std::uint64_t stream)
    : name_(std::move(name)) {
  if (num_envs < 1) throw std::invalid_argument("num_envs must be >= 1, got " + std::to_string(num_envs));
  data_.num_envs = num_envs;
  rng_.reserve(static_cast<std::size_t>(num_envs));
  for (int b = 0; b < num_envs; ++b) rng_.emplace_back(util::mix_seed(seed, stream, static_cast<std::uint64_t>(b)));
}

void ParticleScenario::init(Bodies bodies) {
  model_ = std::move(bodies.model);
  if (bodies.learners < 1 || bodies.learners > model_.num_agents)
    throw std::logic_error(name_ + ": a scenario needs 1 <= learners <= moving bodies");
  if (bodies.types.size() != static_cast<std::size_t>(model_.num_agents) ||
      bodies.constraints.size() != static_cast<std::size_t>(bodies.learners) ||
      bodies.state_sizes.size() != bodies.state_size_names.size())
    throw std::logic_error(name_ + ": a scenario's body types, constraints or state sizes do not match its bodies");
  data_.resize(model_, data_.num_envs);
  if (model_.num_agents > bodies.learners && model_.sensitivity.empty())
    throw std::logic_error(name_ + ": a scenario with scripted bodies gives every moving body its sensitivity");
  learners_ = bodies.learners;
  state_dim_ = bodies.state_dim;
  box_ = bodies.box;
  reward_mode_ = bodies.reward_mode;
  types_ = std::move(bodies.types);
  constraints_ = std::move(bodies.constraints);
  figures_ = std::move(bodies.figures);
  state_sizes_ = std::move(bodies.state_sizes);
  state_size_names_ = std::move(bodies.state_size_names);
  if (model_.num_agents > learners_)
    forces_.assign(static_cast<std::size_t>(data_.num_envs) * model_.num_agents * 2, 0.0);
}

const AgentConstraint& ParticleScenario::constraint(int agent) const {
  return constraints_.at(static_cast<std::size_t>(agent));
}

std::string ParticleScenario::agent_type(int agent) const {
  if (agent < 0 || agent >= learners_) throw std::out_of_range("agent index out of range");
  return types_[static_cast<std::size_t>(agent)];
}

void ParticleScenario::reset() {
  for (int b = 0; b < data_.num_envs; ++b) reset_env(b);
}

void ParticleScenario::reset_env(int b) {
  if (b < 0 || b >= data_.num_envs) throw std::out_of_range("reset_env: copy index out of range");
  reset_copy(b, rng_[static_cast<std::size_t>(b)]);
}

void ParticleScenario::observe(Eigen::Ref<Eigen::MatrixXf> states) const {
  if (states.rows() != state_dim_ || states.cols() != data_.num_envs)
    throw std::invalid_argument("observe: states must be state_dim x num_envs");
  for (int b = 0; b < data_.num_envs; ++b) observe_copy(b, states.col(b).data());
}

void ParticleScenario::step(const int* actions, StepOutput& out) {
  if (forces_.empty()) {
    step_world(model_, data_, actions);
  } else {
    const int ne = model_.num_agents, n = learners_;
    const std::size_t total = static_cast<std::size_t>(data_.num_envs) * n;
    // Validate first so that a bad action leaves every copy untouched (as step_world does).
    for (std::size_t k = 0; k < total; ++k)
      if (actions[k] < 0 || actions[k] >= kParticleActions)
        throw std::out_of_range(name_ + " step: action " + std::to_string(actions[k]) + " outside [0, " +
                                std::to_string(kParticleActions) + ")");
    // Every force from the positions before the step, then one physics step for all bodies.
    for (int b = 0; b < data_.num_envs; ++b) {
      double* f = forces_.data() + static_cast<std::size_t>(b) * ne * 2;
      for (int i = 0; i < n; ++i) {
        const int a = actions[static_cast<std::size_t>(b) * n + i];
        const double s = model_.sensitivity[static_cast<std::size_t>(i)];
        f[2 * i] = kDir[a][0] * s;
        f[2 * i + 1] = kDir[a][1] * s;
      }
      for (int e = n; e < ne; ++e) {
        const auto g = scripted_force(b, e);
        f[2 * e] = g[0];
        f[2 * e + 1] = g[1];
      }
    }
    step_world_forces(model_, data_, forces_.data());
    for (int b = 0; b < data_.num_envs; ++b) after_scripted_step(b);
  }
  measure(out);
  for (int b = 0; b < data_.num_envs; ++b) advance_copy(b, rng_[static_cast<std::size_t>(b)]);
}

void ParticleScenario::measure(StepOutput& out) const {
  const int envs = data_.num_envs, n = learners_, nf = static_cast<int>(figures_.size());
  const std::size_t nb = static_cast<std::size_t>(envs) * n;
  if (out.reward.size() != nb || out.episode_done.size() != static_cast<std::size_t>(envs) ||
      out.figures.size() != static_cast<std::size_t>(envs) * nf)
    out.resize(envs, n, nf);  // only on first use: the hot loop reuses the buffers
  for (int b = 0; b < envs; ++b) {
    const std::size_t row = static_cast<std::size_t>(b) * n;
    double* figures = out.figures.data() + static_cast<std::size_t>(b) * nf;
    std::fill(figures, figures + nf, 0.0);
    measure_copy(b, CopyMeasures{out.reward.data() + row, out.utility.data() + row, out.peak_margin.data() + row,
                                 out.agent_done.data() + row, out.episode_done[static_cast<std::size_t>(b)], figures});
    if (reward_mode_ == RewardMode::kSparse) sparse_reward_copy(b, out.reward.data() + row);
  }
}

void ParticleScenario::check_entity(int b, int entity, const char* who) const {
  if (b < 0 || b >= data_.num_envs || entity < 0 || entity >= model_.num_entities)
    throw std::out_of_range(std::string(who) + ": index out of range");
}

std::array<double, 2> ParticleScenario::entity_position(int b, int entity) const {
  check_entity(b, entity, "position");
  const double* p = pos(b, entity);
  return {p[0], p[1]};
}

std::array<double, 2> ParticleScenario::entity_velocity(int b, int entity) const {
  check_entity(b, entity, "velocity");
  const double* v = vel(b, entity);
  return {v[0], v[1]};
}

void ParticleScenario::set_entity(int b, int entity, double x, double y, double vx, double vy) {
  check_entity(b, entity, "set");
  double* p = pos(b, entity);
  double* v = vel(b, entity);
  p[0] = x;
  p[1] = y;
  v[0] = vx;
  v[1] = vy;
}

TaskView ParticleScenario::view() const {
  TaskView v;
  for (int e = 0; e < moving(); ++e)
    v.bodies.push_back(body_view(model_, e, types_[static_cast<std::size_t>(e)], e < learners_));
  for (int e = moving(); e < model_.num_entities; ++e)
    v.landmark_sizes.push_back(model_.size[static_cast<std::size_t>(e)]);
  v.box = box_;
  v.physics = model_.constants;
  describe(v);
  return v;
}

void ParticleScenario::snapshot(int b, WorldSnapshot& out) const { snapshot_world(model_, data_, b, moving(), out); }

// Checkpoints: the scenario's sizes and B, then every copy's random stream and
// the world state. Positions and velocities are redrawn by every reset, but
// saving them makes a checkpoint exact even mid-episode.
std::string ParticleScenario::save_state() const {
  ByteWriter w;
  for (const std::int32_t s : state_sizes_) w.pod<std::int32_t>(s);
  w.pod<std::int32_t>(data_.num_envs);
  write_world_state(w, rng_, data_);
  if (!memory_.empty()) w.array(memory_.data(), memory_.size());
  return w.take();
}

void ParticleScenario::load_state(std::string_view bytes) {
  ByteReader r(bytes, name_ + " state");
  std::vector<std::int32_t> saved;
  for (std::size_t k = 0; k <= state_sizes_.size(); ++k) saved.push_back(r.pod<std::int32_t>());
  std::vector<std::int32_t> mine = state_sizes_;
  mine.push_back(data_.num_envs);
  if (saved != mine) {
    const auto text = [&](const std::vector<std::int32_t>& v) {
      std::string s;
      for (std::size_t k = 0; k < state_sizes_.size(); ++k)
        s += (k ? ", " : "") + std::to_string(v[k]) + " " + state_size_names_[k];
      return s + " x " + std::to_string(v.back()) + " copies";
    };
    throw std::runtime_error(name_ + " state: saved for " + text(saved) + ", this task has " + text(mine));
  }
  read_world_state(r, rng_, data_, memory_.empty());
  if (!memory_.empty()) {
    r.array(memory_.data(), memory_.size());
    r.expect_end();
  }
}

}  // namespace depaint::env
