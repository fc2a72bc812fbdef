// libFuzzer target: the edge-list and mixing-matrix readers (graph/), for a team
// of 1..8 agents chosen by the first byte.
#include <cstdint>
#include <stdexcept>

#include "fuzz_support.hpp"
#include "graph/mixing.hpp"
#include "graph/topology.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace depaint;
  if (size < 1) return 0;
  const int n = 1 + data[0] % 8;
  const std::string path = fuzz::input_file(data + 1, size - 1);
  try {
    graph::make_topology("file:" + path, n);
  } catch (const std::invalid_argument&) {
  } catch (const std::runtime_error&) {  // unreadable file (cannot happen here, but documented)
  }
  try {
    graph::make_topology("matrix:" + path, n);
  } catch (const std::invalid_argument&) {
  } catch (const std::runtime_error&) {
  }
  return 0;
}
