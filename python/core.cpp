// depaint._core: the pybind11 module under the Python package (docs/python.md).
//
// Everything the package takes from the C++ core passes through this one file,
// and it uses only the public task interface (env::make_task, BatchedTask,
// StepOutput), io::parse_config / load_config, io::read_policy_file, the MLP and
// CMIX's greedy rule, and the viz recorder/renderer. Every entry point checks
// its inputs before calling into C++ and C++ exceptions become Python ones
// (ConfigError: ValueError; std::invalid_argument: ValueError; the rest:
// RuntimeError), so bad input never takes the interpreter down.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "algo/depaint.hpp"
#include "algo/team_policy.hpp"
#include "env/episodes.hpp"
#include "env/task.hpp"
#include "io/config.hpp"
#include "io/footprint.hpp"
#include "io/policy_file.hpp"
#include "saved_task.hpp"
#include "viz/render.hpp"
#include "viz/rollout.hpp"

void bind_build_record(pybind11::module_& m);  // build_record.cpp
void bind_protocol(pybind11::module_& m);      // protocol.cpp
#ifdef DEPAINT_HAVE_TRAINER
void bind_trainer(pybind11::module_& m);      // train_binding.cpp
void bind_python_task(pybind11::module_& m);  // py_task.cpp
#endif

namespace py = pybind11;
using namespace depaint;

namespace {

io::RunConfig resolve_config(const std::string& path, const std::vector<std::string>& overrides) {
  return path.empty() ? io::parse_config("", "(defaults)", overrides) : io::load_config(path, overrides);
}

template <class T>
py::array_t<T> new_array(std::vector<py::ssize_t> shape) {
  return py::array_t<T>(shape);
}

// The task's declared local observations: per agent (offset, size) of the state ([] when it declares none).
py::list slices(const env::TaskShape& shape) {
  py::list out;
  for (const auto& o : shape.local_observation) out.append(py::make_tuple(o.offset, o.size));
  return out;
}

// B copies of a configured task with the episode bookkeeping the task leaves to
// its caller (env::EpisodeStepper, as in training: the horizon H, which copies
// have ended, their rewards, utilities, margins and costs reading 0), and
// optionally a recording of copy 0 for render().
class Batch {
 public:
  Batch(io::RunConfig config, int num_envs, bool record)
      : config_(std::move(config)), num_envs_(num_envs), record_(record) {
    if (num_envs < 1) throw std::invalid_argument("num_envs must be at least 1, got " + std::to_string(num_envs));
    make(config_.problem.seed);
    n_ = task_->num_agents();
    dim_ = task_->state_dim();
    shape_ = env::task_shape(config_.task);
    episodes_.resize(num_envs_, config_.problem.horizon);
    states_.resize(dim_, num_envs_);
    out_.resize(num_envs_, n_);
    for (const auto& f : shape_.step_figures) figure_infos_.push_back(f.name);
    if (env::figure_index(shape_.step_figures, "capture_count") < 0) figure_infos_.push_back("capture_count");
  }

  // Start new episodes in every copy. With a seed: copy b starts from the
  // generator seeded by (seed, stream 0, b), so a seed fixes the episode.
  py::array_t<float> reset(std::optional<std::uint64_t> seed) {
    if (seed) {
      make(*seed);
    } else if (!fresh_) {
      task_->reset();
    }
    fresh_ = false;
    started_ = true;
    episodes_.start();
    if (record_) {
      rollout_.episodes.assign(1, {});
      rollout_.episodes[0].initial = viz::world_state(*task_, 0);
    }
    return observations();
  }

