#include "env/predator_prey.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "util/random.hpp"

namespace depaint::env {

namespace {

void check_options(const TaskOptions& o) {
  const double inset = o.number("scripted_prey_inset"), box = o.number("box");
  if (inset != 0.0 && !o.boolean("scripted_prey"))
    throw std::invalid_argument("env.scripted_prey_inset = " + option_text(inset) +
                                " only applies to scripted prey (env.scripted_prey = true)");
  if (inset >= box)
    throw std::invalid_argument("env.scripted_prey_inset = " + option_text(inset) +
                                " must be < env.box = " + option_text(box) + " (the prey's square would be empty)");
}

// Its one step figure: colliding (predator, prey) pairs.
std::vector<StepFigure> figures() { return {{"capture_count", "capture_rate", "captures per episode"}}; }

TaskShape shape_of(const TaskOptions& o) {
  const int predators = o.integer("predators"), prey = o.integer("prey");
  const bool scripted = o.boolean("scripted_prey");
  TaskShape s;
  s.num_agents = scripted ? predators : predators + prey;
  s.state_dim = 4 * (predators + prey);  // the global state holds every body, scripted or not
  s.agent_types.assign(static_cast<std::size_t>(predators), "predator");
  s.agent_types.resize(static_cast<std::size_t>(s.num_agents), "prey");
  s.step_figures = figures();
  s.capabilities = PredatorPrey::kCapabilities;
  s.num_actions = kParticleActions;
  s.local_observation = consecutive_slices(s.num_agents, 4);  // learner i: its own body's 4 numbers
  return s;
}

// The "greedy_pursuit" controller (the greedy chase docs/predator_prey.md measured):
// every predator pushes along the larger component of its offset to the nearest
// prey (first one on a tie); a learning prey (scripted_prey = false) pushes away
// from its nearest predator, inwards within 0.1 of a wall. Reads positions only
// (rows 4e, 4e+1 of entity e: predators first, then prey).
class GreedyPursuit final : public Controller {
 public:
  static constexpr double kWallMargin = 0.1;  // a learning prey's margin, as the scripted prey's kPreyWallMargin
  GreedyPursuit(int predators, int prey, bool prey_learn, double box)
      : p_(predators), q_(prey), prey_learn_(prey_learn), box_(box) {}
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& s, std::span<int> actions) override {
    const int learners = prey_learn_ ? p_ + q_ : p_;
    auto nearest = [&](Eigen::Index b, int from, int first, int count) {
      int best = first;
      double best_d2 = std::numeric_limits<double>::infinity();
      for (int e = first; e < first + count; ++e) {
        const double dx = s(4 * e, b) - s(4 * from, b), dy = s(4 * e + 1, b) - s(4 * from + 1, b);
        if (dx * dx + dy * dy < best_d2) best_d2 = dx * dx + dy * dy, best = e;
      }
      return best;
    };
    for (Eigen::Index b = 0; b < s.cols(); ++b) {
      int* row = actions.data() + static_cast<std::size_t>(b) * learners;
      for (int a = 0; a < p_; ++a) {
        const int t = nearest(b, a, p_, q_);
        row[a] = push_towards(s(4 * t, b) - s(4 * a, b), s(4 * t + 1, b) - s(4 * a + 1, b), 0.0);
      }
      if (!prey_learn_) continue;
      for (int k = p_; k < p_ + q_; ++k) {
        const int t = nearest(b, k, 0, p_);
        const double px = s(4 * k, b), py = s(4 * k + 1, b);
        row[k] = keep_off_walls(px, py, box_ - kWallMargin, push_towards(px - s(4 * t, b), py - s(4 * t + 1, b), 0.0));
      }
    }
  }

 private:
  int p_, q_;
  bool prey_learn_;
  double box_;
};

}  // namespace

TaskSpec predator_prey_spec() {
  TaskSpec spec;
  spec.name = "predator_prey";
  TaskOption prey =
      int_option("prey", 1, closed(1, 100000),
                 "prey (predator_prey); \"scripted\" = the spec's spelling of scripted_prey = true, keeping"
                 " the prey count (default 1; for Q scripted prey give prey = Q and scripted_prey = true)");
  prey.word = "scripted";
  prey.word_sets = "scripted_prey";
  spec.options = {
      int_option("predators", 1, closed(1, 100000), "predators (predator_prey)"),
      prey,
      bool_option("scripted_prey", false, "predator_prey: prey flee the nearest predator and are not learners"),
      float_option("scripted_prey_inset", 0.0, at_least(0),
                   "predator_prey, scripted prey: they keep to [-(b - inset), b - inset]^2, inside the peak box (< b)"),
      float_option("pursuit_shaping", 0.0, at_least(0),
                   "predator_prey: each step a predator's reward also gets -s x its distance to the nearest prey"
                   " (MPE simple_tag's shape = 0.1; 0 = the paper's task)"),
  };
  for (auto& o : constraint_options()) spec.options.push_back(std::move(o));
  spec.options.push_back(reward_mode_option());
  spec.check = check_options;
  spec.shape = shape_of;
  spec.make = [](const TaskConfig& c, int num_envs, std::uint64_t seed, std::uint64_t stream) {
    return std::unique_ptr<BatchedTask>(std::make_unique<PredatorPrey>(c, num_envs, seed, stream));
  };
  spec.controllers.push_back(
      {"greedy_pursuit",
       "positions only: predators push towards the nearest prey along the larger offset; learning prey push away "
       "from the nearest predator, inwards near the walls",
       [](const TaskOptions& o) -> std::unique_ptr<Controller> {
         return std::make_unique<GreedyPursuit>(o.integer("predators"), o.integer("prey"), !o.boolean("scripted_prey"),
                                                o.number("box"));
       },
       nullptr});  // runs on every configuration
  return spec;
}

