#include "env/cooperative_navigation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "util/random.hpp"

namespace depaint::env {

namespace {

// The "landmark" controller. Agent i reads its position (rows s i, s i + 1, s the state's
// stride per agent) and its landmark's offset (rows s i + 2, s i + 3) and nothing else: no
// velocities (even where the state holds them), no memory.
// Within kWallMargin of a wall it pushes inwards; inside kDeadZone of its landmark
// on both axes it lets the damping stop it; otherwise it pushes along the larger offset.
class LandmarkController final : public Controller {
 public:
  static constexpr double kDeadZone = 0.05,
                          kWallMargin =
                              0.3;  // margin measured: 0.1 / 0.2 / 0.3 / 0.4 gave violation 4.9 / 2.0 / 0.54 / 0.48
  LandmarkController(int agents, int stride, double box) : n_(agents), stride_(stride), box_(box) {}
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& states, std::span<int> actions) override {
    for (Eigen::Index b = 0; b < states.cols(); ++b)
      for (int i = 0; i < n_; ++i) {
        const int r = stride_ * i;
        const double px = states(r, b), py = states(r + 1, b);
        const double dx = states(r + 2, b), dy = states(r + 3, b);
        actions[static_cast<std::size_t>(b) * n_ + i] =
            keep_off_walls(px, py, box_ - kWallMargin, push_towards(dx, dy, kDeadZone));
      }
  }

 private:
  int n_, stride_;
  double box_;
};

// The "spread" controller: what the landmark controller does, plus what a team needs at five
// agents and more to keep its distance and stay inside the box (issue 24: it meets the n = 5
// bars the learners miss, docs/results.md). Agent i reads the positions and velocities of the
// state (observe_velocity = true) and pushes along the larger component of
//   u = (clamp(l_i) - p_i) - kDamping v_i + kRepulsion (kReach - r) / r (p_i - p_j)   [last term: r < kReach]
// with j its nearest other agent at distance r and clamp() keeping the target kTargetInset inside
// the box; `none` inside kDeadZone. Where p_i + kLookahead v_i is beyond box - kWallInset it
// pushes inwards. The constants were chosen at n = 5 on episodes of the batched Python env, not
// on `depaint eval`'s (docs/results.md, "The n = 5 bars are within reach").
class SpreadController final : public Controller {
 public:
  static constexpr double kDeadZone = 0.05, kDamping = 0.2, kRepulsion = 2.0, kReach = 0.8, kTargetInset = 0.05,
                          kWallInset = 0.12, kLookahead = 0.2;
  SpreadController(int agents, int stride, double box) : n_(agents), stride_(stride), box_(box) {}
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& states, std::span<int> actions) override {
    const double target_edge = box_ - kTargetInset, wall = box_ - kWallInset;
    for (Eigen::Index b = 0; b < states.cols(); ++b)
      for (int i = 0; i < n_; ++i) {
        const int r = stride_ * i;
        const double px = states(r, b), py = states(r + 1, b);
        const double lx = px + states(r + 2, b), ly = py + states(r + 3, b);
        const double vx = states(r + 4, b), vy = states(r + 5, b);
        double ux = std::clamp(lx, -target_edge, target_edge) - px - kDamping * vx;
        double uy = std::clamp(ly, -target_edge, target_edge) - py - kDamping * vy;
        double nearest = std::numeric_limits<double>::infinity(), ax = 0, ay = 0;
        for (int j = 0; j < n_; ++j) {
          if (j == i) continue;
          const double ox = px - states(stride_ * j, b), oy = py - states(stride_ * j + 1, b);
          const double d = std::sqrt(ox * ox + oy * oy);
          if (d < nearest) nearest = d, ax = ox, ay = oy;
        }
        if (nearest < kReach) {
          const double push = kRepulsion * (kReach - nearest) / std::max(nearest, 1e-3);
          ux += push * ax;
          uy += push * ay;
        }
        actions[static_cast<std::size_t>(b) * n_ + i] =
            keep_off_walls(px + kLookahead * vx, py + kLookahead * vy, wall, push_towards(ux, uy, kDeadZone));
      }
  }

 private:
  int n_, stride_;
  double box_;
};

// Floats per agent in the state: position and landmark offset (the spec's), then the velocity
// with observe_velocity, then the offset to the nearest other agent with observe_nearest_agent.
constexpr int kSpecFloats = 4, kVelocityFloats = 2, kNearestFloats = 2;
int stride_of(const TaskOptions& o) {
  return kSpecFloats + (o.boolean("observe_velocity") ? kVelocityFloats : 0) +
         (o.boolean("observe_nearest_agent") ? kNearestFloats : 0);
}

}  // namespace

