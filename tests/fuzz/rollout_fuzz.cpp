// libFuzzer target: the rollout reader (viz::parse_jsonl).
#include <cstdint>
#include <string>

#include "viz/rollout.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace depaint;
  try {
    viz::parse_jsonl(std::string(reinterpret_cast<const char*>(data), size), "fuzz.jsonl");
  } catch (const viz::RolloutError&) {
  }
  return 0;
}
