// The learner registry: the one place that maps `algorithm = "..."` to a LearnerSpec.
#include <deque>
#include <stdexcept>

#include "algo/learner.hpp"

namespace depaint::algo {

// Each built-in learner's spec lives in its own file.
LearnerSpec depaint_learner_spec();           // algo/depaint_learner.cpp
LearnerSpec cmix_learner_spec();              // algo/cmix_learner.cpp
LearnerSpec safe_dec_pg_learner_spec();       // algo/safe_dec_pg_learner.cpp
LearnerSpec mappo_lagrangian_learner_spec();  // algo/mappo_lagrangian_learner.cpp
LearnerSpec ippo_lagrangian_learner_spec();   // algo/ippo_lagrangian_learner.cpp

std::string Learner::save_agent_state(int) const {
  throw std::logic_error("this learner does not support checkpoints");
}
void Learner::load_agent_state(int, std::string_view) {
  throw std::logic_error("this learner does not support checkpoints");
}

void LearnerOptions::throw_wrong_type(const std::type_info& wanted) const {
  throw std::logic_error(std::string("learner options hold ") +
                         (value_.has_value() ? value_.type().name() : "nothing") + ", not " + wanted.name());
}

const LearnerOption* LearnerSpec::option(const std::string& key) const {
  for (const auto& o : options)
    if (o.key == key) return &o;
  return nullptr;
}

ActionRule LearnerSpec::action_rule(const LearnerSettings& settings) const {
  if (action_key.empty()) return ActionRule::kGreedy;
  const LearnerValue v = option(action_key)->get(settings.options);
  return std::get<std::string>(v) == "mode" ? ActionRule::kMostProbable : ActionRule::kSample;
}

namespace {

// A deque: registering a learner keeps references to the others valid.
std::deque<LearnerSpec>& registry() {
  static std::deque<LearnerSpec> learners = [] {
    std::deque<LearnerSpec> v;
    // One line per built-in learner.
    v.push_back(depaint_learner_spec());
    v.push_back(cmix_learner_spec());
    v.push_back(safe_dec_pg_learner_spec());
    v.push_back(mappo_lagrangian_learner_spec());
    v.push_back(ippo_lagrangian_learner_spec());
    return v;
  }();
  return learners;
}

}  // namespace

void register_learner(LearnerSpec spec) {
  auto& learners = registry();
  if (spec.name.empty() || !spec.default_options || !spec.make || !spec.member_layer_sizes || !spec.initial_team ||
      !spec.team_policy || !spec.memory || !spec.env_steps_per_iteration)
    throw std::logic_error("register_learner: " + spec.name +
                           " needs a name, default options, make, member_layer_sizes, initial_team, team_policy, "
                           "memory and env_steps_per_iteration");
  for (const auto& l : learners)
    if (l.name == spec.name)
      throw std::logic_error("register_learner: learner " + spec.name + " is already registered");
  if (!spec.action_key.empty()) {
    const LearnerOption* o = spec.option(spec.action_key);
    if (o == nullptr || o->choices != std::vector<std::string>{"sample", "mode"})
      throw std::logic_error("register_learner: " + spec.name + "'s action_key " + spec.action_key +
                             " must be one of its keys with the words sample | mode");
  }
  learners.push_back(std::move(spec));
}

const LearnerSpec& find_learner(const std::string& algorithm) {
  for (const auto& l : registry())
    if (l.name == algorithm) return l;
  std::string names;
  for (const auto& l : registry()) names += (names.empty() ? "" : ", ") + l.name;
  throw std::invalid_argument("algorithm: unknown learner \"" + algorithm + "\" (expected " + names + ")");
}

std::vector<std::string> learner_names() {
  std::vector<std::string> names;
  for (const auto& l : registry()) names.push_back(l.name);
  return names;
}

const std::string& default_learner() { return registry().front().name; }

LearnerSettings default_settings(const std::string& algorithm) {
  LearnerSettings s;
  s.algorithm = algorithm;
  s.options = find_learner(algorithm).default_options();
  return s;
}

}  // namespace depaint::algo
