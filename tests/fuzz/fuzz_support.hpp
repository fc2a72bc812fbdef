// Shared by the libFuzzer targets: the input as a file (for readers that take a
// path), and the rule every target checks: a reader may refuse its input only
// with its documented exception; anything else (a crash, a sanitizer report,
// another exception) is a bug.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

namespace depaint::fuzz {

inline std::string input_file(const std::uint8_t* data, std::size_t size) {
  static const std::string path = "/tmp/depaint-fuzz-" + std::to_string(::getpid()) + ".in";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) __builtin_trap();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) __builtin_trap();
  std::fclose(f);
  return path;
}

}  // namespace depaint::fuzz