  // One step of every copy: `actions` is an integer array (B, n). Returns
  // (observations, rewards, terminations, truncations, infos).
  py::tuple step(const py::array& actions_in) {
    check_steppable();
    const char kind = actions_in.dtype().kind();
    if (kind != 'i' && kind != 'u')
      throw py::type_error("actions must be integers, got an array of dtype " +
                           std::string(py::str(actions_in.dtype())));
    if (actions_in.ndim() != 2 || actions_in.shape(0) != num_envs_ || actions_in.shape(1) != n_)
      throw py::value_error("actions must have shape (" + std::to_string(num_envs_) + ", " + std::to_string(n_) +
                            ") (copies, agents), got " + shape_text(actions_in));
    const auto actions = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(actions_in);
    const std::int64_t* a = actions.data();
    actions_.resize(static_cast<std::size_t>(num_envs_) * n_);
    for (std::size_t k = 0; k < actions_.size(); ++k) {
      if (a[k] < 0 || a[k] >= shape_.num_actions)
        throw py::value_error("action " + std::to_string(a[k]) + " of agent " + std::to_string(k % n_) + " in copy " +
                              std::to_string(k / n_) + " is out of range: expected 0.." +
                              std::to_string(shape_.num_actions - 1));
      actions_[k] = static_cast<int>(a[k]);
    }
    step_actions(true);

    auto reward = new_array<double>({num_envs_, n_});
    auto utility = new_array<double>({num_envs_, n_});
    auto margin = new_array<double>({num_envs_, n_});
    auto cost = new_array<double>({num_envs_, n_});
    auto terminated = new_array<bool>({num_envs_, n_});
    auto truncated = new_array<bool>({num_envs_, n_});
    auto at_goal = new_array<bool>({num_envs_, n_});
    auto alive = new_array<bool>({num_envs_});
    std::vector<py::array_t<double>> figure_values;  // as figure_infos_, (B,) each
    for (std::size_t f = 0; f < figure_infos_.size(); ++f) figure_values.push_back(new_array<double>({num_envs_}));
    double* r = reward.mutable_data();
    double* u = utility.mutable_data();
    double* pm = margin.mutable_data();
    double* c = cost.mutable_data();
    bool* term = terminated.mutable_data();
    bool* trunc = truncated.mutable_data();
    bool* goal = at_goal.mutable_data();
    bool* live = alive.mutable_data();
    const std::size_t nb = static_cast<std::size_t>(num_envs_) * n_;
    episodes_.mask(out_.reward, n_, {r, nb});
    episodes_.mask(out_.utility, n_, {u, nb});
    episodes_.mask(out_.peak_margin, n_, {pm, nb});
    for (int b = 0; b < num_envs_; ++b) {
      const bool running = episodes_.alive()[b];
      const bool done = episodes_.terminated()[b];
      const bool cut = episodes_.truncated()[b];
      live[b] = running;
      for (std::size_t f = 0; f < figure_infos_.size(); ++f) figure_values[f].mutable_data()[b] = figure_info(b, f);
      for (int i = 0; i < n_; ++i) {
        const std::size_t k = static_cast<std::size_t>(b) * n_ + i;
        c[k] = running && out_.peak_margin[k] < peak_threshold_[i] ? 1.0 : 0.0;
        term[k] = done;
        trunc[k] = cut;
        goal[k] = running && out_.agent_done[k];
      }
    }
    py::dict infos;
    infos["utility"] = utility;
    infos["peak_margin"] = margin;
    infos["cost"] = cost;
    infos["at_goal"] = at_goal;
    infos["alive"] = alive;
    for (std::size_t f = 0; f < figure_infos_.size(); ++f) infos[figure_infos_[f].c_str()] = figure_values[f];
    return py::make_tuple(observations(), reward, terminated, truncated, infos);
  }

  // Global state of every copy: (B, state_dim).
  py::array_t<float> state() const {
    require_started("state()");
    auto s = new_array<float>({num_envs_, dim_});
    copy_states(s.mutable_data());
    return s;
  }

  // The parts of step() that ParallelEnv.step's one-call path (step_dicts) shares: the checks
  // that a step may be taken, then one step of every copy on actions() (each already checked in
  // range): the episodes advance and copy 0 is recorded. `release_gil`: let other threads run
  // meanwhile (worth it for many copies; for one copy the release costs more than the step).
  void check_steppable() const {
    if (!started_) throw std::runtime_error("step() before reset(): call reset() first");
    if (episodes_.over())
      throw std::runtime_error("every episode is over (step " + std::to_string(episodes_.t()) + " of horizon " +
                               std::to_string(episodes_.horizon()) + "); call reset() to start new ones");
  }
  std::vector<int>& actions() { return actions_; }  // B x n, copy-major
  void step_actions(bool release_gil) {
    if (release_gil) {
      py::gil_scoped_release release;
      episodes_.step(*task_, actions_.data(), out_);
    } else {
      episodes_.step(*task_, actions_.data(), out_);
    }
    if (record_ && episodes_.alive()[0]) record_step(episodes_.terminated()[0], episodes_.truncated()[0]);
  }
  // Of the step last taken: the task's outputs (unmasked) and the episodes (which copies count).
  const env::StepOutput& output() const { return out_; }
  const env::EpisodeStepper& episodes() const { return episodes_; }
  // Every copy's current global state into dst (B x state_dim, copy-major).
  void copy_states(float* dst) const {
    task_->observe(states_);
    std::memcpy(dst, states_.data(), sizeof(float) * states_.size());
  }

