// depaint._core.train: the binding of run::train (src/run/trainer.hpp).
//
// Built only when the library trainer exists (CMake: if(TARGET depaint_run));
// until then depaint.train raises NotImplementedError (python/depaint/_train.py).
// The Python side resolves the config (file + overrides) and passes it here as
// TOML text, so the trainer receives exactly what `depaint train` would.
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>

#include "io/config.hpp"
#include "run/trainer.hpp"

namespace py = pybind11;
using namespace depaint;

namespace {

py::dict row_dict(const io::MetricsRow& row) {
  py::dict d(py::arg("iteration") = row.iteration, py::arg("env_steps") = row.env_steps,
             py::arg("objective_return") = row.objective_return, py::arg("utility_return") = row.utility_return,
             py::arg("constraint_violation") = row.constraint_violation,
             py::arg("peak_violation_rate") = row.peak_violation_rate, py::arg("consensus_error") = row.consensus_error,
             py::arg("lambda_mean") = row.lambda_mean, py::arg("wall_seconds") = row.wall_seconds);
  for (const auto& [k, v] : row.extra) d[py::str(k)] = v;  // task columns (predator_return, ...)
  return d;
}

const char* status_name(run::RunStatus s) {
  switch (s) {
    case run::RunStatus::kCompleted: return "completed";
    case run::RunStatus::kStopped: return "stopped";
    case run::RunStatus::kNonFinite: return "non_finite";
  }
  return "unknown";
}

}  // namespace

void bind_trainer(py::module_& m) {
  // config_toml: the resolved config (a fresh run); with resume, the run's own
  // config.toml plus `overrides` instead (run::resume_config, which also checks
  // config_path when given).
  m.def(
      "train",
      [](const std::string& config_toml, const std::string& out_dir, const py::object& callback, bool plot, bool force,
         bool resume, const std::vector<std::string>& overrides, const std::string& config_path) {
        const io::RunConfig config = resume ? run::resume_config(out_dir, config_path, overrides)
                                            : io::parse_config(config_toml, "(python)", {});
        run::TrainOptions options;
        options.out_dir = out_dir;
        options.plot = plot;
        options.force = force;
        options.resume = resume;
        // Ctrl-C (SIGINT) and SIGTERM stop the run between iterations exactly as
        // they stop `depaint train` (the trainer's handlers replace Python's for the
        // run and are undone after it); SIGHUP keeps Python's behaviour.
        options.catch_signals = true;
        options.catch_hangup = false;
        // After every iteration: a KeyboardInterrupt still pending from before the
        // trainer's handlers were installed stops the run as an interrupt does, then
        // the user's callback; an exception from the callback stops the run and is
        // raised again once the trainer has returned.
        py::object error;
        bool interrupted = false;
        const run::IterationCallback on_iteration = [&](const io::MetricsRow& row) {
          py::gil_scoped_acquire gil;
          try {
            if (PyErr_CheckSignals() != 0) throw py::error_already_set();
            if (callback.is_none()) return true;
            const py::object keep = callback(row_dict(row));
            return keep.is_none() || keep.cast<bool>();
          } catch (py::error_already_set& e) {
            if (e.matches(PyExc_KeyboardInterrupt))
              interrupted = true;
            else {
              error = e.value();
              if (e.trace()) PyException_SetTraceback(error.ptr(), e.trace().ptr());  // keep the callback's frames
            }
            return false;
          } catch (py::cast_error&) {
            error = py::reinterpret_steal<py::object>(
                PyObject_CallFunction(PyExc_TypeError, "s", "the callback must return None, True or False"));
            return false;
          }
        };
        run::TrainResult r;
        {
          py::gil_scoped_release release;
          r = run::train(config, options, on_iteration);
        }
        if (error) {
          PyErr_SetObject(reinterpret_cast<PyObject*>(Py_TYPE(error.ptr())), error.ptr());
          throw py::error_already_set();
        }
        if (interrupted) r.message = "interrupted";
        return py::dict(py::arg("status") = status_name(r.status), py::arg("iterations_done") = r.iterations_done,
                        py::arg("message") = r.message, py::arg("out_dir") = r.out_dir,
                        py::arg("config_path") = r.config_path, py::arg("metrics_path") = r.metrics_path,
                        py::arg("policy_path") = r.policy_path, py::arg("summary_path") = r.summary_path,
                        py::arg("plot_path") = r.plot_path, py::arg("plot_error") = r.plot_error,
                        py::arg("summary_json") = r.status == run::RunStatus::kCompleted ? r.summary.dump() : "");
      },
      py::arg("config_toml"), py::arg("out_dir"), py::arg("callback"), py::arg("plot") = true, py::arg("force") = false,
      py::arg("resume") = false, py::arg("overrides") = std::vector<std::string>{}, py::arg("config_path") = "");
}
