// A Python environment's task from its saved [env] section (saved_task.hpp).
#include "saved_task.hpp"

#include <algorithm>
#include <stdexcept>

#include "algo/learner.hpp"
#include "io/config.hpp"

namespace depaint::python {

namespace {

std::string layout_text(const std::vector<env::ObservationSlice>& slices) {
  std::string text;
  for (const auto& s : slices)
    text += (text.empty() ? "" : ",") + std::to_string(s.offset) + ":" + std::to_string(s.size);
  return text;
}

// "offset:size,..." back into slices; anything else is a std::invalid_argument naming the key.
std::vector<env::ObservationSlice> parse_layout(const std::string& text) {
  std::vector<env::ObservationSlice> slices;
  std::size_t at = 0;
  while (at < text.size()) {
    const std::size_t end = std::min(text.find(',', at), text.size());
    const std::string item = text.substr(at, end - at);
    const std::size_t colon = item.find(':');
    try {
      std::size_t used_offset = 0, used_size = 0;
      if (colon == std::string::npos) throw std::invalid_argument(item);
      const int offset = std::stoi(item.substr(0, colon), &used_offset);
      const int size = std::stoi(item.substr(colon + 1), &used_size);
      if (used_offset != colon || used_size != item.size() - colon - 1) throw std::invalid_argument(item);
      slices.push_back({offset, size});
    } catch (const std::logic_error&) {
      throw std::invalid_argument("env.observation_layout = \"" + text + "\" is not a list of offset:size per agent");
    }
    at = end + 1;
  }
  return slices;
}

}  // namespace

std::vector<env::TaskOption> layout_options(const env::TaskShape& shape) {
  const auto fixed_int = [](const char* key, int value, const char* meaning) {
    const double v = value;
    return env::int_option(key, value, env::OptionRange{v, v, false, false}, meaning);
  };
  std::vector<env::TaskOption> options = {
      fixed_int("agents", shape.num_agents, "the environment's agents (its possible_agents; fixed)"),
      fixed_int("state_dim", shape.state_dim, "numbers in the environment's state() (fixed)"),
      fixed_int("actions", shape.num_actions,
                "the environment's discrete actions per agent (its action_space; fixed)")};
  env::TaskOption layout{"observation_layout",
                         layout_text(shape.local_observation),
                         {},
                         "each agent's own slice of state(), offset:size in agent order (\"\": none; fixed)",
                         {},
                         {},
                         {layout_text(shape.local_observation)}};
  options.push_back(std::move(layout));
  return options;
}

namespace {

// The layout-only task of a saved name: its shape comes from its options, so files of different runs
// that carry the same name (python_env_1 is every process's first environment) each get their own.
env::TaskSpec layout_only_spec(const std::string& name) {
  env::TaskSpec spec;
  spec.name = name;
  spec.options = {env::int_option("agents", 1, env::at_least(1), "the environment's agents (its possible_agents)"),
                  env::int_option("state_dim", 1, env::at_least(1), "numbers in the environment's state()"),
                  env::int_option("actions", env::kParticleActions, env::at_least(1),
                                  "the environment's discrete actions per agent (its action_space)"),
                  {"observation_layout",
                   std::string(),
                   {},
                   "each agent's own slice of state(), offset:size in agent order",
                   {},
                   {},
                   {}}};
  const auto slices = [](const env::TaskOptions& o) { return parse_layout(o.text("observation_layout")); };
  spec.check = [slices](const env::TaskOptions& o) {
    const auto layout = slices(o);
    const int n = o.integer("agents"), dim = o.integer("state_dim");
    bool fits = layout.empty() || static_cast<int>(layout.size()) == n;
    for (const auto& s : layout) fits = fits && s.size >= 1 && s.offset >= 0 && s.offset + s.size <= dim;
    if (!fits)
      throw std::invalid_argument("env.observation_layout = \"" + o.text("observation_layout") +
                                  "\" does not give each of the " + std::to_string(n) + " agents a slice of the " +
                                  std::to_string(dim) + "-number state");
  };
  spec.shape = [slices](const env::TaskOptions& o) {
    env::TaskShape shape;
    shape.num_agents = o.integer("agents");
    shape.state_dim = o.integer("state_dim");
    shape.num_actions = o.integer("actions");
    shape.agent_types.assign(static_cast<std::size_t>(shape.num_agents), "agent");
    shape.local_observation = slices(o);
    return shape;
  };
  spec.make = [name](const env::TaskConfig&, int, std::uint64_t, std::uint64_t) -> std::unique_ptr<env::BatchedTask> {
    throw std::invalid_argument("env.name: " + name +
                                " is a Python environment's task; this process knows only the layout its policy "
                                "file saved, so it cannot be stepped (train or evaluate with the environment "
                                "itself: depaint.train(env=...))");
  };
  return spec;
}

}  // namespace

std::vector<std::string> saved_python_task(const io::PolicyFile& policy, const std::string& where) {
  const env::TaskConfig saved = io::saved_task_in(policy.config_toml);
  if (!saved.name.starts_with(kPythonTaskPrefix)) return {};
  const auto known = env::task_names();
  if (std::find(known.begin(), known.end(), saved.name) == known.end())
    env::register_task(layout_only_spec(saved.name));
  if (policy.layer_sizes.empty()) throw std::invalid_argument(where + ": the policy has no networks");
  // Keys files written before them lack, from the policy's sizes as those files were read then.
  std::vector<std::string> overrides;
  if (!saved.options.has("agents")) overrides.push_back("env.agents=" + std::to_string(policy.num_agents));
  if (!saved.options.has("state_dim")) {
    // A member reads the whole state, or (a learner of local observations) its own equal share of it, in order.
    const bool local = algo::find_learner(io::algorithm_in(policy.config_toml)).local_observations;
    const int width = policy.layer_sizes.front();
    overrides.push_back("env.state_dim=" + std::to_string(local ? width * policy.num_agents : width));
    if (local)
      overrides.push_back("env.observation_layout=" + layout_text(env::consecutive_slices(policy.num_agents, width)));
  }
  const auto integer = [&](const char* key) {
    const int* v = saved.options.has(key) ? std::get_if<int>(&saved.options.value(key)) : nullptr;
    return v ? *v : -1;
  };
  // Files from before [env] actions had 5, the only count depaint.train accepted then (the key's default).
  const int agents = saved.options.has("agents") ? integer("agents") : policy.num_agents;
  const int actions = saved.options.has("actions") ? integer("actions") : env::kParticleActions;
  if (agents != policy.num_agents || actions < 1 || policy.layer_sizes.back() % actions != 0)
    throw std::invalid_argument(where + ": a team trained on a Python environment (" +
                                std::to_string(policy.num_agents) + " agents, " +
                                std::to_string(policy.layer_sizes.back()) +
                                " outputs), but its embedded config's [env] section has no valid agents and actions "
                                "for it");
  return overrides;
}

}  // namespace depaint::python
