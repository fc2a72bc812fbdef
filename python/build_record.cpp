// depaint._core.build_info(): the build record of this module (depaint.__version__ and
// depaint.build_info()): the version, git commit and build type every output of the
// C++ core records (util::build_info), plus how this module was compiled.
#include <pybind11/pybind11.h>

#include "util/build_info.hpp"

namespace py = pybind11;

void bind_build_record(py::module_& m) {
  const auto& b = depaint::util::build_info();
  m.attr("__version__") = b.version;
  m.def(
      "build_info",
      [] {
        const auto& info = depaint::util::build_info();
        return py::dict(py::arg("version") = info.version, py::arg("commit") = info.commit,
                        py::arg("build_type") = info.build_type, py::arg("native") = bool(DEPAINT_RECORD_NATIVE),
                        py::arg("mpi") = bool(DEPAINT_RECORD_MPI), py::arg("wheel") = bool(DEPAINT_RECORD_WHEEL),
                        py::arg("compiler") = DEPAINT_RECORD_COMPILER,
                        py::arg("build_line") = depaint::util::build_line());
      },
      "The build record: version, git commit, build type, -march=native or portable, MPI, compiler.");
}