  // Copy 0's current state drawn by the Cairo renderer: (size, size, 3) uint8.
  py::array_t<std::uint8_t> render(int size) const {
    if (!record_) throw std::runtime_error("render() needs render_mode=\"rgb_array\"");
    require_started("render()");
    if (size < 16 || size > 4096) throw py::value_error("render size must be in 16..4096, got " + std::to_string(size));
    const auto rgb = viz::render_frame_rgb(rollout_, 0, static_cast<int>(rollout_.episodes[0].steps.size()), size);
    auto img = new_array<std::uint8_t>({size, size, 3});
    std::memcpy(img.mutable_data(), rgb.data(), rgb.size());
    return img;
  }

  int num_envs() const { return num_envs_; }
  int num_agents() const { return n_; }
  int num_actions() const { return shape_.num_actions; }
  py::list local_observation() const { return slices(shape_); }
  int state_dim() const { return dim_; }
  int horizon() const { return episodes_.horizon(); }
  int t() const { return episodes_.t(); }
  std::string task_name() const { return task_->name(); }
  std::vector<std::string> agent_types() const {
    std::vector<std::string> v;
    for (int i = 0; i < n_; ++i) v.push_back(task_->agent_type(i));
    return v;
  }
  std::vector<bool> has_average() const {
    std::vector<bool> v;
    for (int i = 0; i < n_; ++i) v.push_back(task_->constraint(i).has_average);
    return v;
  }
  std::vector<double> average_thresholds() const {  // c_i (0 without an average constraint)
    std::vector<double> v;
    for (int i = 0; i < n_; ++i) {
      const auto& ci = task_->constraint(i);
      v.push_back(ci.has_average ? ci.average_threshold : 0.0);
    }
    return v;
  }
  const std::vector<double>& peak_thresholds() const { return peak_threshold_; }
  std::string config_toml() const { return io::to_toml(config_); }
  const std::vector<std::string>& figure_infos() const { return figure_infos_; }
  // Info figure_infos()[f] of copy b for the step last taken: the task's step figure, masked as the
  // other infos are, or 0 for the padded capture_count.
  double figure_info(int b, std::size_t f) const {
    const std::size_t nf = task_->step_figures().size();
    return f < nf ? episodes_.masked(b, out_.figures[static_cast<std::size_t>(b) * nf + f]) : 0.0;
  }