PredatorPrey::PredatorPrey(const TaskConfig& config, int num_envs, std::uint64_t seed, std::uint64_t stream)
    : PredatorPrey(
          [&] {
            static const TaskSpec spec = predator_prey_spec();
            return spec.complete(config.options);
          }(),
          num_envs, seed, stream) {}

PredatorPrey::PredatorPrey(const TaskOptions& options, int num_envs, std::uint64_t seed, std::uint64_t stream)
    : ParticleScenario("predator_prey", num_envs, seed, stream),
      predators_(options.integer("predators")),
      prey_(options.integer("prey")),
      scripted_(options.boolean("scripted_prey")),
      prey_wall_(options.number("box") - options.number("scripted_prey_inset")),
      prey_inset_(scripted_ && options.number("scripted_prey_inset") > 0),
      pursuit_shaping_(options.number("pursuit_shaping")) {
  if (predators_ < 1) throw std::invalid_argument("env.predators must be >= 1, got " + std::to_string(predators_));
  if (prey_ < 1) throw std::invalid_argument("env.prey must be >= 1, got " + std::to_string(prey_));

  // Every body is force-driven (by an action or by the script), so all are "agents" of the world.
  Bodies s;
  const int ne = predators_ + prey_;
  s.model.num_entities = ne;
  s.model.num_agents = ne;
  s.model.size.assign(ne, kPreySize);
  s.model.mass.assign(ne, 1.0);
  s.model.sensitivity.assign(ne, kPreyAccel);
  s.model.max_speed.assign(ne, kPreyMaxSpeed);
  s.model.movable.assign(ne, 1);
  s.model.collide.assign(ne, 1);
  for (int i = 0; i < predators_; ++i) {
    s.model.size[i] = kPredatorSize;
    s.model.sensitivity[i] = kPredatorAccel;
    s.model.max_speed[i] = kPredatorMaxSpeed;
  }
  s.learners = scripted_ ? predators_ : ne;
  s.types.assign(static_cast<std::size_t>(predators_), "predator");
  s.types.resize(static_cast<std::size_t>(ne), "prey");
  // The average constraint keeps a body away from its own type; a lone body of a type has none.
  for (int i = 0; i < s.learners; ++i) {
    const bool teammate = i < predators_ ? predators_ > 1 : prey_ > 1;
    AgentConstraint c;
    c.has_average = teammate;
    c.average_threshold = teammate ? options.number("average_threshold") : 0.0;
    c.peak_threshold = options.number("peak_threshold");
    s.constraints.push_back(c);
  }
  s.state_dim = 4 * ne;  // the global state holds every body, scripted or not
  s.box = options.number("box");
  s.reward_mode = reward_mode_of(options);
  s.figures = figures();
  s.state_sizes = {predators_, prey_};
  s.state_size_names = {"predators", "prey"};
  init(std::move(s));
  reset();
}

void PredatorPrey::reset_copy(int b, std::mt19937_64& rng) {
  // Draw order (part of the reproducibility contract): body 0 (x, y), body 1 (x, y), ...
  for (int e = 0; e < model_.num_entities; ++e) {
    double* p = pos(b, e);
    p[0] = util::uniform(rng, -1.0, 1.0);
    p[1] = util::uniform(rng, -1.0, 1.0);
    vel(b, e)[0] = vel(b, e)[1] = 0.0;
  }
}

void PredatorPrey::observe_copy(int b, float* col) const {
  for (int e = 0; e < model_.num_entities; ++e) {
    const double* p = pos(b, e);
    const double* v = vel(b, e);
    col[4 * e] = static_cast<float>(p[0]);
    col[4 * e + 1] = static_cast<float>(p[1]);
    col[4 * e + 2] = static_cast<float>(v[0]);
    col[4 * e + 3] = static_cast<float>(v[1]);
  }
}

