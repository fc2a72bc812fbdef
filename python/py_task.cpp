// A Python environment (PettingZoo's parallel API) as an env::BatchedTask, so
// that depaint.train(env=factory) runs the library trainer on it unchanged.
//
// The protocol itself (building the B copies, seeding, stepping, checking the
// contract, the episode bookkeeping) is depaint/_custom_env.py's Streams, whose
// loop over the copies is C (protocol.cpp). This file only carries its arrays across: every call takes the GIL
// (gil_scoped_acquire; the trainer runs with the GIL released, so agents'
// worker threads take turns), and a Python exception is kept in the task's
// Context (the first one) and turned into a C++ exception that stops the run;
// the binding raises the kept Python exception again once run::train returns.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "env/registry.hpp"
#include "saved_task.hpp"
#include "util/random.hpp"

namespace py = pybind11;
using namespace depaint;

namespace {

// What every task built from one registration shares. Its Python objects are
// dropped by release() (the end of depaint.train), because the registry lives
// until the process exits, after the interpreter.
struct Context {
  std::string name;
  py::object make_streams;  // (num_envs, seed, stream) -> depaint._custom_env.Streams
  env::TaskShape shape;
  std::vector<env::AgentConstraint> constraints;
  py::object error;  // the first Python exception a task raised
};

class PythonTask final : public env::BatchedTask {
 public:
  PythonTask(std::shared_ptr<Context> ctx, int num_envs, std::uint64_t seed, std::uint64_t stream)
      : ctx_(std::move(ctx)), num_envs_(num_envs) {
    py::gil_scoped_acquire gil;
    if (!ctx_->make_streams) throw std::logic_error(ctx_->name + ": the Python environment was released");
    guarded([&] {
      streams_ = ctx_->make_streams(num_envs, seed, stream);
      read_states(streams_.attr("states")());
    });
  }
  ~PythonTask() override {
    py::gil_scoped_acquire gil;
    streams_ = py::object();
  }

  std::string name() const override { return ctx_->name; }
  int num_agents() const override { return ctx_->shape.num_agents; }
  int num_envs() const override { return num_envs_; }
  int state_dim() const override { return ctx_->shape.state_dim; }
  const env::AgentConstraint& constraint(int agent) const override { return ctx_->constraints.at(agent); }
  std::string agent_type(int agent) const override { return ctx_->shape.agent_types.at(agent); }

  void reset() override {
    py::gil_scoped_acquire gil;
    guarded([&] { read_states(streams_.attr("reset")()); });
  }

  void observe(Eigen::Ref<Eigen::MatrixXf> states) const override {
    const int d = state_dim();
    for (int b = 0; b < num_envs_; ++b)
      std::memcpy(states.col(b).data(), states_.data() + static_cast<std::size_t>(b) * d, sizeof(float) * d);
  }

  void step(const int* actions, env::StepOutput& out) override {
    const int n = num_agents();
    const std::size_t nb = static_cast<std::size_t>(num_envs_) * n;
    py::gil_scoped_acquire gil;
    guarded([&] {
      py::array_t<std::int32_t> a({num_envs_, n});
      std::memcpy(a.mutable_data(), actions, sizeof(int) * nb);
      const py::tuple r = streams_.attr("step")(a);
      read_states(r[0]);
      copy_into<double>(r[1], out.reward, nb, "rewards");
      copy_into<double>(r[2], out.utility, nb, "utilities");
      copy_into<double>(r[3], out.peak_margin, nb, "peak margins");
      copy_into<std::uint8_t>(r[4], out.agent_done, nb, "agent_done");
      copy_into<std::uint8_t>(r[5], out.episode_done, static_cast<std::size_t>(num_envs_), "episode_done");
    });
  }

 private:
  // Runs f with the GIL held; a Python exception is kept (the first) and
  // becomes a std::runtime_error for the trainer.
  template <class F>
  void guarded(F&& f) const {
    try {
      f();
    } catch (py::error_already_set& e) {
      if (!ctx_->error) {
        ctx_->error = e.value();
        if (e.trace()) PyException_SetTraceback(ctx_->error.ptr(), e.trace().ptr());  // keep the environment's frames
      }
      throw std::runtime_error(ctx_->name + ": the Python environment raised " + e.what());
    }
  }

  void read_states(const py::handle& obj) {
    const auto s = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(obj);
    const int d = state_dim();
    if (!s || s.ndim() != 2 || s.shape(0) != num_envs_ || s.shape(1) != d)
      throw std::logic_error(ctx_->name + ": Streams returned states of the wrong shape");
    states_.assign(s.data(), s.data() + static_cast<std::size_t>(num_envs_) * d);
  }

  template <class T>
  static void copy_into(const py::handle& obj, std::vector<T>& out, std::size_t count, const char* what) {
    const auto a = py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(obj);
    if (!a || static_cast<std::size_t>(a.size()) != count || out.size() != count)
      throw std::logic_error(std::string("Streams returned ") + what + " of the wrong size");
    std::memcpy(out.data(), a.data(), sizeof(T) * count);
  }

