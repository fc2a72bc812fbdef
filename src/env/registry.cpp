// The task registry and the factory on top of it, task options, and
// StepOutput's sizing (shared by every task).
#include "env/registry.hpp"

#include <cmath>

#include <algorithm>
#include <charconv>
#include <deque>
#include <stdexcept>

#include "env/cooperative_navigation.hpp"
#include "env/multi_goal.hpp"
#include "env/predator_prey.hpp"

namespace depaint::env {

void StepOutput::resize(int num_envs, int num_agents, int num_figures) {
  const std::size_t nb = static_cast<std::size_t>(num_envs) * num_agents;
  reward.assign(nb, 0.0);
  utility.assign(nb, 0.0);
  peak_margin.assign(nb, 0.0);
  agent_done.assign(nb, 0);
  episode_done.assign(static_cast<std::size_t>(num_envs), 0);
  figures.assign(static_cast<std::size_t>(num_envs) * num_figures, 0.0);
}

const std::vector<StepFigure>& BatchedTask::step_figures() const {
  static const std::vector<StepFigure> none;
  return none;
}

// --- Options ---

std::string option_text(const OptionValue& value) {
  if (const int* i = std::get_if<int>(&value)) return std::to_string(*i);
  if (const bool* b = std::get_if<bool>(&value)) return *b ? "true" : "false";
  if (const std::string* s = std::get_if<std::string>(&value)) return "\"" + *s + "\"";
  char buf[32];
  const auto end = std::to_chars(buf, buf + sizeof buf, std::get<double>(value)).ptr;  // shortest exact
  return std::string(buf, end);
}

namespace {

std::string range_text(const OptionRange& r) {
  const auto end = [](double v) { return std::isinf(v) ? std::string(v > 0 ? "inf" : "-inf") : option_text(v); };
  return std::string(r.lo_open ? "(" : "[") + end(r.lo) + ", " + end(r.hi) + (r.hi_open ? ")" : "]");
}

const char* type_name(const OptionValue& v) {
  return std::holds_alternative<int>(v)           ? "an integer"
         : std::holds_alternative<bool>(v)        ? "a boolean"
         : std::holds_alternative<std::string>(v) ? "a string"
                                                  : "a number";
}

}  // namespace

const OptionValue& TaskOptions::value(const std::string& key) const {
  const auto it = values_.find(key);
  if (it == values_.end()) throw std::invalid_argument("env." + key + ": not set");
  return it->second;
}

int TaskOptions::integer(const std::string& key) const {
  const OptionValue& v = value(key);
  if (const int* i = std::get_if<int>(&v)) return *i;
  throw std::invalid_argument("env." + key + ": expected an integer, got " + option_text(v));
}

double TaskOptions::number(const std::string& key) const {
  const OptionValue& v = value(key);
  if (const double* d = std::get_if<double>(&v)) return *d;
  if (const int* i = std::get_if<int>(&v)) return *i;
  throw std::invalid_argument("env." + key + ": expected a number, got " + option_text(v));
}

bool TaskOptions::boolean(const std::string& key) const {
  const OptionValue& v = value(key);
  if (const bool* b = std::get_if<bool>(&v)) return *b;
  throw std::invalid_argument("env." + key + ": expected a boolean, got " + option_text(v));
}

const std::string& TaskOptions::text(const std::string& key) const {
  const OptionValue& v = value(key);
  if (const std::string* s = std::get_if<std::string>(&v)) return *s;
  throw std::invalid_argument("env." + key + ": expected a string, got " + option_text(v));
}

TaskOption int_option(std::string key, int default_value, OptionRange range, std::string meaning) {
  return {std::move(key), default_value, range, std::move(meaning), {}, {}, {}};
}
TaskOption float_option(std::string key, double default_value, OptionRange range, std::string meaning) {
  return {std::move(key), default_value, range, std::move(meaning), {}, {}, {}};
}
TaskOption bool_option(std::string key, bool default_value, std::string meaning) {
  return {std::move(key), default_value, {}, std::move(meaning), {}, {}, {}};
}

std::vector<TaskOption> constraint_options() {
  return {float_option("box", 1.0, above(0), "b: half-width of the bounding box [-b, b]^2 of the peak constraint"),
          float_option("average_threshold", 10.0, {}, "c_i: average-constraint threshold, J_i^C >= c_i"),
          float_option("peak_threshold", 0.0, {}, "k_i: peak-constraint threshold, K_i >= k_i")};
}

TaskOption reward_mode_option() {
  return {"reward_mode",
          std::string("dense"),
          {},
          "what R_i pays: dense (the task's reward) | sparse (only on reaching: on the landmark, a capture, a goal; "
          "docs/config.md) | delayed (the episode's summed dense reward at its last step, 0 before)",
          {},
          {},
          {"dense", "sparse", "delayed"}};
}

RewardMode reward_mode_of(const TaskOptions& o) {
  const std::string& m = o.text("reward_mode");
  return m == "sparse" ? RewardMode::kSparse : m == "delayed" ? RewardMode::kDelayed : RewardMode::kDense;
}

const TaskOption* TaskSpec::option(const std::string& key) const {
  for (const auto& o : options)
    if (o.key == key) return &o;
  return nullptr;
}

const ControllerSpec* TaskSpec::controller(const std::string& name) const {
  for (const auto& c : controllers)
    if (c.name == name) return &c;
  return nullptr;
}

int push_towards(double dx, double dy, double dead_zone) {
  if (std::abs(dx) <= dead_zone && std::abs(dy) <= dead_zone) return 4;
  if (std::abs(dx) >= std::abs(dy)) return dx < 0 ? 0 : 1;
  return dy < 0 ? 2 : 3;
}

int keep_off_walls(double x, double y, double wall, int action) {
  if (x > wall) return 0;
  if (x < -wall) return 1;
  if (y > wall) return 2;
  if (y < -wall) return 3;
  return action;
}

TaskOptions TaskSpec::complete(const TaskOptions& given) const {
  TaskOptions out;
  for (const auto& [key, value] : given.values()) {
    const TaskOption* o = option(key);
    if (o == nullptr) throw std::invalid_argument("env." + key + " is not an option of " + name);
    OptionValue v = value;
    // An integer given for a float key is that number (box = 1).
    if (std::holds_alternative<double>(o->default_value) && std::holds_alternative<int>(v))
      v = static_cast<double>(std::get<int>(v));
    if (v.index() != o->default_value.index())
      throw std::invalid_argument("env." + key + ": expected " + type_name(o->default_value) + ", got " +
                                  option_text(v));
    out.set(key, v);
  }
  for (const auto& o : options)
    if (!out.has(o.key)) out.set(o.key, o.default_value);
  return out;
}

void TaskSpec::validate(const TaskOptions& complete_options) const {
  for (const auto& o : options) {
    const OptionValue& v = complete_options.value(o.key);
    if (std::holds_alternative<bool>(v)) continue;
    if (const std::string* s = std::get_if<std::string>(&v)) {
      if (!o.choices.empty() && std::find(o.choices.begin(), o.choices.end(), *s) == o.choices.end()) {
        std::string list;
        for (const auto& c : o.choices) list += (list.empty() ? "" : " | ") + c;
        throw std::invalid_argument("env." + o.key + " = " + option_text(v) + " is not one of " + list + " for " +
                                    name);
      }
      continue;
    }
    const double x = complete_options.number(o.key);
    if (!o.range.contains(x))
      throw std::invalid_argument("env." + o.key + " = " + option_text(v) + " is out of range " + range_text(o.range) +
                                  " for " + name);
  }
  if (check) check(complete_options);
}

// --- Registry ---

namespace {

std::deque<TaskSpec> built_in_tasks() {
  std::deque<TaskSpec> tasks;
  // One line per built-in task; each spec lives in the task's own file.
  tasks.push_back(cooperative_navigation_spec());
  tasks.push_back(predator_prey_spec());
  tasks.push_back(multi_goal_spec());
  return tasks;
}

// A deque: references handed out by find_task stay valid when a task is added.
std::deque<TaskSpec>& registry() {
  static std::deque<TaskSpec> tasks = built_in_tasks();
  return tasks;
}

}  // namespace

void register_task(TaskSpec spec) {
  auto& tasks = registry();
  if (spec.name.empty() || !spec.shape || !spec.make)
    throw std::logic_error("register_task: a task needs a name, a shape and a make function");
  for (const auto& t : tasks) {
    if (t.name == spec.name) throw std::logic_error("register_task: task " + spec.name + " is already registered");
    for (const auto& o : spec.options)
      if (const TaskOption* same = t.option(o.key); same && same->default_value.index() != o.default_value.index())
        throw std::logic_error("register_task: env." + o.key + " of " + spec.name + " has another type than " + t.name +
                               "'s (a shared key is one key)");
  }
  tasks.push_back(std::move(spec));
}

const TaskSpec& find_task(const std::string& name) {
  for (const auto& t : registry())
    if (t.name == name) return t;
  std::string known;
  for (const auto& n : task_names()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("env.name: unknown task '" + name + "' (expected one of " + known + ")");
}

std::vector<std::string> task_names() {
  std::vector<std::string> names;
  for (const auto& t : registry()) names.push_back(t.name);
  return names;
}

std::vector<std::string> tasks_with_option(const std::string& key) {
  std::vector<std::string> names;
  for (const auto& t : registry())
    if (t.option(key) != nullptr) names.push_back(t.name);
  return names;
}

std::unique_ptr<BatchedTask> make_task(const TaskConfig& config, int num_envs, std::uint64_t seed,
                                       std::uint64_t stream) {
  const TaskSpec& spec = find_task(config.name);
  TaskConfig complete{config.name, spec.complete(config.options)};
  spec.validate(complete.options);
  if (num_envs < 1) throw std::invalid_argument("num_envs must be >= 1, got " + std::to_string(num_envs));
  return spec.make(complete, num_envs, seed, stream);
}

std::vector<ObservationSlice> consecutive_slices(int num_agents, int size) {
  std::vector<ObservationSlice> slices;
  for (int i = 0; i < num_agents; ++i) slices.push_back({size * i, size});
  return slices;
}

TaskShape task_shape(const TaskConfig& config) {
  const TaskSpec& spec = find_task(config.name);
  const TaskOptions complete = spec.complete(config.options);
  spec.validate(complete);
  TaskShape shape = spec.shape(complete);
  // The layout is the task's declaration; a wrong one is the task's bug, not the user's.
  if (shape.num_actions < 1)
    throw std::logic_error(config.name + ": the task's shape declares no actions (TaskShape::num_actions)");
  for (const StepFigure& f : shape.step_figures)
    if (f.name.empty() || f.column.empty())
      throw std::logic_error(config.name + ": a step figure of the task's shape has no name or no column");
  if (!shape.local_observation.empty()) {
    if (static_cast<int>(shape.local_observation.size()) != shape.num_agents)
      throw std::logic_error(config.name + ": the task's shape declares " +
                             std::to_string(shape.local_observation.size()) + " local observations for " +
                             std::to_string(shape.num_agents) + " agents");
    for (int i = 0; i < shape.num_agents; ++i) {
      const ObservationSlice& o = shape.local_observation[static_cast<std::size_t>(i)];
      if (o.size < 1 || o.offset < 0 || o.offset + o.size > shape.state_dim)
        throw std::logic_error(config.name + ": agent " + std::to_string(i) + "'s local observation (" +
                               std::to_string(o.size) + " numbers at offset " + std::to_string(o.offset) +
                               ") does not fit the " + std::to_string(shape.state_dim) + "-number state");
    }
  }
  return shape;
}

}  // namespace depaint::env