TaskSpec cooperative_navigation_spec() {
  TaskSpec spec;
  spec.name = "cooperative_navigation";
  spec.options = {int_option("agents", 3, closed(2, 100000), "n: agents (and landmarks) of cooperative navigation"),
                  bool_option("observe_velocity", false,
                              "cooperative_navigation: each agent's velocity joins the state (6 floats per agent, "
                              "not the spec's 4)"),
                  bool_option("observe_nearest_agent", false,
                              "cooperative_navigation: each agent's offset to its nearest other agent joins the state "
                              "(2 more floats per agent, after the velocity)")};
  for (auto& o : constraint_options()) spec.options.push_back(std::move(o));
  spec.options.push_back(reward_mode_option());
  spec.shape = [](const TaskOptions& o) {
    const int n = o.integer("agents"), stride = stride_of(o);
    return TaskShape{n,
                     stride * n,
                     std::vector<std::string>(static_cast<std::size_t>(n), "agent"),
                     {},  // no step figures
                     kParticleActions,
                     consecutive_slices(n, stride),  // agent i: its position, landmark offset (velocity, nearest agent)
                     CooperativeNavigation::kCapabilities};
  };
  spec.make = [](const TaskConfig& c, int num_envs, std::uint64_t seed, std::uint64_t stream) {
    return std::unique_ptr<BatchedTask>(std::make_unique<CooperativeNavigation>(c, num_envs, seed, stream));
  };
  spec.controllers.push_back(
      {"landmark",
       "positions only (what the policy sees): push towards the own landmark along the larger offset, "
       "stop inside the goal, push inwards near the walls",
       [](const TaskOptions& o) -> std::unique_ptr<Controller> {
         return std::make_unique<LandmarkController>(o.integer("agents"), stride_of(o), o.number("box"));
       },
       nullptr});  // runs on every configuration
  spec.controllers.push_back(
      {"spread",
       "positions and velocities (needs observe_velocity = true): damped push towards the own landmark, "
       "away from the nearest agent within 0.8, inwards where the velocity carries it near a wall",
       [](const TaskOptions& o) -> std::unique_ptr<Controller> {
         return std::make_unique<SpreadController>(o.integer("agents"), stride_of(o), o.number("box"));
       },
       [](const TaskOptions& o) -> std::string {
         return o.boolean("observe_velocity") ? "" : "it reads the agents' velocities: set env.observe_velocity = true";
       }});
  return spec;
}

CooperativeNavigation::CooperativeNavigation(const TaskConfig& config, int num_envs, std::uint64_t seed,
                                             std::uint64_t stream)
    : CooperativeNavigation(
          [&] {
            static const TaskSpec spec = cooperative_navigation_spec();
            return spec.complete(config.options);
          }(),
          num_envs, seed, stream) {}

CooperativeNavigation::CooperativeNavigation(const TaskOptions& options, int num_envs, std::uint64_t seed,
                                             std::uint64_t stream)
    : ParticleScenario("cooperative_navigation", num_envs, seed, stream),
      n_(options.integer("agents")),
      stride_(stride_of(options)),
      velocity_(options.boolean("observe_velocity")),
      nearest_(options.boolean("observe_nearest_agent")) {
  if (n_ < 1) throw std::invalid_argument("env.agents must be >= 1, got " + std::to_string(n_));
  Bodies s;
  const int ne = 2 * n_;
  s.model.num_entities = ne;
  s.model.num_agents = n_;
  s.model.size.assign(ne, kLandmarkSize);
  s.model.mass.assign(ne, 1.0);
  s.model.sensitivity.assign(n_, s.model.constants.default_sensitivity);
  s.model.max_speed.assign(ne, -1.0);  // MPE's simple_spread sets no speed limit
  s.model.movable.assign(ne, 0);
  s.model.collide.assign(ne, 0);
  for (int i = 0; i < n_; ++i) {
    s.model.size[i] = kAgentSize;
    s.model.movable[i] = 1;
    s.model.collide[i] = 1;
  }
  s.learners = n_;
  s.types.assign(static_cast<std::size_t>(n_), "agent");
  // A lone agent has no one to keep distance from: no average constraint (as in predator-prey).
  AgentConstraint c;
  c.has_average = n_ > 1;
  c.average_threshold = n_ > 1 ? options.number("average_threshold") : 0.0;
  c.peak_threshold = options.number("peak_threshold");
  s.constraints.assign(static_cast<std::size_t>(n_), c);
  s.state_dim = stride_ * n_;
  s.box = options.number("box");
  s.reward_mode = reward_mode_of(options);
  s.state_sizes = {n_};
  s.state_size_names = {"agents"};
  init(std::move(s));
  reset();
}

