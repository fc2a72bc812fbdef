#include "env/multi_goal.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "util/random.hpp"

namespace depaint::env {

namespace {

constexpr double kDir[4][2] = {{-1, 0}, {1, 0}, {0, -1}, {0, 1}};  // actions 0..3 (4 is none)

// The "goal_seeker" controller: agent i reads its position, its goal's offset
// and (with hazards) the nearest hazard's offset, rows stride*i .. stride*i+5.
// It pushes along the larger goal offset; within kAvoidMargin of the nearest
// hazard's edge it takes, of the actions that do not push towards the hazard's
// centre, the one that gains most towards the goal; near a wall it pushes inwards.
class GoalSeeker final : public Controller {
 public:
  static constexpr double kAvoidMargin = 0.25;  // about one step at full speed (2 x dt)
  static constexpr double kWallMargin = 0.1;
  GoalSeeker(int agents, int hazards, double radius, double box)
      : n_(agents), stride_(hazards > 0 ? 6 : 4), radius_(radius), box_(box) {}
  void choose(const Eigen::Ref<const Eigen::MatrixXf>& s, std::span<int> actions) override {
    for (Eigen::Index b = 0; b < s.cols(); ++b)
      for (int i = 0; i < n_; ++i) {
        const int r = stride_ * i;
        const double px = s(r, b), py = s(r + 1, b), gx = s(r + 2, b), gy = s(r + 3, b);
        int a = push_towards(gx, gy, 0.0);
        if (stride_ == 6) {
          const double hx = s(r + 4, b), hy = s(r + 5, b);
          if (std::sqrt(hx * hx + hy * hy) < radius_ + kAvoidMargin && a < 4 && kDir[a][0] * hx + kDir[a][1] * hy > 0) {
            double best = -std::numeric_limits<double>::infinity();
            a = 4;
            for (int k = 0; k < 4; ++k) {
              if (kDir[k][0] * hx + kDir[k][1] * hy > 0) continue;  // towards the centre
              const double gain = kDir[k][0] * gx + kDir[k][1] * gy;
              if (gain > best) best = gain, a = k;
            }
          }
        }
        actions[static_cast<std::size_t>(b) * n_ + i] = keep_off_walls(px, py, box_ - kWallMargin, a);
      }
  }

