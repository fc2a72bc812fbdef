// A Python environment's task (depaint.train(env=...)) is registered only in the
// process that trains on it. Its [env] section, written into config.toml and
// policy.bin, declares its layout (agents, state, actions, each agent's slice),
// so a process that never had it still builds the learner's own team policy:
// there a layout-only task of its name is registered, whose shape comes from
// those keys and which refuses to be stepped.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "env/registry.hpp"
#include "io/policy_file.hpp"

namespace depaint::python {

// The name register_python_task gives an environment's task, followed by a counter.
inline constexpr std::string_view kPythonTaskPrefix = "python_env_";

// The [env] keys of a Python environment's task, each fixed to the value `shape` has:
// agents, state_dim, actions and observation_layout ("offset:size,..." per agent; "" for none).
std::vector<env::TaskOption> layout_options(const env::TaskShape& shape);

// A saved team's config, ready for io::parse_config: when it names a Python environment's task
// that this process does not have, a layout-only task of that name is registered here (its shape
// from its [env] keys, every agent of type "agent"; stepping it is refused). Returns the overrides
// that fill the keys a file written before them lacks, from the policy's sizes, as such files were
// read then (5 actions unless [env] actions says otherwise). Agents or actions that do not fit the
// policy's networks are a std::invalid_argument naming the file.
std::vector<std::string> saved_python_task(const io::PolicyFile& policy, const std::string& where);

}  // namespace depaint::python