 private:
  void make(std::uint64_t seed) {
    task_ = env::make_task(config_.task, num_envs_, seed, 0);
    seed_ = seed;
    fresh_ = true;  // constructed tasks are already reset
    peak_threshold_.clear();
    for (int i = 0; i < task_->num_agents(); ++i) peak_threshold_.push_back(task_->constraint(i).peak_threshold);
    if (record_) rollout_.header = viz::rollout_header(config_, *task_, 1, seed, "python");
  }
  void require_started(const char* what) const {
    if (!started_) throw std::runtime_error(std::string(what) + " before reset(): call reset() first");
  }
  static std::string shape_text(const py::array& a) {
    std::string s = "(";
    for (py::ssize_t d = 0; d < a.ndim(); ++d) s += (d ? ", " : "") + std::to_string(a.shape(d));
    return s + (a.ndim() == 1 ? ",)" : ")");
  }
  // (B, n, state_dim): every agent observes its copy's global state. One copy
  // of the states, shown n times through a zero stride on the agent axis
  // (read-only, as numpy's broadcast_to), so a step copies B x state_dim floats.
  py::array_t<float> observations() const {
    auto base = new_array<float>({num_envs_, dim_});
    copy_states(base.mutable_data());
    const auto f = static_cast<py::ssize_t>(sizeof(float));
    py::array_t<float> obs(
        {static_cast<py::ssize_t>(num_envs_), static_cast<py::ssize_t>(n_), static_cast<py::ssize_t>(dim_)},
        {dim_ * f, py::ssize_t{0}, f}, base.data(), base);
    py::detail::array_proxy(obs.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
    return obs;
  }
  void record_step(bool done, bool cut) {
    viz::RolloutStep s;
    for (int i = 0; i < n_; ++i) {
      s.action.push_back(actions_[i]);
      s.prob.emplace_back(static_cast<std::size_t>(shape_.num_actions), 0.0);
      s.reward.push_back(out_.reward[i]);
      s.utility.push_back(out_.utility[i]);
      s.peak_margin.push_back(out_.peak_margin[i]);
      s.agent_done.push_back(out_.agent_done[i]);
    }
    s.episode_done = done;
    s.truncated = cut;
    if (const int f = env::figure_index(task_->step_figures(), "capture_count"); f >= 0)
      s.capture_count = out_.figures[static_cast<std::size_t>(f)];
    s.state = viz::world_state(*task_, 0);
    rollout_.episodes[0].steps.push_back(std::move(s));
  }

  io::RunConfig config_;
  int num_envs_;
  bool record_;
  std::unique_ptr<env::BatchedTask> task_;
  std::uint64_t seed_ = 0;
  int n_ = 0, dim_ = 0;
  env::TaskShape shape_;  // the task's layout: actions, each agent's own slice of the state
  // Names of the infos holding one step figure per copy: the task's step figures, then
  // "capture_count" (zeros), an info of every task (docs/python.md), when it has none of that name.
  std::vector<std::string> figure_infos_;
  bool fresh_ = true, started_ = false;
  mutable Eigen::MatrixXf states_;
  env::EpisodeStepper episodes_;
  std::vector<int> actions_;
  std::vector<double> peak_threshold_;
  env::StepOutput out_;
  viz::Rollout rollout_;
};

// A saved team acting as `depaint eval` has it act: its learner's algo::TeamPolicy
// (member j from block j of copy j), on global states.
class SavedTeamPolicy {
 public:
  // actions: "" (the saved config's rule), "sample" or "mode" (learners that sample only).
  SavedTeamPolicy(const std::string& path, const std::string& actions)
      : policy_(io::read_policy_file(path)),
        config_(io::parse_config(policy_.config_toml, path + " (embedded config)",
                                 python::saved_python_task(policy_, path))) {
    const algo::LearnerSpec& spec = config_.learner_spec();
    if (!actions.empty()) {
      if (spec.action_key.empty())
        throw py::value_error(path + ": a " + spec.label + " team acts greedily; actions=\"" + actions +
                              "\" is for teams that sample");
      if (actions != "sample" && actions != "mode")
        throw py::value_error("actions must be \"sample\" or \"mode\", got \"" + actions + "\"");
      spec.option(spec.action_key)->set(config_.learner, actions);
    }
    shape_ = env::task_shape(config_.task);
  }
  std::string algorithm() const { return config_.algorithm; }
  std::string rule() const {
    switch (config_.learner_spec().action_rule(config_.learner_settings())) {
      case algo::ActionRule::kSample: return "sample";
      case algo::ActionRule::kMostProbable: return "mode";
      case algo::ActionRule::kGreedy: return "greedy";
    }
    return "";
  }
  int num_agents() const { return shape_.num_agents; }
  int state_dim() const { return shape_.state_dim; }
  int num_actions() const { return shape_.num_actions; }
  py::list local_observation() const { return slices(shape_); }

