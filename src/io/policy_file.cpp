#include "io/policy_file.hpp"

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "io/atomic_file.hpp"
#include "util/build_info.hpp"

namespace depaint::io {

namespace {

constexpr std::string_view kMagic = "DEPAINT-POLICY 1";
constexpr std::string_view kMagicPrefix = "DEPAINT-POLICY ";

// sum over layers of in*out + out (weights and biases), with overflow detection.
bool params_per_member(const std::vector<long long>& sizes, unsigned long long& out) {
  out = 0;
  for (std::size_t l = 0; l + 1 < sizes.size(); ++l) {
    unsigned long long layer = 0;
    const auto in = static_cast<unsigned long long>(sizes[l]), o = static_cast<unsigned long long>(sizes[l + 1]);
    if (__builtin_mul_overflow(in, o, &layer) || __builtin_add_overflow(layer, o, &layer) ||
        __builtin_add_overflow(out, layer, &out))
      return false;
  }
  return true;
}

// The payload is little-endian on every host, so files move between machines.
std::uint32_t to_le(std::uint32_t v) {
  if constexpr (std::endian::native == std::endian::big) return __builtin_bswap32(v);
  return v;
}

}  // namespace

void write_policy_file(const std::string& path, const PolicyFile& policy) {
  auto bad = [&](const std::string& what) { return std::runtime_error("cannot write policy " + path + ": " + what); };
  const int n = policy.num_agents;
  if (n < 1) throw bad("num_agents must be >= 1");
  if (policy.layer_sizes.size() < 2) throw bad("layer_sizes needs at least an input and an output size");
  std::vector<long long> sizes;
  for (int s : policy.layer_sizes) {
    if (s < 1) throw bad("layer sizes must be >= 1");
    sizes.push_back(s);
  }
  unsigned long long p = 0;
  if (!params_per_member(sizes, p)) throw bad("layer sizes overflow");
  unsigned long long per_agent = 0;
  if (__builtin_mul_overflow(static_cast<unsigned long long>(n), p, &per_agent)) throw bad("team size overflows");
  if (policy.theta.size() != static_cast<std::size_t>(n))
    throw bad("theta has " + std::to_string(policy.theta.size()) +
              " local copies, expected num_agents = " + std::to_string(n));
  for (int i = 0; i < n; ++i)
    if (policy.theta[i].size() != per_agent)
      throw bad("theta[" + std::to_string(i) + "] has " + std::to_string(policy.theta[i].size()) +
                " parameters, expected num_agents * params_per_member = " + std::to_string(per_agent));

  // ordered_json keeps the documented key order in the file.
  nlohmann::ordered_json header;
  header["num_agents"] = n;
  header["layer_sizes"] = policy.layer_sizes;
  header["params_per_member"] = p;
  header["params_per_agent"] = per_agent;
  header["dtype"] = "float32";
  header["config"] = policy.config_toml;
  const util::BuildInfo& build = util::build_info();  // which build wrote it (readers ignore it)
  header["depaint"] = {{"version", build.version}, {"commit", build.commit}, {"build_type", build.build_type}};

  std::string out;
  out.reserve(kMagic.size() + 1 + policy.config_toml.size() + 256 + n * per_agent * 4);
  out += kMagic;
  out += '\n';
  out += header.dump();  // dump() escapes newlines, so the header stays one line
  out += '\n';
  for (const auto& theta : policy.theta)
    for (float f : theta) {
      const std::uint32_t bits = to_le(std::bit_cast<std::uint32_t>(f));
      char bytes[4];
      std::memcpy(bytes, &bits, 4);
      out.append(bytes, 4);
    }
  write_file_atomic(path, out);
}

PolicyFile read_policy_file(const std::string& path) {
  std::string data;
  try {
    data = read_file(path);
  } catch (const FileError& e) {
    throw PolicyError(std::string("policy file: ") + e.what());
  }
  auto bad = [&](const std::string& what) { return PolicyError("policy file " + path + ": " + what); };

  const std::size_t magic_end = data.find('\n');
  const std::string_view magic = std::string_view(data).substr(0, magic_end == std::string::npos ? 0 : magic_end);
  if (magic != kMagic) {
    if (magic.substr(0, kMagicPrefix.size()) == kMagicPrefix)
      throw bad("unsupported format version \"" + std::string(magic) + "\" (this build reads \"" + std::string(kMagic) +
                "\")");
    throw bad("bad magic line (not a DePAint policy file; expected \"" + std::string(kMagic) + "\")");
  }
  const std::size_t json_end = data.find('\n', magic_end + 1);
  if (json_end == std::string::npos) throw bad("truncated header (no end of the JSON line)");

  nlohmann::json header;
  try {
    header = nlohmann::json::parse(data.begin() + static_cast<std::ptrdiff_t>(magic_end + 1),
                                   data.begin() + static_cast<std::ptrdiff_t>(json_end));
  } catch (const nlohmann::json::exception& e) {
    throw bad(std::string("bad JSON header: ") + e.what());
  }
  if (!header.is_object()) throw bad("bad JSON header: not an object");
  auto field = [&](const char* name) -> const nlohmann::json& {
    auto it = header.find(name);
    if (it == header.end()) throw bad(std::string("JSON header lacks \"") + name + "\"");
    return *it;
  };
  auto positive_int = [&](const nlohmann::json& v, const std::string& name) {
    if (!v.is_number_integer() || v.get<long long>() < 1)
      throw bad("JSON header: \"" + name + "\" must be a positive integer, got " + v.dump().substr(0, 40));
    return v.get<long long>();
  };

  PolicyFile policy;
  const long long n = positive_int(field("num_agents"), "num_agents");
  if (n > 1'000'000) throw bad("JSON header: num_agents = " + std::to_string(n) + " is implausible");
  policy.num_agents = static_cast<int>(n);
  const auto& layers = field("layer_sizes");
  if (!layers.is_array() || layers.size() < 2) throw bad("JSON header: \"layer_sizes\" must be an array of >= 2 sizes");
  std::vector<long long> sizes;
  for (const auto& s : layers) {
    const long long v = positive_int(s, "layer_sizes");
    if (v > 100'000'000) throw bad("JSON header: layer size " + std::to_string(v) + " is implausible");
    sizes.push_back(v);
    policy.layer_sizes.push_back(static_cast<int>(v));
  }
  unsigned long long p = 0;
  if (!params_per_member(sizes, p)) throw bad("JSON header: layer sizes overflow");
  const auto stored_p = positive_int(field("params_per_member"), "params_per_member");
  if (static_cast<unsigned long long>(stored_p) != p)
    throw bad("JSON header: params_per_member = " + std::to_string(stored_p) + " but layer_sizes give " +
              std::to_string(p));
  unsigned long long per_agent = 0;
  if (__builtin_mul_overflow(static_cast<unsigned long long>(n), p, &per_agent))
    throw bad("JSON header: num_agents * params_per_member overflows");
  const auto stored_per_agent = positive_int(field("params_per_agent"), "params_per_agent");
  if (static_cast<unsigned long long>(stored_per_agent) != per_agent)
    throw bad("JSON header: params_per_agent = " + std::to_string(stored_per_agent) +
              " but num_agents * params_per_member = " + std::to_string(per_agent));
  const auto& dtype = field("dtype");
  if (dtype != "float32") throw bad("JSON header: unsupported dtype " + dtype.dump() + " (expected \"float32\")");
  const auto& config = field("config");
  if (!config.is_string()) throw bad("JSON header: \"config\" must be a string");
  policy.config_toml = config.get<std::string>();

  unsigned long long expected = 0;
  if (__builtin_mul_overflow(per_agent, static_cast<unsigned long long>(n) * 4ULL, &expected))
    throw bad("JSON header: payload size overflows");
  const std::size_t payload_start = json_end + 1;
  const unsigned long long actual = data.size() - payload_start;
  if (actual < expected)
    throw bad("truncated payload: expected " + std::to_string(expected) + " bytes of float32, got " +
              std::to_string(actual));
  if (actual > expected)
    throw bad(std::to_string(actual - expected) + " trailing bytes after the " + std::to_string(expected) +
              "-byte payload");

  const char* src = data.data() + payload_start;
  policy.theta.assign(static_cast<std::size_t>(n), std::vector<float>(per_agent));
  for (std::size_t i = 0; i < policy.theta.size(); ++i)
    for (std::size_t k = 0; k < per_agent; ++k) {
      std::uint32_t bits;
      std::memcpy(&bits, src, 4);
      src += 4;
      const float f = std::bit_cast<float>(to_le(bits));
      if (!std::isfinite(f))
        throw bad("agent " + std::to_string(i) + "'s copy holds a non-finite weight (" +
                  (std::isnan(f) ? "nan" : "inf") + ") at parameter " + std::to_string(k) + " (member " +
                  std::to_string(k / p) + "'s network); the file is damaged or the run diverged");
      // Finite but absurd: 3e38 gave NaN probabilities that eval reported as figures.
      if (std::fabs(f) > kMaxPolicyWeight)
        throw bad("agent " + std::to_string(i) + "'s copy holds a weight of " + std::to_string(f) + " at parameter " +
                  std::to_string(k) + " (member " + std::to_string(k / p) + "'s network), beyond the +-" +
                  std::to_string(static_cast<long long>(kMaxPolicyWeight)) +
                  " a policy can hold with finite action probabilities; the file is damaged or the run diverged");
      policy.theta[i][k] = f;
    }
  return policy;
}

}  // namespace depaint::io
