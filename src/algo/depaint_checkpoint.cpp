// DePAint's checkpoints: an agent's state to bytes and back (docs/formats.md,
// "checkpoints"). Kept apart from the algorithm: they only copy the fields
// AgentState::for_each_field lists, so the format did not change with the split.
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

#include "algo/depaint.hpp"
#include "algo/depaint_agent.hpp"
#include "util/bytes.hpp"

namespace depaint::algo {

namespace {
constexpr std::uint32_t kAgentStateVersion = 1;

struct FieldWriter {
  util::ByteWriter& w;
  void operator()(const VectorXf& v) const { w.array(v.data(), static_cast<std::size_t>(v.size())); }
  void operator()(double v) const { w.pod(v); }
  void operator()(const std::unique_ptr<nn::Adam<float>>& adam) const {
    (*this)(adam->first_moment());
    (*this)(adam->second_moment());
    w.pod<std::int64_t>(adam->steps_taken());
  }
  void operator()(const std::mt19937_64& g) const { w.rng(g); }
  void operator()(const std::unique_ptr<env::BatchedTask>& task) const { w.blob(task->save_state()); }
};

struct FieldReader {
  util::ByteReader& r;
  void operator()(VectorXf& v) const { r.array(v.data(), static_cast<std::size_t>(v.size())); }
  void operator()(double& v) const { v = r.pod<double>(); }
  void operator()(std::unique_ptr<nn::Adam<float>>& adam) const {
    (*this)(adam->first_moment());
    (*this)(adam->second_moment());
    adam->set_steps_taken(static_cast<long>(r.pod<std::int64_t>()));
  }
  void operator()(std::mt19937_64& g) const { r.rng(g); }
  void operator()(std::unique_ptr<env::BatchedTask>& task) const { task->load_state(r.blob()); }
};
}  // namespace

std::string Depaint::save_agent_state(int local_index) const {
  const Agent& a = *agents_.at(local_index);
  util::ByteWriter w;
  w.pod(kAgentStateVersion);
  w.pod<std::int32_t>(a.id);
  w.pod<std::int32_t>(num_agents_);
  w.pod<std::int64_t>(a.theta.size());
  w.pod<std::int32_t>(iteration_);
  w.pod<std::int64_t>(env_steps_);
  AgentState::for_each_field(static_cast<const AgentState&>(a), FieldWriter{w});
  if (options_.step_rule == StepRule::kAdam) {  // appended only when used: the default format is unchanged
    FieldWriter{w}(a.step_m), FieldWriter{w}(a.step_v);
    w.pod<std::int64_t>(a.step_count);
  }
  return w.take();
}

void Depaint::load_agent_state(int local_index, std::string_view bytes) {
  Agent& a = *agents_.at(local_index);
  util::ByteReader r(bytes, "checkpoint of agent " + std::to_string(a.id));
  if (r.pod<std::uint32_t>() != kAgentStateVersion)
    throw std::runtime_error("checkpoint of agent " + std::to_string(a.id) + ": unknown format version");
  const auto id = r.pod<std::int32_t>();
  const auto n = r.pod<std::int32_t>();
  const auto d = r.pod<std::int64_t>();
  if (id != a.id || n != num_agents_ || d != a.theta.size())
    throw std::runtime_error("checkpoint is of agent " + std::to_string(id) + " of " + std::to_string(n) + " with " +
                             std::to_string(d) + " parameters; expected agent " + std::to_string(a.id) + " of " +
                             std::to_string(num_agents_) + " with " + std::to_string(a.theta.size()));
  const int iteration = r.pod<std::int32_t>();
  const long long env_steps = r.pod<std::int64_t>();
  AgentState::for_each_field(static_cast<AgentState&>(a), FieldReader{r});
  if (options_.step_rule == StepRule::kAdam) {
    FieldReader{r}(a.step_m), FieldReader{r}(a.step_v);
    a.step_count = static_cast<long>(r.pod<std::int64_t>());
  }
  r.expect_end();
  if (local_index > 0 && (iteration != iteration_ || env_steps != env_steps_))
    throw std::runtime_error("checkpoints of the local agents are from different iterations");
  iteration_ = iteration;
  env_steps_ = env_steps;
}

}  // namespace depaint::algo