  // states (B, state_dim) float32 -> (actions (B, n) int64, probabilities (B, n, A) float64).
  // `seed` restarts the draws (None continues them).
  py::tuple act(const py::array_t<float, py::array::c_style | py::array::forcecast>& states,
                std::optional<std::uint64_t> seed) {
    if (states.ndim() != 2 || states.shape(1) != shape_.state_dim)
      throw py::value_error("states must have shape (B, " + std::to_string(shape_.state_dim) + ")");
    const Eigen::Index copies = states.shape(0);
    if (copies < 1) throw py::value_error("states must hold at least one copy");
    if (seed) rng_.seed(*seed);
    if (!team_ || copies != copies_) {  // workspaces sized for B copies
      team_ = algo::make_team_policy(config_.learner_settings(), policy_.theta, rng_);
      copies_ = copies;
    }
    // (B, S) row-major is (S x B) column-major: one copy per column, as the team takes them.
    const Eigen::Map<const Eigen::MatrixXf> x(states.data(), shape_.state_dim, copies);
    const int n = shape_.num_agents;
    actions_.assign(static_cast<std::size_t>(copies) * n, 0);
    team_->choose(x, actions_);
    auto actions = new_array<std::int64_t>({copies, n});
    const int A = shape_.num_actions;
    auto probs = new_array<double>({copies, n, A});
    for (Eigen::Index b = 0; b < copies; ++b)
      for (int i = 0; i < n; ++i) {
        const std::size_t k = static_cast<std::size_t>(b) * n + i;
        actions.mutable_data()[k] = actions_[k];
        team_->probabilities(i, static_cast<int>(b), std::span<double>(probs.mutable_data() + k * A, A));
      }
    return py::make_tuple(actions, probs);
  }

