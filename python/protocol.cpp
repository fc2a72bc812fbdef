// depaint._core.step_copies: one step of every copy of a Streams (depaint.train(env=...)'s
// protocol, python/depaint/_custom_env.py), the loop over the B copies in C. Per running
// copy: the live agents' actions as a dict, the environment's step(), its result read
// when well formed (a tuple of five dicts; rewards, utilities and peak margins Python
// floats or ints; every live agent present), the state row from state() or from the
// observations, then the copy's episode end. The numbers go straight into the Streams'
// arrays. Whatever the fast reads do not take (another type, a missing key, a shape)
// goes to the Streams' Python checks, which read it or raise the ContractError that
// names the copy, the step, the agent and the key; so do non-finite numbers, found
// here and named there. Same calls into the environment, in the same order, as the
// Python loop this replaces.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "env/episodes.hpp"

namespace py = pybind11;

namespace {

bool number(PyObject* v, double& out) {
  if (v == nullptr || PyBool_Check(v)) return false;
  if (PyFloat_Check(v)) {
    out = PyFloat_AS_DOUBLE(v);
    return true;
  }
  if (PyLong_CheckExact(v)) {
    out = PyLong_AsDouble(v);
    if (out == -1.0 && PyErr_Occurred()) {
      PyErr_Clear();
      return false;
    }
    return true;
  }
  return false;
}

// A termination or truncation flag: absent reads false (as dict.get(agent, False)), else its truth.
bool flag(PyObject* dict, PyObject* key, bool& out) {
  PyObject* v = PyDict_GetItem(dict, key);  // borrowed
  if (v == nullptr || v == Py_False || v == Py_None) {
    out = false;
    return true;
  }
  if (v == Py_True) {
    out = true;
    return true;
  }
  const int t = PyObject_IsTrue(v);
  if (t < 0) {
    PyErr_Clear();
    return false;
  }
  out = t != 0;
  return true;
}

template <class T>
bool finite(const T* v, int count) {
  for (int k = 0; k < count; ++k)
    if (!std::isfinite(v[k])) return false;
  return true;
}

// `count` numbers of an exact numpy array of float32 or float64 (native order, any ndim)
// into `dst`, in C order, as numpy's assignment of a float array to a float32 row casts
// them. False (nothing written) for anything else, or an array that is not C-contiguous.
bool read_floats(PyObject* obj, float* dst, py::ssize_t count) {
  const auto& api = py::detail::npy_api::get();
  if (obj == nullptr || Py_TYPE(obj) != api.PyArray_Type_) return false;
  const auto a = py::reinterpret_borrow<py::array>(obj);
  if (a.size() != count || !(a.flags() & py::array::c_style)) return false;
  if (py::array_t<float>::check_(a)) {
    std::memcpy(dst, a.data(), sizeof(float) * static_cast<std::size_t>(count));
    return true;
  }
  if (py::array_t<double>::check_(a)) {
    const auto* src = static_cast<const double*>(a.data());
    for (py::ssize_t k = 0; k < count; ++k) dst[k] = static_cast<float>(src[k]);
    return true;
  }
  return false;
}

template <class T>
T* buffer(const py::object& obj, py::ssize_t rows, py::ssize_t cols, const char* what) {
  if (!py::array_t<T>::check_(obj)) throw std::logic_error(std::string("Streams.") + what + " has the wrong dtype");
  auto a = py::reinterpret_borrow<py::array_t<T>>(obj);
  const bool shape_ok =
      cols < 0 ? a.ndim() == 1 && a.shape(0) == rows : a.ndim() == 2 && a.shape(0) == rows && a.shape(1) == cols;
  if (!shape_ok || !(a.flags() & py::array::c_style) || !a.writeable())
    throw std::logic_error(std::string("Streams.") + what + " has the wrong shape");
  return a.mutable_data();
}

py::object checked(PyObject* result) {
  if (result == nullptr) throw py::error_already_set();
  return py::reinterpret_steal<py::object>(result);
}

// streams: a depaint._custom_env.Streams; actions: (B, n) int32, copy b's row its agents' actions.
void step_copies(const py::object& streams, const py::array_t<std::int32_t, py::array::c_style>& actions) {
  static PyObject* step_name = PyUnicode_InternFromString("step");
  static PyObject* state_name = PyUnicode_InternFromString("state");
  static PyObject* utility_key = PyUnicode_InternFromString("utility");
  static PyObject* margin_key = PyUnicode_InternFromString("peak_margin");

  const py::object spec = streams.attr("spec");
  const py::list envs = streams.attr("envs");
  const py::list agents = spec.attr("agents");
  const py::list live = streams.attr("live");
  const bool has_state = spec.attr("has_state").cast<bool>();
  auto& episodes = streams.attr("episodes").cast<depaint::env::EpisodeStepper&>();
  const auto B = static_cast<py::ssize_t>(PyList_GET_SIZE(envs.ptr()));
  const auto n = static_cast<py::ssize_t>(PyList_GET_SIZE(agents.ptr()));
  const int dim = spec.attr("state_dim").cast<int>();
  if (actions.ndim() != 2 || actions.shape(0) != B || actions.shape(1) != n || live.size() != static_cast<size_t>(B) ||
      episodes.num_envs() != B)
    throw std::logic_error("step_copies: the actions, the copies and the episodes disagree in size");
  float* state = buffer<float>(streams.attr("state"), B, dim, "state");
  double* reward = buffer<double>(streams.attr("reward"), B, n, "reward");
  double* utility = buffer<double>(streams.attr("utility"), B, n, "utility");
  double* margin = buffer<double>(streams.attr("margin"), B, n, "margin");
  std::uint8_t* agent_done = buffer<std::uint8_t>(streams.attr("agent_done"), B, n, "agent_done");
  std::uint8_t* episode_done = buffer<std::uint8_t>(streams.attr("episode_done"), B, -1, "episode_done");
  std::vector<int> offsets;  // agent i's observation: state numbers offsets[i] .. offsets[i + 1] - 1
  if (!has_state) offsets = streams.attr("offsets").cast<std::vector<int>>();
  const std::int32_t* a = actions.data();

  std::vector<int> before;  // the copy's agents live before the step
  std::vector<double> mm(static_cast<std::size_t>(n));
  py::list stepped;
  bool all_finite = true;
  const auto what = [&] { return "step() " + std::to_string(episodes.t() + 1); };
  for (py::ssize_t b = 0; b < B; ++b) {
    double *rr = reward + b * n, *uu = utility + b * n, *margin_row = margin + b * n;
    std::uint8_t* dd = agent_done + b * n;
    float* row = state + b * dim;
    episode_done[b] = 0;
    if (episodes.ended()[static_cast<std::size_t>(b)]) {  // not stepped: the trainer masks it until the horizon
      std::fill(rr, rr + n, 0.0);
      std::fill(uu, uu + n, 0.0);
      std::fill(dd, dd + n, 0);
      continue;
    }
    PyObject* env = PyList_GET_ITEM(envs.ptr(), b);
    const py::object live_b = py::reinterpret_borrow<py::object>(PyList_GET_ITEM(live.ptr(), b));
    if (!PyList_Check(live_b.ptr())) throw std::logic_error("Streams.live holds a list per copy");
    before.clear();
    for (const py::handle index : live_b) {
      const long i = PyLong_AsLong(index.ptr());
      if (i < 0 || i >= n) throw std::logic_error("Streams.live holds agent indices");
      before.push_back(static_cast<int>(i));
    }
    py::dict act;
    for (const int i : before)
      if (PyDict_SetItem(act.ptr(), PyList_GET_ITEM(agents.ptr(), i), checked(PyLong_FromLong(a[b * n + i])).ptr()) < 0)
        throw py::error_already_set();
    const py::object result = checked(PyObject_CallMethodOneArg(env, step_name, act.ptr()));

    // The result, read when well formed (into rr, uu, dd, mm and the still-live list).
    std::copy(margin_row, margin_row + n, mm.begin());
    py::list still;
    py::object observations;
    bool terminated = false, read = false;
    PyObject* r = result.ptr();
    if (PyTuple_CheckExact(r) && PyTuple_GET_SIZE(r) == 5) {
      read = true;
      for (int k = 0; k < 5; ++k) read = read && PyDict_Check(PyTuple_GET_ITEM(r, k));
      if (read) {
        observations = py::reinterpret_borrow<py::object>(PyTuple_GET_ITEM(r, 0));
        PyObject *rewards = PyTuple_GET_ITEM(r, 1), *terminations = PyTuple_GET_ITEM(r, 2),
                 *truncations = PyTuple_GET_ITEM(r, 3), *infos = PyTuple_GET_ITEM(r, 4);
        std::fill(rr, rr + n, 0.0);
        std::fill(uu, uu + n, 0.0);
        std::fill(dd, dd + n, 1);
        for (std::size_t j = 0; j < before.size() && read; ++j) {
          const int i = before[j];
          PyObject* name = PyList_GET_ITEM(agents.ptr(), i);
          PyObject* info = PyDict_GetItem(infos, name);
          bool te = false, tr = false;
          read = number(PyDict_GetItem(rewards, name), rr[i]) && info != nullptr && PyDict_Check(info) &&
                 number(PyDict_GetItem(info, utility_key), uu[i]) && number(PyDict_GetItem(info, margin_key), mm[i]) &&
                 flag(terminations, name, te) && flag(truncations, name, tr);
          if (te) terminated = true;
          if (!te && !tr) {
            dd[i] = 0;
            still.append(PyList_GET_ITEM(live_b.ptr(), static_cast<py::ssize_t>(j)));
          }
        }
      }
    }
    if (!read) {  // the checks, naming what is wrong (or reading what the C reads above do not)
      std::copy(margin_row, margin_row + n, mm.begin());
      py::list margins(n);
      for (py::ssize_t i = 0; i < n; ++i)
        PyList_SET_ITEM(margins.ptr(), i, checked(PyFloat_FromDouble(margin_row[i])).release().ptr());
      const py::tuple got = streams.attr("_read_step")(b, result, live_b, margins);
      if (got.size() != 6) throw std::logic_error("Streams._read_step returns six parts");
      observations = got[0];
      const auto r_list = got[1].cast<std::vector<double>>();
      const auto u_list = got[2].cast<std::vector<double>>();
      const auto d_list = got[3].cast<std::vector<int>>();
      const auto m_list = margins.cast<std::vector<double>>();
      const auto count = static_cast<std::size_t>(n);
      if (r_list.size() != count || u_list.size() != count || d_list.size() != count || m_list.size() != count)
        throw std::logic_error("Streams._read_step returned rows of the wrong size");
      std::copy(r_list.begin(), r_list.end(), rr);
      std::copy(u_list.begin(), u_list.end(), uu);
      for (std::size_t i = 0; i < count; ++i) dd[i] = static_cast<std::uint8_t>(d_list[i]);
      std::copy(m_list.begin(), m_list.end(), mm.begin());
      still = got[4];
      terminated = got[5].cast<bool>();
    }
    std::copy(mm.begin(), mm.end(), margin_row);

    // The copy's state row: from state(), or from the observations of the agents live before the step.
    if (has_state) {
      const py::object s = checked(PyObject_CallMethodNoArgs(env, state_name));
      if (!read_floats(s.ptr(), row, dim)) streams.attr("_state_row")(b, observations, live_b, what(), s);
    } else {
      for (const int i : before) {
        PyObject* o = PyDict_Check(observations.ptr())
                          ? PyDict_GetItem(observations.ptr(), PyList_GET_ITEM(agents.ptr(), i))  // borrowed
                          : nullptr;
        if (!read_floats(o, row + offsets[i], offsets[i + 1] - offsets[i])) {
          streams.attr("_state_row")(b, observations, live_b, what());
          break;
        }
      }
    }
    if (PyList_SetItem(live.ptr(), b, still.release().ptr()) < 0) throw py::error_already_set();
    stepped.append(b);
    all_finite = all_finite && finite(row, dim) && finite(rr, static_cast<int>(n)) && finite(uu, static_cast<int>(n)) &&
                 finite(margin_row, static_cast<int>(n));
    const bool none_live = PyList_GET_SIZE(PyList_GET_ITEM(live.ptr(), b)) == 0;
    episode_done[b] = episodes.ends_episode(none_live, terminated) ? 1 : 0;
  }
  if (!all_finite) {
    streams.attr("_raise_non_finite")(stepped);  // raises the ContractError naming the first one
    throw std::logic_error("step_copies: a non-finite number the checks did not name");
  }
  episodes.advance({episode_done, static_cast<std::size_t>(B)});
}

}  // namespace

void bind_protocol(py::module_& m) {
  m.def("step_copies", &step_copies, py::arg("streams"), py::arg("actions"),
        "One step of every copy of a depaint.train(env=...) Streams, its arrays updated in place.");
}