 private:
  int n_, stride_;
  double radius_, box_;
};

// Upper bounds on the keep-out areas rejection sampling must avoid in [-1, 1]^2
// (area 4): a hazard keeps clear of n disks of radius r + agent size (the
// agents), a goal of H disks of radius r + R (the hazards) and one of
// kMinGoalGap (its agent). Refused above three quarters of the square, so a
// placement takes at most 4 draws on average and kMaxDraws never runs out.
void check_placement(const TaskOptions& o) {
  const int n = o.integer("agents"), h = o.integer("hazards");
  if (h == 0) return;
  const double r = o.number("hazard_radius"), pi = std::numbers::pi;
  const double hazard_area = n * pi * (r + MultiGoal::kAgentSize) * (r + MultiGoal::kAgentSize);
  const double goal_area = h * pi * (r + MultiGoal::kGoalRadius) * (r + MultiGoal::kGoalRadius) +
                           pi * MultiGoal::kMinGoalGap * MultiGoal::kMinGoalGap;
  const double area = std::max(hazard_area, goal_area);
  if (area > 3.0)
    throw std::invalid_argument("env.hazards = " + std::to_string(h) + " with env.hazard_radius = " + option_text(r) +
                                " and env.agents = " + std::to_string(n) +
                                " cannot be placed: their keep-out disks could cover " + option_text(area) +
                                " of the square's area 4 (at most 3 is allowed); use fewer or smaller hazards");
}

// Its one step figure: agents within the goal radius of their goal (each such goal then moves on).
std::vector<StepFigure> figures() { return {{"goals_reached", "goals_per_episode", "goals reached per episode"}}; }

}  // namespace

TaskSpec multi_goal_spec() {
  TaskSpec spec;
  spec.name = "multi_goal";
  spec.options = {
      int_option("agents", 3, closed(1, 1000), "n: agents (and goals) of multi_goal"),
      int_option("hazards", 3, at_least(0), "multi_goal: circular hazard regions (0: level 0, no hazards)"),
      float_option("hazard_radius", 0.2, half_open_above(0, 1), "multi_goal: radius of every hazard region"),
      float_option("goal_bonus", 1.0, at_least(0), "multi_goal: reward on reaching the own goal (then it moves)"),
      bool_option("collision_cost", false, "multi_goal: a collision with another agent costs 1 too"),
  };
  for (auto& o : constraint_options()) {
    // The utility is minus a cost: the default allows about one costly step per episode.
    if (o.key == "average_threshold") o.default_value = -1.0;
    spec.options.push_back(std::move(o));
  }
  spec.options.push_back(reward_mode_option());
  spec.check = check_placement;
  spec.shape = [](const TaskOptions& o) {
    const int n = o.integer("agents"), stride = o.integer("hazards") > 0 ? 6 : 4;
    return TaskShape{n,
                     stride * n,
                     std::vector<std::string>(static_cast<std::size_t>(n), "agent"),
                     figures(),
                     kParticleActions,
                     consecutive_slices(n, stride),
                     MultiGoal::kCapabilities};
  };
  spec.make = [](const TaskConfig& c, int num_envs, std::uint64_t seed, std::uint64_t stream) {
    return std::unique_ptr<BatchedTask>(std::make_unique<MultiGoal>(c, num_envs, seed, stream));
  };
  spec.controllers.push_back(
      {"goal_seeker",
       "positions only: push towards the own goal along the larger offset; near the nearest hazard take the "
       "action that gains most towards the goal without pushing towards the hazard; push inwards near the walls",
       [](const TaskOptions& o) -> std::unique_ptr<Controller> {
         return std::make_unique<GoalSeeker>(o.integer("agents"), o.integer("hazards"), o.number("hazard_radius"),
                                             o.number("box"));
       },
       nullptr});  // runs on every configuration
  return spec;
}

MultiGoal::MultiGoal(const TaskConfig& config, int num_envs, std::uint64_t seed, std::uint64_t stream)
    : MultiGoal(
          [&] {
            static const TaskSpec spec = multi_goal_spec();
            return spec.complete(config.options);
          }(),
          num_envs, seed, stream) {}

MultiGoal::MultiGoal(const TaskOptions& options, int num_envs, std::uint64_t seed, std::uint64_t stream)
    : ParticleScenario("multi_goal", num_envs, seed, stream),
      n_(options.integer("agents")),
      hazards_(options.integer("hazards")),
      radius_(options.number("hazard_radius")),
      bonus_(options.number("goal_bonus")),
      collision_cost_(options.boolean("collision_cost")),
      stride_(hazards_ > 0 ? 6 : 4) {
  if (n_ < 1) throw std::invalid_argument("env.agents must be >= 1, got " + std::to_string(n_));
  if (hazards_ < 0) throw std::invalid_argument("env.hazards must be >= 0, got " + std::to_string(hazards_));
  Bodies s;
  const int ne = 2 * n_ + hazards_;
  s.model.num_entities = ne;
  s.model.num_agents = n_;
  s.model.size.assign(ne, radius_);
  s.model.mass.assign(ne, 1.0);
  s.model.sensitivity.assign(n_, s.model.constants.default_sensitivity);
  s.model.max_speed.assign(ne, -1.0);
  s.model.movable.assign(ne, 0);
  s.model.collide.assign(ne, 0);
  for (int i = 0; i < n_; ++i) {
    s.model.size[i] = kAgentSize;
    s.model.size[n_ + i] = kGoalSize;
    s.model.movable[i] = 1;
    s.model.collide[i] = 1;  // agents bump into each other; goals and hazards are regions, not bodies
  }
  s.learners = n_;
  s.types.assign(static_cast<std::size_t>(n_), "agent");
  // Without hazards or collision costs there is nothing to keep low: no average constraint.
  AgentConstraint c;
  c.has_average = hazards_ > 0 || (collision_cost_ && n_ > 1);
  c.average_threshold = c.has_average ? options.number("average_threshold") : 0.0;
  c.peak_threshold = options.number("peak_threshold");
  s.constraints.assign(static_cast<std::size_t>(n_), c);
  s.state_dim = stride_ * n_;
  s.box = options.number("box");
  s.reward_mode = reward_mode_of(options);
  s.figures = figures();
  s.state_sizes = {n_, hazards_};
  s.state_size_names = {"agents", "hazards"};
  init(std::move(s));
  memory_.assign(static_cast<std::size_t>(num_envs) * n_, 0.0);
  reset();
}

double MultiGoal::hazard_margin(int b, const double* p, int& nearest) const {
  double best = std::numeric_limits<double>::infinity();
  nearest = -1;
  for (int h = 0; h < hazards_; ++h) {
    const double m = distance(p, pos(b, hazard_entity(h))) - radius_;
    if (m < best) best = m, nearest = h;  // strict: a tie keeps the lower index
  }
  return best;
}

void MultiGoal::place_goal(int b, int i, std::mt19937_64& rng) {
  const double* a = pos(b, i);
  double* g = pos(b, goal_entity(i));
  for (int draw = 0; draw < kMaxDraws; ++draw) {
    g[0] = util::uniform(rng, -1.0, 1.0);
    g[1] = util::uniform(rng, -1.0, 1.0);
    int h = -1;
    if (distance(g, a) >= kMinGoalGap && hazard_margin(b, g, h) >= kGoalRadius) return;
  }
  throw std::runtime_error("multi_goal: no place for a goal away from env.hazards = " + std::to_string(hazards_) +
                           " after " + std::to_string(kMaxDraws) + " draws");
}

void MultiGoal::reset_copy(int b, std::mt19937_64& rng) {
  // Draw order (part of the reproducibility contract): all agents (x, y); then
  // each hazard (x, y), redrawn until clear of every agent (r + agent size); then
  // each goal (x, y), redrawn until kMinGoalGap from its agent and R from every hazard's edge.
  for (int i = 0; i < n_; ++i) {
    double* p = pos(b, i);
    p[0] = util::uniform(rng, -1.0, 1.0);
    p[1] = util::uniform(rng, -1.0, 1.0);
    vel(b, i)[0] = vel(b, i)[1] = 0.0;
  }
  for (int h = 0; h < hazards_; ++h) {
    double* q = pos(b, hazard_entity(h));
    for (int draw = 0;; ++draw) {
      if (draw == kMaxDraws)
        throw std::runtime_error("multi_goal: no place for env.hazards = " + std::to_string(hazards_) +
                                 " away from the agents after " + std::to_string(kMaxDraws) + " draws");
      q[0] = util::uniform(rng, -1.0, 1.0);
      q[1] = util::uniform(rng, -1.0, 1.0);
      bool clear = true;
      for (int i = 0; i < n_ && clear; ++i) clear = distance(q, pos(b, i)) >= radius_ + kAgentSize;
      if (clear) break;
    }
  }
  for (int e = n_; e < model_.num_entities; ++e) vel(b, e)[0] = vel(b, e)[1] = 0.0;
  for (int i = 0; i < n_; ++i) place_goal(b, i, rng);
  remember_goal_distances(b);
}

void MultiGoal::remember_goal_distances(int b) {
  for (int i = 0; i < n_; ++i)
    memory_[static_cast<std::size_t>(b) * n_ + i] = distance(pos(b, i), pos(b, goal_entity(i)));
}

void MultiGoal::observe_copy(int b, float* col) const {
  for (int i = 0; i < n_; ++i) {
    const double* p = pos(b, i);
    const double* g = pos(b, goal_entity(i));
    float* row = col + stride_ * i;
    // Differences in double, then one rounding to float.
    row[0] = static_cast<float>(p[0]);
    row[1] = static_cast<float>(p[1]);
    row[2] = static_cast<float>(g[0] - p[0]);
    row[3] = static_cast<float>(g[1] - p[1]);
    if (hazards_ > 0) {
      int h = 0;
      hazard_margin(b, p, h);
      const double* q = pos(b, hazard_entity(h));
      row[4] = static_cast<float>(q[0] - p[0]);
      row[5] = static_cast<float>(q[1] - p[1]);
    }
  }
}

void MultiGoal::measure_copy(int b, const CopyMeasures& out) const {
  const double* last = memory_.data() + static_cast<std::size_t>(b) * n_;
  double reached = 0.0;
  for (int i = 0; i < n_; ++i) {
    const double* p = pos(b, i);
    const double d = distance(p, pos(b, goal_entity(i)));
    if (d < kGoalRadius) reached += 1.0;
    out.reward[i] = kProgressScale * (last[i] - d) + (d < kGoalRadius ? bonus_ : 0.0);
    int h = -1;
    const double inside = hazard_margin(b, p, h);  // +inf without hazards
    out.peak_margin[i] = std::min(box() - std::max(std::abs(p[0]), std::abs(p[1])), inside);
    out.utility[i] = inside < 0.0 ? -1.0 : 0.0;
    out.agent_done[i] = 0;  // a reached goal moves on: the episode only ends at the horizon
  }
  if (collision_cost_)
    for (int i = 0; i < n_; ++i)
      for (int j = i + 1; j < n_; ++j)
        if (distance(pos(b, i), pos(b, j)) < model_.size[i] + model_.size[j]) {
          out.utility[i] -= 1.0;
          out.utility[j] -= 1.0;
        }
  if (!constraint(0).has_average)
    for (int i = 0; i < n_; ++i) out.utility[i] = 0.0;
  out.episode_done = 0;
  out.figures[0] = reached;  // goals_reached
}

void MultiGoal::sparse_reward_copy(int b, double* reward) const {
  for (int i = 0; i < n_; ++i) reward[i] = distance(pos(b, i), pos(b, goal_entity(i))) < kGoalRadius ? bonus_ : 0.0;
}

void MultiGoal::advance_copy(int b, std::mt19937_64& rng) {
  for (int i = 0; i < n_; ++i)
    if (distance(pos(b, i), pos(b, goal_entity(i))) < kGoalRadius) place_goal(b, i, rng);
  remember_goal_distances(b);
}

void MultiGoal::describe(TaskView& v) const {
  for (int i = 0; i < n_; ++i) v.landmark_owner.push_back(i);  // goal i is agent i's
  for (int h = 0; h < hazards_; ++h) v.landmark_owner.push_back(-1);
  v.landmark_hazard.assign(static_cast<std::size_t>(n_), 0);
  v.landmark_hazard.resize(static_cast<std::size_t>(n_ + hazards_), 1);
  v.goal_radius = kGoalRadius;
}

}  // namespace depaint::env
