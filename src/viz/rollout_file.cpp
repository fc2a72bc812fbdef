// The rollout file format (docs/formats.md, "rollout"): JSON Lines to and from a Rollout.
#include "viz/rollout_file.hpp"

#include <cmath>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

#include "io/atomic_file.hpp"

namespace depaint::viz {

namespace {

using json = nlohmann::ordered_json;  // keys in the documented order

// JSON has no inf/nan (coop-nav's utility is +inf for a lone agent): write them as strings.
json num(double v) {
  if (std::isfinite(v)) return v;
  return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
}

json vec2s(const std::vector<Vec2>& v) {
  json a = json::array();
  for (const auto& p : v) a.push_back({num(p[0]), num(p[1])});
  return a;
}

template <class T>
json nums(const std::vector<T>& v) {
  json a = json::array();
  for (const auto& x : v) a.push_back(num(static_cast<double>(x)));
  return a;
}

json state_json(json j, const WorldState& s) {
  j["pos"] = vec2s(s.pos);
  j["vel"] = vec2s(s.vel);
  j["landmarks"] = vec2s(s.landmarks);
  return j;
}

// --- Reading: every access checks the type and names the line and key. ---
struct Line {
  const std::string& source;
  int number;
  const json& j;

  [[noreturn]] void fail(const std::string& what) const {
    throw RolloutError(source + ":" + std::to_string(number) + ": " + what);
  }
  const json& field(const char* key) const {
    if (!j.contains(key)) fail("missing key '" + std::string(key) + "'");
    return j.at(key);
  }
  double as_double(const json& v, const std::string& key) const {
    if (v.is_number()) return v.get<double>();
    if (v.is_string()) {
      const auto s = v.get<std::string>();
      if (s == "inf") return std::numeric_limits<double>::infinity();
      if (s == "-inf") return -std::numeric_limits<double>::infinity();
      if (s == "nan") return std::numeric_limits<double>::quiet_NaN();
    }
    fail("key '" + key + "' must be a number");
  }
  double number_of(const char* key) const { return as_double(field(key), key); }
  // A finite number in [lo, hi] (a NaN fails the comparison too).
  double bounded(const std::string& key, double v, double lo, double hi, const char* range) const {
    if (!(std::isfinite(v) && v >= lo && v <= hi)) fail("key '" + key + "' must be " + range + ", got " + shown(v));
    return v;
  }
  static std::string shown(double v) {
    std::ostringstream o;
    o << v;
    return o.str();
  }
  // An integer in [lo, hi], read without wrapping (4294967297 is not 1).
  long long integer_in(const json& v, const std::string& key, long long lo, long long hi) const {
    const std::string range = "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
    if (!v.is_number_integer()) fail("key '" + key + "' must be " + range);
    if (v.is_number_unsigned()) {
      const auto u = v.get<std::uint64_t>();
      if (u > static_cast<std::uint64_t>(hi)) fail("key '" + key + "' must be " + range + ", got " + std::to_string(u));
      return static_cast<long long>(u);
    }
    const auto x = v.get<std::int64_t>();
    if (x < lo || x > hi) fail("key '" + key + "' must be " + range + ", got " + std::to_string(x));
    return x;
  }
  long long integer(const char* key, long long lo = 0, long long hi = std::numeric_limits<int>::max()) const {
    return integer_in(field(key), key, lo, hi);
  }
  bool boolean(const char* key) const {
    const json& v = field(key);
    if (!v.is_boolean()) fail("key '" + std::string(key) + "' must be true or false");
    return v.get<bool>();
  }
  std::string string(const char* key) const {
    const json& v = field(key);
    if (!v.is_string()) fail("key '" + std::string(key) + "' must be a string");
    return v.get<std::string>();
  }
  const json& array(const char* key, std::size_t size) const {
    const json& v = field(key);
    if (!v.is_array()) fail("key '" + std::string(key) + "' must be an array");
    if (size != std::numeric_limits<std::size_t>::max() && v.size() != size)
      fail("key '" + std::string(key) + "' has " + std::to_string(v.size()) + " entries, expected " +
           std::to_string(size));
    return v;
  }
  std::vector<double> doubles(const char* key, std::size_t size) const {
    std::vector<double> out;
    for (const auto& v : array(key, size)) out.push_back(as_double(v, key));
    return out;
  }
  std::vector<Vec2> points(const char* key, std::size_t size) const {
    std::vector<Vec2> out;
    for (const auto& v : array(key, size)) {
      if (!v.is_array() || v.size() != 2) fail("key '" + std::string(key) + "' must hold [x, y] pairs");
      const Vec2 q{as_double(v[0], key), as_double(v[1], key)};
      if (!std::isfinite(q[0]) || !std::isfinite(q[1])) fail("key '" + std::string(key) + "' must hold finite numbers");
      out.push_back(q);
    }
    return out;
  }
  WorldState state(const RolloutHeader& h) const {
    WorldState s;
    s.pos = points("pos", h.bodies.size());
    s.vel = points("vel", h.bodies.size());
    s.landmarks = points("landmarks", h.landmark_sizes.size());
    return s;
  }
};

// Bounds on the header's numbers (docs/formats.md, "rollout"): the drawing
// scales by box, so a size or radius may be at most kSizeBound x box, and box
// itself at most kBoxBound (the tasks use 1; a larger one only zooms out).
constexpr double kBoxBound = 1e6;
constexpr double kSizeBound = 100.0;

RolloutHeader parse_header(const Line& l) {
  if (l.string("kind") != "header") l.fail("the first line must be the header ({\"kind\":\"header\",...})");
  if (l.string("format") != "depaint-rollout") l.fail("key 'format' must be \"depaint-rollout\"");
  RolloutHeader h;
  h.version = static_cast<int>(l.integer("version"));
  if (h.version != 1) l.fail("unsupported version " + std::to_string(h.version) + " (expected 1)");
  h.task = l.string("task");
  h.num_agents = static_cast<int>(l.integer("num_agents", 1, 1 << 20));
  h.box = l.bounded("box", l.number_of("box"), std::numeric_limits<double>::min(), kBoxBound, "in (0, 1e6]");
  const double size_max = kSizeBound * h.box;
  const std::string size_range = "in (0, 100 x box]";
  for (const auto& b : l.array("bodies", std::numeric_limits<std::size_t>::max())) {
    const Line bl{l.source, l.number, b};
    if (!b.is_object()) l.fail("key 'bodies' must hold objects");
    const double size = bl.bounded("bodies.size", bl.number_of("size"), std::numeric_limits<double>::min(), size_max,
                                   size_range.c_str());
    env::BodyView body{bl.string("type"), size, bl.boolean("learner")};
    // Mass, action force scale and speed clamp: absent in files written before they were recorded.
    if (b.contains("mass"))
      body.mass =
          bl.bounded("bodies.mass", bl.number_of("mass"), std::numeric_limits<double>::min(), 1e12, "in (0, 1e12]");
    if (b.contains("accel")) body.accel = bl.bounded("bodies.accel", bl.number_of("accel"), 0.0, 1e12, "in [0, 1e12]");
    if (b.contains("max_speed"))
      body.max_speed = bl.bounded("bodies.max_speed", bl.number_of("max_speed"), 0.0, 1e12, "in [0, 1e12]");
    h.bodies.push_back(body);
  }
  if (h.bodies.size() < static_cast<std::size_t>(h.num_agents))
    l.fail("key 'bodies' has fewer entries than num_agents");
  h.landmark_sizes = l.doubles("landmark_sizes", std::numeric_limits<std::size_t>::max());
  for (double s : h.landmark_sizes)
    l.bounded("landmark_sizes", s, std::numeric_limits<double>::min(), size_max, size_range.c_str());
  h.goal_radius = l.bounded("goal_radius", l.number_of("goal_radius"), 0.0, size_max, "in [0, 100 x box]");
  if (l.j.contains("landmark_owner")) {
    for (double o : l.doubles("landmark_owner", h.landmark_sizes.size())) {
      if (!(o == std::floor(o) && o >= -1 && o < h.num_agents))
        l.fail("key 'landmark_owner' must hold learner indices in [0, num_agents) or -1");
      h.landmark_owner.push_back(static_cast<int>(o));
    }
  } else {
    // Files written before the field: only cooperative navigation had landmarks, landmark l agent l's.
    for (std::size_t k = 0; k < h.landmark_sizes.size(); ++k)
      h.landmark_owner.push_back(static_cast<int>(k % static_cast<std::size_t>(h.num_agents)));
  }
  // Optional (absent in files of tasks without hazards).
  if (l.j.contains("landmark_hazard"))
    for (double f : l.doubles("landmark_hazard", h.landmark_sizes.size())) {
      if (f != 0.0 && f != 1.0) l.fail("key 'landmark_hazard' must hold 0 or 1 per landmark");
      h.landmark_hazard.push_back(static_cast<std::uint8_t>(f));
    }
  // Optional (absent in files without an inner prey wall).
  h.prey_wall = l.j.contains("prey_wall") ? l.number_of("prey_wall") : 0.0;
  if (!(h.prey_wall >= 0.0 && h.prey_wall <= h.box)) l.fail("key 'prey_wall' must be in [0, box]");
  h.peak_thresholds = l.doubles("peak_thresholds", static_cast<std::size_t>(h.num_agents));
  for (double k : h.peak_thresholds)
    if (std::isnan(k)) l.fail("key 'peak_thresholds' must hold numbers, not nan");
  h.horizon = static_cast<int>(l.integer("horizon", 1));
  h.episodes = static_cast<int>(l.integer("episodes", 1));
  const json& seed = l.field("seed");
  if (!seed.is_number_unsigned() && !(seed.is_number_integer() && seed.get<long long>() >= 0))
    l.fail("key 'seed' must be a non-negative integer");
  h.seed = seed.get<std::uint64_t>();
  h.dt = l.bounded("dt", l.number_of("dt"), std::numeric_limits<double>::min(), 1e3, "in (0, 1000]");
  h.physics.dt = h.dt;
  if (l.j.contains("physics")) {  // optional: files from before it was written hold the defaults
    const json& p = l.field("physics");
    if (!p.is_object()) l.fail("key 'physics' must be an object");
    const Line pl{l.source, l.number, p};
    const double big = 1e12;
    h.physics.damping = pl.bounded("physics.damping", pl.number_of("damping"), 0.0, 1.0, "in [0, 1]");
    h.physics.contact_force =
        pl.bounded("physics.contact_force", pl.number_of("contact_force"), 0.0, big, "in [0, 1e12]");
    h.physics.contact_margin = pl.bounded("physics.contact_margin", pl.number_of("contact_margin"),
                                          std::numeric_limits<double>::min(), size_max, "in (0, 100 x box]");
    h.physics.default_sensitivity =
        pl.bounded("physics.default_sensitivity", pl.number_of("default_sensitivity"), 0.0, big, "in [0, 1e12]");
  }
  h.policy = l.string("policy");
  h.config_toml = l.string("config");
  return h;
}

}  // namespace

std::string to_jsonl(const Rollout& r) {
  const RolloutHeader& h = r.header;
  std::string text;
  json bodies = json::array();
  for (const auto& b : h.bodies)
    bodies.push_back({{"type", b.type},
                      {"size", b.size},
                      {"learner", b.learner},
                      {"mass", b.mass},
                      {"accel", b.accel},
                      {"max_speed", b.max_speed}});
  json header = {{"kind", "header"},
                 {"format", "depaint-rollout"},
                 {"version", h.version},
                 {"task", h.task},
                 {"num_agents", h.num_agents},
                 {"bodies", bodies},
                 {"landmark_sizes", nums(h.landmark_sizes)},
                 {"goal_radius", h.goal_radius},
                 {"box", h.box},
                 {"peak_thresholds", nums(h.peak_thresholds)},
                 {"horizon", h.horizon},
                 {"episodes", h.episodes},
                 {"seed", h.seed},
                 {"dt", h.dt},
                 {"physics",
                  {{"damping", h.physics.damping},
                   {"contact_force", h.physics.contact_force},
                   {"contact_margin", h.physics.contact_margin},
                   {"default_sensitivity", h.physics.default_sensitivity}}},
                 {"policy", h.policy},
                 {"config", h.config_toml}};
  if (h.prey_wall > 0) header["prey_wall"] = h.prey_wall;
  if (!h.landmark_owner.empty()) header["landmark_owner"] = h.landmark_owner;
  if (!h.landmark_hazard.empty()) header["landmark_hazard"] = h.landmark_hazard;
  text += header.dump() + "\n";
  for (std::size_t e = 0; e < r.episodes.size(); ++e) {
    const RolloutEpisode& ep = r.episodes[e];
    text += state_json({{"kind", "episode"}, {"episode", e}, {"steps", ep.steps.size()}}, ep.initial).dump() + "\n";
    for (std::size_t t = 0; t < ep.steps.size(); ++t) {
      const RolloutStep& s = ep.steps[t];
      json prob = json::array();
      for (const auto& pr : s.prob) prob.push_back(nums(std::vector<double>(pr.begin(), pr.end())));
      json j = {{"kind", "step"},
                {"episode", e},
                {"t", t},
                {"action", s.action},
                {"prob", prob},
                {"reward", nums(s.reward)},
                {"utility", nums(s.utility)},
                {"peak_margin", nums(s.peak_margin)},
                {"agent_done", s.agent_done},
                {"episode_done", s.episode_done},
                {"truncated", s.truncated},
                {"capture_count", num(s.capture_count)}};
      text += state_json(std::move(j), s.state).dump() + "\n";
    }
  }
  return text;
}

Rollout parse_jsonl(const std::string& text, const std::string& source) {
  Rollout r;
  std::istringstream in(text);
  std::string raw;
  int number = 0;
  bool have_header = false;
  std::size_t expected_steps = 0;
  std::size_t num_actions = 0;  // the task's actions: the first step's prob arrays fix it for the file
  while (std::getline(in, raw)) {
    ++number;
    if (raw.empty()) continue;
    json j;
    try {
      j = json::parse(raw);
    } catch (const json::exception& e) {  // parse_error, or out_of_range for 1e309
      throw RolloutError(source + ":" + std::to_string(number) + ": not valid JSON (" + e.what() + ")");
    }
    const Line l{source, number, j};
    if (!j.is_object()) l.fail("each line must be a JSON object");
    if (!have_header) {
      r.header = parse_header(l);
      have_header = true;
      continue;
    }
    const RolloutHeader& h = r.header;
    const std::string kind = l.string("kind");
    const std::size_t n = static_cast<std::size_t>(h.num_agents);
    if (kind == "episode") {
      if (!r.episodes.empty() && r.episodes.back().steps.size() != expected_steps)
        l.fail("episode " + std::to_string(r.episodes.size() - 1) + " has " +
               std::to_string(r.episodes.back().steps.size()) + " steps, its line said " +
               std::to_string(expected_steps));
      if (l.integer("episode") != static_cast<long long>(r.episodes.size()))
        l.fail("key 'episode' must be " + std::to_string(r.episodes.size()) + " (episodes in order)");
      const long long steps = l.integer("steps", 1, h.horizon);
      expected_steps = static_cast<std::size_t>(steps);
      r.episodes.push_back({l.state(h), {}});
    } else if (kind == "step") {
      if (r.episodes.empty()) l.fail("a step before any episode line");
      RolloutEpisode& ep = r.episodes.back();
      if (l.integer("episode") != static_cast<long long>(r.episodes.size() - 1) ||
          l.integer("t") != static_cast<long long>(ep.steps.size()))
        l.fail("keys 'episode' and 't' must be " + std::to_string(r.episodes.size() - 1) + " and " +
               std::to_string(ep.steps.size()) + " (steps in order)");
      if (ep.steps.size() >= expected_steps) l.fail("more steps than the episode line said");
      RolloutStep s;
      for (const auto& pr : l.array("prob", n)) {
        if (!pr.is_array() || pr.size() == 0 || (num_actions != 0 && pr.size() != num_actions))
          l.fail("key 'prob' must hold " +
                 (num_actions != 0 ? std::to_string(num_actions) : std::string("the task's")) +
                 " probabilities per agent (one per action)");
        num_actions = pr.size();
        std::vector<double> p(num_actions);
        for (std::size_t a = 0; a < num_actions; ++a) p[a] = l.as_double(pr[a], "prob");
        double sum = 0;
        for (double v : p) sum += v;
        for (double v : p)
          if (!(v >= 0 && v <= 1) || !(std::fabs(sum - 1) <= 1e-3))
            l.fail("key 'prob' must hold probabilities in [0, 1] summing to 1 per agent");
        s.prob.push_back(std::move(p));
      }
      for (const auto& a : l.array("action", n))
        s.action.push_back(static_cast<int>(l.integer_in(a, "action", 0, static_cast<long long>(num_actions) - 1)));
      s.reward = l.doubles("reward", n);
      s.utility = l.doubles("utility", n);
      s.peak_margin = l.doubles("peak_margin", n);
      for (const auto& d : l.array("agent_done", n))
        s.agent_done.push_back(static_cast<std::uint8_t>(l.integer_in(d, "agent_done", 0, 1)));
      s.episode_done = l.boolean("episode_done");
      s.truncated = l.boolean("truncated");
      s.capture_count = l.number_of("capture_count");
      s.state = l.state(h);
      ep.steps.push_back(std::move(s));
    } else {
      l.fail("unknown kind '" + kind + "' (expected episode or step)");
    }
  }
  if (!have_header) throw RolloutError(source + ": empty rollout file (no header line)");
  if (r.episodes.size() != static_cast<std::size_t>(r.header.episodes))
    throw RolloutError(source + ": holds " + std::to_string(r.episodes.size()) + " episodes, the header says " +
                       std::to_string(r.header.episodes) + " (truncated?)");
  if (r.episodes.back().steps.size() != expected_steps)
    throw RolloutError(source + ": the last episode has " + std::to_string(r.episodes.back().steps.size()) +
                       " steps, its line said " + std::to_string(expected_steps) + " (truncated?)");
  return r;
}

void write_rollout(const std::string& path, const Rollout& rollout) { io::write_file_atomic(path, to_jsonl(rollout)); }

Rollout read_rollout(const std::string& path) {
  std::string text;
  try {
    text = io::read_file(path);
  } catch (const std::exception& e) {
    throw RolloutError(std::string("rollout file: ") + e.what());
  }
  return parse_jsonl(text, path);
}

double team_return(const RolloutEpisode& episode, std::size_t steps) {
  double sum = 0;
  for (std::size_t t = 0; t < steps && t < episode.steps.size(); ++t)
    for (double r : episode.steps[t].reward) sum += r;
  return sum;
}

}  // namespace depaint::viz