  std::shared_ptr<Context> ctx_;
  int num_envs_;
  py::object streams_;
  std::vector<float> states_;  // B x D row-major: copy b's state
};

// splitmix64 backwards (each of its steps is a bijection of 64-bit words).
std::uint64_t unshift_xor(std::uint64_t y, int k) {
  std::uint64_t x = y;
  for (int i = 0; i < 64 / k + 1; ++i) x = y ^ (x >> k);
  return x;
}
std::uint64_t odd_inverse(std::uint64_t c) {
  std::uint64_t inv = c;  // Newton's iteration doubles the correct low bits each time
  for (int i = 0; i < 6; ++i) inv *= 2 - c * inv;
  return inv;
}
std::uint64_t splitmix64_inverse(std::uint64_t x) {
  x = unshift_xor(x, 31) * odd_inverse(0x94d049bb133111ebULL);
  x = unshift_xor(x, 27) * odd_inverse(0xbf58476d1ce4e5b9ULL);
  return unshift_xor(x, 30) - 0x9e3779b97f4a7c15ULL;
}

// The Python side's handle on one registration.
class Registration {
 public:
  explicit Registration(std::shared_ptr<Context> ctx) : ctx_(std::move(ctx)) {}
  const std::string& name() const { return ctx_->name; }
  // The first exception a task raised (None if none), cleared.
  py::object take_error() {
    py::object e = ctx_->error ? ctx_->error : py::none();
    ctx_->error = py::object();
    return e;
  }
  void release() {
    ctx_->make_streams = py::object();
    ctx_->error = py::object();
  }

 private:
  std::shared_ptr<Context> ctx_;
};

}  // namespace

void bind_python_task(py::module_& m) {
  py::class_<Registration>(m, "PythonTaskRegistration")
      .def_property_readonly("name", &Registration::name)
      .def("take_error", &Registration::take_error)
      .def("release", &Registration::release);

  // The reset seed X of copy `copy` of agent-environment stream `stream`: the
  // built-in tasks seed that copy's generator with mix_seed(seed, stream, copy),
  // and a built-in parallel_env's reset(seed=X) seeds its generator with
  // mix_seed(X, 0, 0), so X is the word for which the two agree (splitmix64 is
  // a bijection). For any other environment it is just a well-mixed 64-bit seed.
  m.def(
      "stream_seed",
      [](std::uint64_t seed, std::uint64_t stream, std::uint64_t copy) {
        std::uint64_t x = util::mix_seed(seed, stream, copy);
        for (int i = 0; i < 3; ++i) x = splitmix64_inverse(x);
        return x;
      },
      py::arg("seed"), py::arg("stream"), py::arg("copy"));
  m.def(
      "mix_seed", [](std::uint64_t a, std::uint64_t b, std::uint64_t c) { return util::mix_seed(a, b, c); },
      py::arg("a"), py::arg("b") = 0, py::arg("c") = 0);

  m.def(
      "register_python_task",
      [](py::object make_streams, const std::vector<std::string>& agent_types, int state_dim,
         const std::vector<bool>& has_average, const std::vector<double>& average_threshold,
         const std::vector<double>& peak_threshold, int num_actions,
         const std::vector<std::pair<int, int>>& local_observation) {
        static std::atomic<int> counter{0};
        auto ctx = std::make_shared<Context>();
        ctx->name = std::string(python::kPythonTaskPrefix) + std::to_string(++counter);
        ctx->make_streams = std::move(make_streams);
        ctx->shape.num_agents = static_cast<int>(agent_types.size());
        ctx->shape.state_dim = state_dim;
        ctx->shape.agent_types = agent_types;
        // The environment's layout: its actions and each agent's own slice of state() (offset, size).
        ctx->shape.num_actions = num_actions;
        if (num_actions < 1)
          throw py::value_error("the environment needs at least one action, got " + std::to_string(num_actions));
        if (!local_observation.empty() && local_observation.size() != agent_types.size())
          throw py::value_error(std::to_string(local_observation.size()) + " local observations for " +
                                std::to_string(agent_types.size()) + " agents");
        for (std::size_t i = 0; i < local_observation.size(); ++i) {
          const auto [offset, size] = local_observation[i];
          if (size < 1 || offset < 0 || offset + size > state_dim)
            throw py::value_error("agent " + std::to_string(i) + " (" + agent_types[i] + ")'s observation (" +
                                  std::to_string(size) + " numbers at offset " + std::to_string(offset) +
                                  ") does not fit the " + std::to_string(state_dim) + "-number state");
          ctx->shape.local_observation.push_back({offset, size});
        }
        for (std::size_t i = 0; i < agent_types.size(); ++i)
          ctx->constraints.push_back({has_average.at(i), average_threshold.at(i), peak_threshold.at(i)});
        env::TaskSpec spec;
        spec.name = ctx->name;
        // Its layout, written into config.toml and policy.bin's embedded config ([env]), so that a
        // process that does not have this task still builds the team's policy (saved_task.hpp).
        spec.options = python::layout_options(ctx->shape);
        const env::TaskShape shape = ctx->shape;
        spec.shape = [shape](const env::TaskOptions&) { return shape; };
        spec.make = [ctx](const env::TaskConfig&, int num_envs, std::uint64_t seed, std::uint64_t stream) {
          return std::unique_ptr<env::BatchedTask>(std::make_unique<PythonTask>(ctx, num_envs, seed, stream));
        };
        env::register_task(std::move(spec));
        return Registration(ctx);
      },
      py::arg("make_streams"), py::arg("agent_types"), py::arg("state_dim"), py::arg("has_average"),
      py::arg("average_threshold"), py::arg("peak_threshold"), py::arg("num_actions"),
      py::arg("local_observation") = std::vector<std::pair<int, int>>{});
}
