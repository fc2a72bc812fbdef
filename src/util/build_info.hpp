// Which build wrote a file: the version, the git commit of the source tree
// ("unknown" when built outside a checkout; "-modified" when src/ had
// uncommitted changes) and the CMake build type. Shown by `depaint --version`
// and written into config.toml, summary.json and policy.bin.
#pragma once

#include <string>

namespace depaint::util {

struct BuildInfo {
  const char* version;
  const char* commit;
  const char* build_type;
};
const BuildInfo& build_info();  // defined in the generated build_info.cpp

// "depaint 0.1.0 (commit 0123456789ab, Release)"
inline std::string build_line() {
  const BuildInfo& b = build_info();
  return std::string("depaint ") + b.version + " (commit " + b.commit + ", " + b.build_type + ")";
}

}  // namespace depaint::util
