// libFuzzer target: the policy-file reader (io::read_policy_file) and, for an
// accepted file, the check that its embedded config builds its layer sizes.
#include <cstdint>

#include "fuzz_support.hpp"
#include "io/policy_file.hpp"
#include "run/trainer.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace depaint;
  const std::string path = fuzz::input_file(data, size);
  try {
    run::load_saved_team(path);
  } catch (const io::PolicyError&) {
  } catch (const io::ConfigError&) {
  }
  return 0;
}
