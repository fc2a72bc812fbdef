// The test-only Python module _depaint_toy_learner (built with the tests, never
// installed): register() adds the toy learner (random_search_learner.hpp) to the
// learner registry of depaint._core, through the registration hook that module
// exports (depaint._core._learner_registration, a capsule). This module has its
// own copy of the libraries, so registering into its own registry would not reach
// _core's; the toy's code itself only calls into its own copy, for built-in tasks.
#include <pybind11/pybind11.h>

#include <stdexcept>
#include <string>

#include "algo/learner.hpp"
#include "random_search_learner.hpp"

namespace py = pybind11;

PYBIND11_MODULE(_depaint_toy_learner, m) {
  m.def(
      "register",
      [] {
        const py::capsule hook = py::module_::import("depaint._core").attr("_learner_registration");
        if (hook.name() == nullptr || std::string(hook.name()) != "depaint._core._learner_registration")
          throw std::runtime_error("depaint._core._learner_registration is not the learner registration hook");
        const auto add = reinterpret_cast<void (*)(depaint::algo::LearnerSpec)>(hook.get_pointer());
        add(depaint::toy::random_search_spec());
      },
      "add learner random_search to depaint._core's registry (once per process)");
}
