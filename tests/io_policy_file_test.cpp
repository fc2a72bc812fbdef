#include "algo/depaint_options.hpp"
#include "io/policy_file.hpp"

#include <gtest/gtest.h>

#include <unistd.h>
#include "support/test_support.hpp"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>

#include "io/atomic_file.hpp"
#include "io/config.hpp"

namespace {

namespace fs = std::filesystem;
using namespace depaint::io;
using depaint::testing::error_of;
using depaint::testing::TempDir;

// 2 agents, a 4 -> 3 -> 5 member network: P = 4*3+3 + 3*5+5 = 35, n*P = 70 per agent.
PolicyFile sample() {
  PolicyFile p;
  p.num_agents = 2;
  p.layer_sizes = {4, 3, 5};
  p.config_toml = to_toml(RunConfig{});
  p.theta.assign(2, std::vector<float>(70));
  for (int i = 0; i < 2; ++i)
    for (int k = 0; k < 70; ++k) p.theta[i][k] = std::sin(0.37f * k + i) * (k % 3 == 0 ? 1e-20f : 3.0f);
  p.theta[1][5] = -0.0f;
  p.theta[1][6] = std::numeric_limits<float>::denorm_min();
  return p;
}

constexpr std::size_t kPayload = 2 * 70 * 4;

TEST(PolicyFile, RoundTripIsBitExact) {
  TempDir dir;
  const PolicyFile p = sample();
  write_policy_file(dir / "policy.bin", p);
  const PolicyFile q = read_policy_file(dir / "policy.bin");
  EXPECT_EQ(q.num_agents, 2);
  EXPECT_EQ(q.layer_sizes, p.layer_sizes);
  EXPECT_EQ(q.config_toml, p.config_toml);
  ASSERT_EQ(q.theta.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    ASSERT_EQ(q.theta[i].size(), 70u);
    EXPECT_EQ(std::memcmp(q.theta[i].data(), p.theta[i].data(), 70 * sizeof(float)), 0);
  }
  // The embedded configuration parses back.
  EXPECT_EQ(parse_config(q.config_toml, "policy", {}).options<depaint::algo::DepaintOptions>().beta, 0.2);
}

TEST(PolicyFile, LayoutIsTheDocumentedOne) {
  TempDir dir;
  const PolicyFile p = sample();
  write_policy_file(dir / "policy.bin", p);
  const std::string bytes = read_file(dir / "policy.bin");
  const auto first = bytes.find('\n');
  EXPECT_EQ(bytes.substr(0, first), "DEPAINT-POLICY 1");
  const auto second = bytes.find('\n', first + 1);
  const std::string json = bytes.substr(first + 1, second - first - 1);
  EXPECT_EQ(json.rfind("{\"num_agents\":2,\"layer_sizes\":[4,3,5],\"params_per_member\":35,\"params_per_agent\":70,"
                       "\"dtype\":\"float32\",\"config\":\"",
                       0),
            0u)
      << json;
  ASSERT_EQ(bytes.size() - second - 1, kPayload);
  // First float of agent 0, little-endian.
  const float f0 = p.theta[0][0];
  unsigned char le[4];
  std::uint32_t bits;
  std::memcpy(&bits, &f0, 4);
  for (int b = 0; b < 4; ++b) le[b] = static_cast<unsigned char>(bits >> (8 * b));
  EXPECT_EQ(std::memcmp(bytes.data() + second + 1, le, 4), 0);
  // Agent 1's copy starts right after agent 0's n * P floats.
  float f1;
  std::memcpy(&f1, bytes.data() + second + 1 + 70 * 4, 4);
  EXPECT_EQ(f1, p.theta[1][0]);
}

TEST(PolicyFile, WriteChecksSizes) {
  TempDir dir;
  PolicyFile p = sample();
  p.theta.pop_back();
  EXPECT_CONTAINS(error_of([&] { write_policy_file(dir / "x.bin", p); }), "expected num_agents = 2");
  p = sample();
  p.theta[1].push_back(1.0f);
  EXPECT_CONTAINS(error_of([&] { write_policy_file(dir / "x.bin", p); }), "theta[1] has 71 parameters");
  p = sample();
  p.layer_sizes = {4};
  EXPECT_CONTAINS(error_of([&] { write_policy_file(dir / "x.bin", p); }), "layer_sizes");
  EXPECT_FALSE(fs::exists(dir / "x.bin"));
}

class Corruption : public ::testing::Test {
 protected:
  void SetUp() override {
    write_policy_file(dir_ / "good.bin", sample());
    good_ = read_file(dir_ / "good.bin");
    header_end_ = good_.find('\n', good_.find('\n') + 1) + 1;
  }
  // Write `bytes` as bad.bin and return the read error.
  std::string read_error(const std::string& bytes) {
    write_file_atomic(dir_ / "bad.bin", bytes);
    const std::string e = error_of<PolicyError>([&] { read_policy_file(dir_ / "bad.bin"); });
    EXPECT_CONTAINS(e, dir_ / "bad.bin");
    return e;
  }
  std::string with_json(const std::string& json) {
    return "DEPAINT-POLICY 1\n" + json + "\n" + good_.substr(header_end_);
  }
  TempDir dir_;
  std::string good_;
  std::size_t header_end_ = 0;
};

TEST_F(Corruption, MissingFile) {
  EXPECT_CONTAINS(error_of<PolicyError>([&] { read_policy_file(dir_ / "absent.bin"); }), dir_ / "absent.bin");
}

TEST_F(Corruption, BadMagic) {
  EXPECT_CONTAINS(read_error("PNG\n" + good_.substr(good_.find('\n') + 1)), "bad magic");
  EXPECT_CONTAINS(read_error(""), "bad magic");
  EXPECT_CONTAINS(read_error("DEPAINT-POLICY 2\n" + good_.substr(good_.find('\n') + 1)), "unsupported format version");
}

TEST_F(Corruption, BadJson) {
  EXPECT_CONTAINS(read_error(with_json("{\"num_agents\":2,")), "bad JSON header");
  EXPECT_CONTAINS(read_error(with_json("[1,2]")), "not an object");
  EXPECT_CONTAINS(read_error("DEPAINT-POLICY 1\n{\"num_agents\":2"), "truncated header");
}

TEST_F(Corruption, InconsistentHeader) {
  const std::string cfg = ",\"dtype\":\"float32\",\"config\":\"\"}";
  EXPECT_CONTAINS(
      read_error(with_json(
          "{\"num_agents\":2,\"layer_sizes\":[4,3,5],\"params_per_member\":36,\"params_per_agent\":72" + cfg)),
      "params_per_member = 36 but layer_sizes give 35");
  EXPECT_CONTAINS(
      read_error(with_json(
          "{\"num_agents\":2,\"layer_sizes\":[4,3,5],\"params_per_member\":35,\"params_per_agent\":35" + cfg)),
      "params_per_agent = 35");
  EXPECT_CONTAINS(read_error(with_json("{\"num_agents\":2,\"layer_sizes\":[4,3,5],\"params_per_member\":35,"
                                       "\"params_per_agent\":70,\"dtype\":\"float64\",\"config\":\"\"}")),
                  "unsupported dtype");
  EXPECT_CONTAINS(read_error(with_json("{\"num_agents\":0,\"layer_sizes\":[4,3,5],\"params_per_member\":35,"
                                       "\"params_per_agent\":70,\"dtype\":\"float32\",\"config\":\"\"}")),
                  "num_agents");
  EXPECT_CONTAINS(read_error(with_json("{\"num_agents\":2,\"params_per_member\":35}")), "lacks \"layer_sizes\"");
}

TEST_F(Corruption, TruncatedPayload) {
  EXPECT_CONTAINS(read_error(good_.substr(0, good_.size() - 3)),
                  "truncated payload: expected " + std::to_string(kPayload) + " bytes");
  EXPECT_CONTAINS(read_error(good_.substr(0, header_end_)), "truncated payload");
}

TEST_F(Corruption, TrailingBytes) { EXPECT_CONTAINS(read_error(good_ + "xyz"), "3 trailing bytes"); }

// NaN or inf weights are refused naming the agent whose copy holds
// them; num_agents x params_per_member is multiplied with an overflow check.
TEST_F(Corruption, NonFiniteWeightsNameTheAgent) {
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), -std::numeric_limits<float>::infinity()}) {
    PolicyFile p = sample();
    p.theta[1][40] = bad;  // agent 1's copy, member 1 (parameters 35..69)
    write_policy_file(dir_ / "nan.bin", p);
    const std::string e = error_of<PolicyError>([&] { read_policy_file(dir_ / "nan.bin"); });
    EXPECT_CONTAINS(e, dir_ / "nan.bin");
    EXPECT_CONTAINS(e, "agent 1's copy holds a non-finite weight");
    EXPECT_CONTAINS(e, "at parameter 40 (member 1's network)");
  }
}

TEST_F(Corruption, TeamSizeTimesParametersOverflowIsRefused) {
  // 1e6 agents x a member of 2^63 / 1e6 + 1 parameters wraps an unsigned 64-bit product.
  const std::string e = read_error(with_json(
      "{\"num_agents\":1000000,\"layer_sizes\":[100000000,100000000,100000000,100000000],"
      "\"params_per_member\":30000000300000000,\"params_per_agent\":1,\"dtype\":\"float32\",\"config\":\"\"}"));
  EXPECT_CONTAINS(e, "overflows");
}

}  // namespace
