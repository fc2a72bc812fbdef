// The saved policy ("policy.bin"): a text header line, a JSON line, then raw
// little-endian float32 parameters. Documented in docs/formats.md.
//
//   DEPAINT-POLICY 1\n
//   {"num_agents":n,"layer_sizes":[in,128,64,5],"params_per_member":P,
//    "params_per_agent":n*P,"dtype":"float32","config":"<resolved TOML>"}\n
//   n * n * P float32: agent 0's local copy theta_0 (members 0..n-1), then agent 1's, ...
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace depaint::io {

// The largest weight magnitude read_policy_file accepts: far above any trained
// network, low enough that a ReLU network's logits stay finite in float.
inline constexpr double kMaxPolicyWeight = 1e6;

// A missing, unreadable or malformed policy file (what() names the file and the
// problem): bad input, exit code 2 in the CLI.
struct PolicyError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

struct PolicyFile {
  int num_agents = 0;
  std::vector<int> layer_sizes;           // one member's policy network
  std::string config_toml;                // resolved config of the run that made it
  std::vector<std::vector<float>> theta;  // theta[i] = agent i's local copy, n * P floats
};

void write_policy_file(const std::string& path, const PolicyFile& policy);  // atomic
// Throws PolicyError naming the file and the problem: also for a NaN or inf
// weight (naming the agent whose copy holds it, and the member).
PolicyFile read_policy_file(const std::string& path);

}  // namespace depaint::io
