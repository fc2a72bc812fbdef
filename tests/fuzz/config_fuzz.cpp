// libFuzzer target: the TOML config reader (io::parse_config), then writing the
// accepted config back and reading it again (it must give the same text).
#include <cstdint>
#include <string>

#include "io/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace depaint;
  const std::string text(reinterpret_cast<const char*>(data), size);
  io::RunConfig config;
  try {
    config = io::parse_config(text, "fuzz.toml", {});
  } catch (const io::ConfigError&) {
    return 0;
  }
  const std::string again = io::to_toml(config);
  if (io::to_toml(io::parse_config(again, "again.toml", {})) != again) __builtin_trap();
  return 0;
}