std::array<double, 2> PredatorPrey::flee_force(int b, int prey_index) const {
  if (b < 0 || b >= num_envs() || prey_index < 0 || prey_index >= prey_)
    throw std::out_of_range("flee_force: index out of range");
  const double* q = pos(b, predators_ + prey_index);
  int nearest = 0;
  double best = std::numeric_limits<double>::infinity();
  for (int a = 0; a < predators_; ++a) {
    const double* p = pos(b, a);
    const double d2 = (q[0] - p[0]) * (q[0] - p[0]) + (q[1] - p[1]) * (q[1] - p[1]);
    if (d2 < best) best = d2, nearest = a;  // strict: a tie keeps the lower index
  }
  const double* p = pos(b, nearest);
  const double dx = q[0] - p[0], dy = q[1] - p[1];
  const double d = std::sqrt(dx * dx + dy * dy);
  if (d == 0.0) return {0.0, 0.0};  // no direction to flee along
  std::array<double, 2> g{dx / d, dy / d};
  // Stay in the box: within kPreyWallMargin of a wall, drop the component that
  // points out through it and flee at full force along what is left (along the
  // wall). Fleeing straight into a wall, or into a corner, leaves no force.
  bool dropped = false;
  for (int k = 0; k < 2; ++k) {
    if ((q[k] >= prey_wall_ - kPreyWallMargin && g[k] > 0.0) || (q[k] <= -prey_wall_ + kPreyWallMargin && g[k] < 0.0)) {
      g[k] = 0.0;
      dropped = true;
    }
  }
  if (dropped) {
    const double n = std::sqrt(g[0] * g[0] + g[1] * g[1]);
    if (n == 0.0) return {0.0, 0.0};
    g[0] /= n;
    g[1] /= n;
  }
  return {kPreyAccel * g[0], kPreyAccel * g[1]};
}

// A scripted prey that still crosses a wall (momentum, contact) is put back on
// it with its outward velocity zeroed.
void PredatorPrey::after_scripted_step(int b) {
  for (int q = predators_; q < model_.num_entities; ++q) {
    double* p = pos(b, q);
    double* v = vel(b, q);
    for (int k = 0; k < 2; ++k) {
      if (p[k] > prey_wall_) {
        p[k] = prey_wall_;
        v[k] = std::min(v[k], 0.0);
      } else if (p[k] < -prey_wall_) {
        p[k] = -prey_wall_;
        v[k] = std::max(v[k], 0.0);
      }
    }
  }
}

void PredatorPrey::measure_copy(int b, const CopyMeasures& out) const {
  const int n = num_agents(), ne = model_.num_entities;
  for (int i = 0; i < n; ++i) {
    const double* p = pos(b, i);
    out.reward[i] = 0.0;
    out.utility[i] = constraint(i).has_average ? std::numeric_limits<double>::infinity() : 0.0;
    out.peak_margin[i] = box() - std::max(std::abs(p[0]), std::abs(p[1]));
    out.agent_done[i] = 0;  // the episode only ends at the horizon
  }
  // Captures: every colliding (predator, prey) pair; learners among them get +1 / -1.
  // The optional pursuit term (MPE simple_tag's `shape`) reuses the same distances:
  // captures alone are too rare for a policy gradient to find; closing in is not.
  double captures = 0.0;
  for (int a = 0; a < predators_; ++a) {
    double nearest = std::numeric_limits<double>::infinity();
    for (int q = predators_; q < ne; ++q) {
      const double d = distance(pos(b, a), pos(b, q));
      nearest = std::min(nearest, d);
      if (d < model_.size[a] + model_.size[q]) {
        captures += 1.0;
        out.reward[a] += 1.0;
        if (q < n) out.reward[q] -= 1.0;
      }
    }
    if (pursuit_shaping_ > 0.0) out.reward[a] -= pursuit_shaping_ * nearest;
  }
  // Distance to the closest other body of the same type, each learner pair once.
  for (int i = 0; i < n; ++i) {
    const int end = i < predators_ ? predators_ : ne;
    for (int j = i + 1; j < end && j < n; ++j) {
      const double d = distance(pos(b, i), pos(b, j));
      out.utility[i] = std::min(out.utility[i], d);
      out.utility[j] = std::min(out.utility[j], d);
    }
  }
  out.episode_done = 0;
  out.figures[0] = captures;  // capture_count
}

void PredatorPrey::sparse_reward_copy(int b, double* reward) const {
  const int n = num_agents(), ne = model_.num_entities;
  for (int i = 0; i < n; ++i) reward[i] = 0.0;
  for (int a = 0; a < predators_; ++a)
    for (int q = predators_; q < ne; ++q)
      if (distance(pos(b, a), pos(b, q)) < model_.size[a] + model_.size[q]) {
        reward[a] += 1.0;
        if (q < n) reward[q] -= 1.0;
      }
}

void PredatorPrey::describe(TaskView& v) const { v.prey_wall = prey_inset_ ? prey_wall_ : 0.0; }

}  // namespace depaint::env