int CooperativeNavigation::agent(int i, const char* who) const {
  if (i < 0 || i >= n_) throw std::out_of_range(std::string(who) + ": index out of range");
  return i;
}

void CooperativeNavigation::reset_copy(int b, std::mt19937_64& rng) {
  // Draw order (part of the reproducibility contract): all agents (x, y), then
  // each landmark (x, y), redrawn until far enough from its agent.
  for (int i = 0; i < n_; ++i) {
    double* p = pos(b, i);
    p[0] = util::uniform(rng, -1.0, 1.0);
    p[1] = util::uniform(rng, -1.0, 1.0);
    vel(b, i)[0] = vel(b, i)[1] = 0.0;
  }
  for (int i = 0; i < n_; ++i) {
    const double* a = pos(b, i);
    double l[2];
    do {
      l[0] = util::uniform(rng, -1.0, 1.0);
      l[1] = util::uniform(rng, -1.0, 1.0);
    } while (distance(l, a) < kMinLandmarkGap);
    pos(b, n_ + i)[0] = l[0];
    pos(b, n_ + i)[1] = l[1];
    vel(b, n_ + i)[0] = vel(b, n_ + i)[1] = 0.0;
  }
}

void CooperativeNavigation::observe_copy(int b, float* col) const {
  for (int i = 0; i < n_; ++i) {
    const double* p = pos(b, i);
    const double* l = pos(b, n_ + i);
    float* c = col + stride_ * i;
    // Differences in double, then one rounding to float.
    c[0] = static_cast<float>(p[0]);
    c[1] = static_cast<float>(p[1]);
    c[2] = static_cast<float>(l[0] - p[0]);
    c[3] = static_cast<float>(l[1] - p[1]);
    int r = kSpecFloats;
    if (velocity_) {
      const double* v = vel(b, i);
      c[r] = static_cast<float>(v[0]);
      c[r + 1] = static_cast<float>(v[1]);
      r += kVelocityFloats;
    }
    if (nearest_) {
      // p_j - p_i of the nearest other agent (the lowest index on a tie; zeros when alone),
      // the agent whose distance is its long-term utility C_i.
      double best = std::numeric_limits<double>::infinity(), ox = 0, oy = 0;
      for (int j = 0; j < n_; ++j) {
        if (j == i) continue;
        const double* q = pos(b, j);
        const double d = distance(p, q);
        if (d < best) best = d, ox = q[0] - p[0], oy = q[1] - p[1];
      }
      c[r] = static_cast<float>(ox);
      c[r + 1] = static_cast<float>(oy);
    }
  }
}

void CooperativeNavigation::measure_copy(int b, const CopyMeasures& out) const {
  bool all_done = true;
  for (int i = 0; i < n_; ++i) {
    const double* p = pos(b, i);
    const double goal = distance(p, pos(b, n_ + i));
    out.reward[i] = -goal;  // collisions subtracted below
    out.utility[i] = n_ > 1 ? std::numeric_limits<double>::infinity() : 0.0;
    out.peak_margin[i] = box() - std::max(std::abs(p[0]), std::abs(p[1]));
    const bool done = goal < kGoalRadius;
    out.agent_done[i] = done ? 1 : 0;
    all_done = all_done && done;
  }
  // Each unordered pair once: a collision costs both agents 1, never self.
  for (int i = 0; i < n_; ++i)
    for (int j = i + 1; j < n_; ++j) {
      const double d = distance(pos(b, i), pos(b, j));
      if (d < model_.size[i] + model_.size[j]) {
        out.reward[i] -= 1.0;
        out.reward[j] -= 1.0;
      }
      out.utility[i] = std::min(out.utility[i], d);
      out.utility[j] = std::min(out.utility[j], d);
    }
  out.episode_done = all_done ? 1 : 0;
}

void CooperativeNavigation::sparse_reward_copy(int b, double* reward) const {
  for (int i = 0; i < n_; ++i) reward[i] = distance(pos(b, i), pos(b, n_ + i)) < kGoalRadius ? 1.0 : 0.0;
}

void CooperativeNavigation::describe(TaskView& v) const {
  for (int i = 0; i < n_; ++i) v.landmark_owner.push_back(i);  // landmark i is agent i's goal
  v.goal_radius = kGoalRadius;
}

}  // namespace depaint::env