 private:
  io::PolicyFile policy_;
  io::RunConfig config_;
  env::TaskShape shape_;
  std::mt19937_64 rng_{0};
  std::unique_ptr<algo::TeamPolicy> team_;
  Eigen::Index copies_ = 0;
  std::vector<int> actions_;
};

py::dict read_policy(const std::string& path) {
  const io::PolicyFile p = io::read_policy_file(path);
  py::dict d;
  d["num_agents"] = p.num_agents;
  d["layer_sizes"] = p.layer_sizes;
  d["config_toml"] = p.config_toml;
  py::list thetas;
  for (const auto& t : p.theta) {
    auto a = new_array<float>({static_cast<py::ssize_t>(t.size())});
    std::memcpy(a.mutable_data(), t.data(), sizeof(float) * t.size());
    thetas.append(a);
  }
  d["theta"] = thetas;
  // What the embedded config says about the team: learner, task shape, agent types (a Python
  // environment's task that this process does not have: from its saved layout, saved_task.hpp).
  const io::RunConfig config =
      io::parse_config(p.config_toml, path + " (embedded config)", python::saved_python_task(p, path));
  const env::TaskShape shape = env::task_shape(config.task);
  d["algorithm"] = config.algorithm;
  d["state_dim"] = shape.state_dim;
  d["num_actions"] = shape.num_actions;
  d["local_observation"] = slices(shape);
  d["agent_types"] = shape.agent_types;
  return d;
}

// The config of a task that is only simulated (parallel_env, batched_env): training's
// memory estimate does not apply (io::SimulationOnly), the copies' own size does.
io::RunConfig simulation_config(const std::string& path, const std::vector<std::string>& overrides) {
  const io::SimulationOnly simulating;
  return resolve_config(path, overrides);
}

// B copies hold about a state, an action and ten per-agent numbers each (task state,
// step outputs, the arrays handed to Python): refuse what the machine cannot hold.
void check_simulation_size(const io::RunConfig& config, int num_envs) {
  const env::TaskShape shape = env::task_shape(config.task);
  const double per_copy = 8.0 * (4.0 * shape.state_dim + 16.0 * shape.num_agents + 8.0);
  const double bytes = per_copy * std::max(num_envs, 1);
  const double limit = io::memory_limit_bytes() / 2;
  if (bytes > limit)
    throw py::value_error(
        "num_envs=" + std::to_string(num_envs) + ": " + std::to_string(num_envs) + " copies need about " +
        std::to_string(static_cast<long long>(bytes / (1 << 20))) + " MB, more than half of the machine's memory (" +
        std::to_string(static_cast<long long>(io::memory_limit_bytes() / (1 << 20))) + " MB); lower num_envs");
}

// ParallelEnv.step's common case in one call: `actions` holds exactly the live agents,
// each a Python or numpy integer in 0..num_actions-1. Steps the copy through Batch::step_actions
// (the bookkeeping Batch::step uses) and builds PettingZoo's five dicts straight from the step's
// outputs, without Batch::step's arrays; the observation is the global state, one read-only
// array shared by every agent. Returns None for anything else, so that the Python side's
// checks raise their errors.
// `infos`: per agent, its infos dict with every key already there (copied, then the numbers set:
// no dict grows).
py::object step_dicts(Batch& batch, const py::dict& actions, const py::list& live, const py::dict& index,
                      const py::list& infos_template) {
  static const py::handle numpy_integer = py::object(py::module_::import("numpy").attr("integer")).release();
  const int n = batch.num_agents();
  if (batch.num_envs() != 1 || static_cast<std::size_t>(PyDict_Size(actions.ptr())) != live.size()) return py::none();
  py::array_t<std::int64_t> row({py::ssize_t{1}, static_cast<py::ssize_t>(n)});
  std::int64_t* a = row.mutable_data();
  std::fill(a, a + n, batch.num_actions() - 1);
  std::vector<int> live_index;
  live_index.reserve(live.size());
  for (const py::handle name : live) {
    PyObject* value = PyDict_GetItem(actions.ptr(), name.ptr());  // borrowed
    PyObject* i = PyDict_GetItem(index.ptr(), name.ptr());
    if (value == nullptr || i == nullptr || PyBool_Check(value)) return py::none();
    if (!PyLong_CheckExact(value) && !PyObject_IsInstance(value, numpy_integer.ptr())) return py::none();
    const Py_ssize_t v = PyNumber_AsSsize_t(value, nullptr);
    if (v == -1 && PyErr_Occurred()) {
      PyErr_Clear();
      return py::none();
    }
    if (v < 0 || v >= batch.num_actions()) return py::none();
    const int k = static_cast<int>(PyLong_AsLong(i));
    a[k] = v;
    live_index.push_back(k);
  }
  batch.check_steppable();
  std::vector<int>& step_actions = batch.actions();
  step_actions.assign(a, a + n);
  batch.step_actions(false);
  // What Batch::step's arrays would hold for copy 0, read from the step's outputs directly.
  const env::StepOutput& out = batch.output();
  const env::EpisodeStepper& episodes = batch.episodes();
  const bool running = episodes.alive()[0], te = episodes.terminated()[0], tr = episodes.truncated()[0];
  const std::vector<double>& peak_threshold = batch.peak_thresholds();
  // Copy 0's step figures, shared by its agents (a padded capture_count is 0).
  const std::vector<std::string>& figure_names = batch.figure_infos();
  std::vector<std::pair<py::str, py::float_>> figures;
  for (std::size_t f = 0; f < figure_names.size(); ++f)
    figures.emplace_back(figure_names[f], py::float_(batch.figure_info(0, f)));
  // Shape and strides spelled out: pybind11 2.10 (Debian's) gave `array_t<float>({n})` a zero stride.
  py::array_t<float> state(std::vector<py::ssize_t>{static_cast<py::ssize_t>(batch.state_dim())},
                           std::vector<py::ssize_t>{static_cast<py::ssize_t>(sizeof(float))});
  batch.copy_states(state.mutable_data());
  py::detail::array_proxy(state.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  // The infos' keys, made once (interned, their hashes cached): a step sets five per agent.
  static PyObject* const utility_key = PyUnicode_InternFromString("utility");
  static PyObject* const margin_key = PyUnicode_InternFromString("peak_margin");
  static PyObject* const cost_key = PyUnicode_InternFromString("cost");
  static PyObject* const at_goal_key = PyUnicode_InternFromString("at_goal");
  const auto set = [](const py::dict& d, PyObject* key, const py::object& value) {
    if (PyDict_SetItem(d.ptr(), key, value.ptr()) < 0) throw py::error_already_set();
  };
  py::dict observations, rewards, terminations, truncations, infos;
  py::list still;
  for (std::size_t j = 0; j < live_index.size(); ++j) {
    const int k = live_index[j];
    const py::handle name = live[j];
    observations[name] = state;
    rewards[name] = py::float_(episodes.masked(0, out.reward[k]));
    terminations[name] = py::bool_(te);
    truncations[name] = py::bool_(tr);
    PyObject* copy = PyDict_Copy(infos_template[static_cast<std::size_t>(k)].ptr());
    if (copy == nullptr) throw py::error_already_set();
    const auto d = py::reinterpret_steal<py::dict>(copy);
    set(d, utility_key, py::float_(episodes.masked(0, out.utility[k])));
    set(d, margin_key, py::float_(episodes.masked(0, out.peak_margin[k])));
    set(d, cost_key, py::float_(running && out.peak_margin[k] < peak_threshold[k] ? 1.0 : 0.0));
    set(d, at_goal_key, py::bool_(running && out.agent_done[k]));
    for (const auto& [key, value] : figures) set(d, key.ptr(), value);
    infos[name] = d;
    if (!te && !tr) still.append(name);
  }
  return py::make_tuple(observations, rewards, terminations, truncations, infos, row, still);
}

void bind_simulation_config(py::module_& m) {
  m.def(
      "resolve_simulation_config",
      [](const std::string& path, const std::vector<std::string>& overrides) {
        return io::to_toml(simulation_config(path, overrides));
      },
      py::arg("path"), py::arg("overrides"),
      "As resolve_config, without training's memory estimate (the config of an environment that is only simulated).");
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "DePAint's C++ core (tasks, config, policy files, renderer); use the package depaint, not this module";
  bind_build_record(m);
  bind_protocol(m);
  py::register_exception<io::ConfigError>(m, "ConfigError", PyExc_ValueError);
  py::register_exception<viz::RolloutError>(m, "RolloutError", PyExc_ValueError);

  m.def(
      "resolve_config",
      [](const std::string& path, const std::vector<std::string>& overrides) {
        return io::to_toml(resolve_config(path, overrides));
      },
      py::arg("path"), py::arg("overrides"),
      "The resolved config (TOML text, every key) of a file (\"\": defaults) and key=value overrides.");
  m.def("config_reference", [] {
    py::list rows;
    for (const auto& k : io::config_reference())
      rows.append(py::dict(py::arg("key") = k.key, py::arg("alias") = k.alias, py::arg("type") = k.type,
                           py::arg("default") = k.default_value, py::arg("meaning") = k.meaning));
    return rows;
  });
  bind_simulation_config(m);
  // The built-in tasks declare the same layout for a state of a given size (learners
  // first, their own rows in order): cooperative navigation's with that state, as it declares it.
  m.def(
      "builtin_observation_layout",
      [](int state_dim) {
        for (int n = 2; n <= state_dim; ++n) {
          const env::TaskShape shape = env::task_shape(env::TaskConfig{"cooperative_navigation", {}}.set("agents", n));
          if (shape.state_dim == state_dim) return slices(shape);
          if (shape.state_dim > state_dim) break;
        }
        throw py::value_error("no built-in task has a " + std::to_string(state_dim) +
                              "-number state; pass the environment's observation_layout");
      },
      py::arg("state_dim"));
  m.def("policy_layer_sizes", &algo::policy_layer_sizes, py::arg("state_dim"),
        py::arg("num_actions") = env::kParticleActions);
  m.def("read_policy", &read_policy, py::arg("path"));
  m.def(
      "learner_facts",
      [](const std::string& algorithm) {
        const algo::LearnerSpec& l = algo::find_learner(algorithm);  // std::invalid_argument: ValueError
        return py::dict(py::arg("label") = l.label, py::arg("needs_communicator") = l.needs_communicator,
                        py::arg("runs_under_mpi") = l.runs_under_mpi, py::arg("checkpoints") = l.checkpoints,
                        py::arg("local_observations") = l.local_observations,
                        py::arg("acts_greedily") = l.action_key.empty());
      },
      py::arg("algorithm"), "the declared facts of a registered learner (algo::LearnerSpec)");
  py::class_<SavedTeamPolicy>(m, "TeamPolicy",
                              "a saved team acting as depaint eval has it act (its learner's team policy)")
      .def(py::init<const std::string&, const std::string&>(), py::arg("path"), py::arg("actions") = "")
      .def("act", &SavedTeamPolicy::act, py::arg("states"), py::arg("seed") = py::none(),
           "states (B, state_dim) -> (actions (B, n), probabilities (B, n, num_actions))")
      .def_property_readonly("algorithm", &SavedTeamPolicy::algorithm)
      .def_property_readonly("rule", &SavedTeamPolicy::rule)
      .def_property_readonly("num_agents", &SavedTeamPolicy::num_agents)
      .def_property_readonly("state_dim", &SavedTeamPolicy::state_dim)
      .def_property_readonly("num_actions", &SavedTeamPolicy::num_actions)
      .def_property_readonly("local_observation", &SavedTeamPolicy::local_observation);
  // The registration hook for learners compiled outside this module, which have their own
  // copy of the libraries (the test-only module of tests/python_toy_learner.cpp): this
  // module's algo::register_learner, as a void (*)(algo::LearnerSpec) in a capsule.
  m.attr("_learner_registration") =
      py::capsule(reinterpret_cast<void*>(&algo::register_learner), "depaint._core._learner_registration");
  m.attr("NUM_ACTIONS") = env::kParticleActions;  // the built-in (particle-world) tasks'; a task's own: its shape

  // The episode bookkeeping of env/episodes.hpp, for the Python environment protocol
  // (depaint/_custom_env.py): which copies still run, and when an episode ends.
  py::class_<env::EpisodeStepper>(m, "EpisodeStepper")
      .def(py::init<int, int>(), py::arg("num_envs"), py::arg("horizon"))
      .def("start", &env::EpisodeStepper::start)
      .def(
          "advance",
          [](env::EpisodeStepper& e, const py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>& done) {
            if (done.ndim() != 1 || done.shape(0) != e.num_envs())
              throw py::value_error("episode ends must have shape (" + std::to_string(e.num_envs()) + ",)");
            e.advance({done.data(), static_cast<std::size_t>(e.num_envs())});
          },
          py::arg("episode_done"))
      .def(
          "running",
          [](const env::EpisodeStepper& e) {
            auto a = new_array<bool>({e.num_envs()});
            for (int b = 0; b < e.num_envs(); ++b) a.mutable_data()[b] = !e.ended()[b];
            return a;
          },
          "Per copy: its episode has not ended.")
      .def("ends_episode", &env::EpisodeStepper::ends_episode, py::arg("all_agents_done"), py::arg("any_terminated"))
      .def_property_readonly("t", &env::EpisodeStepper::t)
      .def_property_readonly("horizon", &env::EpisodeStepper::horizon)
      .def_property_readonly("over", &env::EpisodeStepper::over);

  py::class_<Batch>(m, "Batch")
      .def(py::init([](const std::string& path, const std::vector<std::string>& overrides, int num_envs, bool record) {
             io::RunConfig config = simulation_config(path, overrides);
             check_simulation_size(config, num_envs);
             return std::make_unique<Batch>(std::move(config), num_envs, record);
           }),
           py::arg("config_path"), py::arg("overrides"), py::arg("num_envs"), py::arg("record") = false)
      .def("reset", &Batch::reset, py::arg("seed") = py::none())
      .def("step", &Batch::step, py::arg("actions"))
      .def("step_dicts", &step_dicts, py::arg("actions"), py::arg("live"), py::arg("index"), py::arg("infos"))
      .def("state", &Batch::state)
      .def("render", &Batch::render, py::arg("size"))
      .def_property_readonly("num_envs", &Batch::num_envs)
      .def_property_readonly("num_agents", &Batch::num_agents)
      .def_property_readonly("num_actions", &Batch::num_actions)
      .def_property_readonly("local_observation", &Batch::local_observation)
      .def_property_readonly("state_dim", &Batch::state_dim)
      .def_property_readonly("horizon", &Batch::horizon)
      .def_property_readonly("t", &Batch::t)
      .def_property_readonly("task", &Batch::task_name)
      .def_property_readonly("agent_types", &Batch::agent_types)
      .def_property_readonly("has_average", &Batch::has_average)
      .def_property_readonly("average_thresholds", &Batch::average_thresholds)
      .def_property_readonly("peak_thresholds", &Batch::peak_thresholds)
      .def_property_readonly("config_toml", &Batch::config_toml)
      .def_property_readonly("figure_infos", &Batch::figure_infos);

#ifdef DEPAINT_HAVE_TRAINER
  bind_trainer(m);
  bind_python_task(m);
  m.attr("HAVE_TRAINER") = true;
#else
  m.attr("HAVE_TRAINER") = false;
#endif
}
