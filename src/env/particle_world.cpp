// Particle-world (MPE) physics on structure-of-arrays state (the constants:
// docs/formats.md, "physics"); the evaluation order follows MPE's
// core.py so that results stay close to the reference code.
#include "env/particle_world.hpp"

#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <string>

#include "env/task.hpp"

namespace depaint::env {

namespace {

// Unit force direction per discrete action: 0:-x 1:+x 2:-y 3:+y 4:none.
constexpr double kActionDir[kParticleActions][2] = {{-1, 0}, {1, 0}, {0, -1}, {0, 1}, {0, 0}};

void check_model_sizes(const WorldModel& m) {
  const auto e = static_cast<std::size_t>(m.num_entities);
  auto bad = [](const char* what) { throw std::invalid_argument(std::string("WorldModel: ") + what); };
  if (m.num_entities < 0 || m.num_agents < 0 || m.num_agents > m.num_entities)
    bad("need 0 <= num_agents <= num_entities");
  if (m.size.size() != e) bad("size must have num_entities entries");
  if (m.mass.size() != e) bad("mass must have num_entities entries");
  if (m.max_speed.size() != e) bad("max_speed must have num_entities entries");
  if (m.movable.size() != e) bad("movable must have num_entities entries");
  if (m.collide.size() != e) bad("collide must have num_entities entries");
  if (!m.sensitivity.empty() && m.sensitivity.size() != static_cast<std::size_t>(m.num_agents))
    bad("sensitivity must be empty or have num_agents entries");
  for (double mass : m.mass)
    if (!(mass > 0)) bad("mass must be > 0");
}

// Contact forces (from the positions before the step, which are still in
// `pos`) added to `force`, then integration. `force` of copy b already holds
// the agents' own forces; every other entity's entry is zero.
void contacts_and_integrate(const WorldModel& m, WorldData& d, int b) {
  const int ne = m.num_entities;
  const PhysicsConstants& c = m.constants;
  const std::size_t base = static_cast<std::size_t>(b) * ne * 2;
  const double* p = d.pos.data() + base;
  double* v = d.vel.data() + base;
  double* f = d.force.data() + base;

  for (int a = 0; a < ne; ++a) {
    if (!m.collide[a]) continue;
    for (int o = a + 1; o < ne; ++o) {
      if (!m.collide[o]) continue;
      const double dx = p[2 * a] - p[2 * o];
      const double dy = p[2 * a + 1] - p[2 * o + 1];
      const double dist = std::sqrt(dx * dx + dy * dy);
      const double pen = contact_penetration(dist, m.size[a] + m.size[o], c.contact_margin);
      if (pen == 0.0) continue;  // far apart: exp underflowed, the force is exactly zero
      double fx, fy;
      if (dist == 0.0) {
        // Coincident centres have no direction; without a force they would stay
        // merged for good (two prey clamped into one corner did). A fixed
        // direction keeps it deterministic: the lower index is pushed along +x.
        fx = c.contact_force * pen;
        fy = 0.0;
      } else {
        const double scale = c.contact_force * pen / dist;
        fx = scale * dx;
        fy = scale * dy;
      }
      if (m.movable[a]) {
        f[2 * a] += fx;
        f[2 * a + 1] += fy;
      }
      if (m.movable[o]) {
        f[2 * o] -= fx;
        f[2 * o + 1] -= fy;
      }
    }
  }

  const double keep = 1.0 - c.damping;
  for (int e = 0; e < ne; ++e) {
    if (!m.movable[e]) continue;
    double vx = v[2 * e] * keep + (f[2 * e] / m.mass[e]) * c.dt;
    double vy = v[2 * e + 1] * keep + (f[2 * e + 1] / m.mass[e]) * c.dt;
    const double vmax = m.max_speed[e];
    if (vmax > 0) {
      const double speed = std::sqrt(vx * vx + vy * vy);
      if (speed > vmax) {
        vx = vx / speed * vmax;
        vy = vy / speed * vmax;
      }
    }
    v[2 * e] = vx;
    v[2 * e + 1] = vy;
    d.pos[base + 2 * e] += vx * c.dt;
    d.pos[base + 2 * e + 1] += vy * c.dt;
  }
}

void clear_forces(WorldData& d, std::size_t base, int ne) {
  for (int k = 0; k < 2 * ne; ++k) d.force[base + k] = 0.0;
}

}  // namespace

void WorldData::resize(const WorldModel& model, int envs) {
  check_model_sizes(model);
  if (envs < 0) throw std::invalid_argument("WorldData: num_envs must be >= 0");
  num_envs = envs;
  const std::size_t len = static_cast<std::size_t>(envs) * model.num_entities * 2;
  pos.assign(len, 0.0);
  vel.assign(len, 0.0);
  force.assign(len, 0.0);
}

void snapshot_world(const WorldModel& model, const WorldData& data, int b, int bodies, WorldSnapshot& out) {
  if (b < 0 || b >= data.num_envs || bodies < 0 || bodies > model.num_entities)
    throw std::out_of_range("snapshot_world: index out of range");
  out.pos.clear();
  out.vel.clear();
  out.landmarks.clear();
  for (int e = 0; e < model.num_entities; ++e) {
    const std::size_t k = (static_cast<std::size_t>(b) * model.num_entities + e) * 2;
    if (e < bodies) {
      out.pos.push_back({data.pos[k], data.pos[k + 1]});
      out.vel.push_back({data.vel[k], data.vel[k + 1]});
    } else {
      out.landmarks.push_back({data.pos[k], data.pos[k + 1]});
    }
  }
}

double contact_penetration(double dist, double dist_min, double margin) {
  const double x = -(dist - dist_min) / margin;
  // softplus(x) = log(1 + e^x): for x > 0 write it as x + log1p(e^-x) so e^x never overflows.
  if (x > 0) return margin * (x + std::log1p(std::exp(-x)));
  // e^x underflows to exactly 0 below about -745; skip the libm calls (same result).
  if (x < -750.0) return 0.0;
  const double y = std::exp(x);
  // Below x = -40, y < 5e-18 and log1p(y) = y (1 - y/2 + ...) is within 3e-18 relative
  // of y, far under half an ulp: the correctly rounded log1p(y) is y itself. Skipping
  // the call halves the cost of the common "near but not touching" pairs.
  if (x < -40.0) return margin * y;
  return margin * std::log1p(y);
}

void step_world(const WorldModel& m, WorldData& d, const int* actions) {
  const int ne = m.num_entities, na = m.num_agents;
  // Validate first so that a bad action leaves every copy untouched.
  const std::size_t total = static_cast<std::size_t>(d.num_envs) * na;
  for (std::size_t k = 0; k < total; ++k)
    if (actions[k] < 0 || actions[k] >= kParticleActions)
      throw std::out_of_range("step_world: action " + std::to_string(actions[k]) + " outside [0, " +
                              std::to_string(kParticleActions) + ")");
  for (int b = 0; b < d.num_envs; ++b) {
    const std::size_t base = static_cast<std::size_t>(b) * ne * 2;
    clear_forces(d, base, ne);
    for (int i = 0; i < na; ++i) {
      if (!m.movable[i]) continue;
      const double s =
          (m.sensitivity.empty() || m.sensitivity[i] <= 0) ? m.constants.default_sensitivity : m.sensitivity[i];
      const int a = actions[static_cast<std::size_t>(b) * na + i];
      d.force[base + 2 * i] = kActionDir[a][0] * s;
      d.force[base + 2 * i + 1] = kActionDir[a][1] * s;
    }
    contacts_and_integrate(m, d, b);
  }
}

void step_world_forces(const WorldModel& m, WorldData& d, const double* agent_forces) {
  const int ne = m.num_entities, na = m.num_agents;
  for (int b = 0; b < d.num_envs; ++b) {
    const std::size_t base = static_cast<std::size_t>(b) * ne * 2;
    clear_forces(d, base, ne);
    const double* af = agent_forces + static_cast<std::size_t>(b) * na * 2;
    for (int i = 0; i < na; ++i) {
      if (!m.movable[i]) continue;
      d.force[base + 2 * i] = af[2 * i];
      d.force[base + 2 * i + 1] = af[2 * i + 1];
    }
    contacts_and_integrate(m, d, b);
  }
}

BodyView body_view(const WorldModel& model, int entity, std::string type, bool learner) {
  const auto e = static_cast<std::size_t>(entity);
  BodyView b{std::move(type), model.size[e], learner};
  b.mass = model.mass[e];
  b.accel = e < model.sensitivity.size() ? model.sensitivity[e] : 0.0;
  b.max_speed = model.max_speed[e] > 0 ? model.max_speed[e] : 0.0;
  return b;
}

}  // namespace depaint::env
