// The unreliable-link and asynchronous-MPI keys (docs/mpi.md): defaults that
// change nothing, and bad input that names the key.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "io/config.hpp"

namespace {

using depaint::io::ConfigError;
using depaint::io::parse_config;

// The error message of parsing `overrides`, or "" when it parses.
std::string error_of(const std::vector<std::string>& overrides) {
  try {
    parse_config("", "t", overrides);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(NetworkConfig, DefaultsAreReliableSynchronousLinks) {
  const auto c = parse_config("", "t", {});
  EXPECT_EQ(c.link_drop_rate, 0.0);
  EXPECT_EQ(c.link_delay, 0);
  EXPECT_EQ(c.straggler_rate, 0.0);
  EXPECT_EQ(c.edge_down_rate, 0.0);
  EXPECT_EQ(c.lossy_tracking, "running_sum");
  EXPECT_EQ(c.mpi_mode, "sync");
  const auto r =
      parse_config(depaint::io::to_toml(parse_config("", "t",
                                                     {"link_drop_rate=0.25", "link_delay=3", "straggler_rate=0.5",
                                                      "edge_down_rate=0.125", "lossy_tracking=naive"})),
                   "round trip", {});
  EXPECT_EQ(r.link_drop_rate, 0.25);
  EXPECT_EQ(r.link_delay, 3);
  EXPECT_EQ(r.straggler_rate, 0.5);
  EXPECT_EQ(r.edge_down_rate, 0.125);
  EXPECT_EQ(r.lossy_tracking, "naive");
}

TEST(NetworkConfig, RatesOutsideTheUnitIntervalAreErrorsNamingTheKey) {
  for (const std::string key : {"link_drop_rate", "straggler_rate", "edge_down_rate"}) {
    for (const std::string bad : {"1.0", "-0.1", "1.5"}) {
      const std::string e = error_of({key + "=" + bad});
      EXPECT_NE(e.find(key), std::string::npos) << key << "=" << bad << ": " << e;
    }
    EXPECT_EQ(error_of({key + "=0.99"}), "");
  }
}

TEST(NetworkConfig, NegativeDelayAndStalenessAreErrors) {
  EXPECT_NE(error_of({"link_delay=-1"}).find("link_delay"), std::string::npos);
  EXPECT_NE(error_of({"backend=mpi", "mpi_mode=async", "async_max_staleness=-2"}).find("async_max_staleness"),
            std::string::npos);
}

TEST(NetworkConfig, WallClockDelayIsForMpiAndTheOnlyDelayOfAsync) {
  EXPECT_NE(error_of({"backend=mpi", "link_delay_seconds=-0.1"}).find("link_delay_seconds"), std::string::npos);
  EXPECT_NE(error_of({"link_delay_seconds=0.1"}).find("link_delay_seconds"), std::string::npos);  // in-process
  EXPECT_NE(error_of({"backend=mpi", "link_delay_seconds=60"}).find("link_delay_seconds"), std::string::npos);
  EXPECT_NE(error_of({"backend=mpi", "mpi_mode=async", "link_delay=2"}).find("link_delay"), std::string::npos);
  EXPECT_EQ(error_of({"backend=mpi", "link_delay_seconds=0.1"}), "");
  EXPECT_EQ(error_of({"backend=mpi", "mpi_mode=async", "link_delay_seconds=0.1"}), "");
  EXPECT_EQ(error_of({"backend=mpi", "link_delay=2", "link_delay_seconds=0.1"}), "");
}

TEST(NetworkConfig, AsynchronousOptionsNeedTheMpiBackend) {
  EXPECT_NE(error_of({"mpi_mode=async"}).find("mpi_mode"), std::string::npos);
  EXPECT_NE(error_of({"async_max_staleness=3"}).find("async_max_staleness"), std::string::npos);
  EXPECT_NE(error_of({"mpi_mode=eventually"}).find("mpi_mode"), std::string::npos);
  EXPECT_EQ(error_of({"backend=mpi", "mpi_mode=async", "async_max_staleness=3"}), "");
}

TEST(NetworkConfig, TheLinkModelRefusesCheckpointsAndCentralizedLearners) {
  EXPECT_NE(error_of({"link_drop_rate=0.1", "checkpoint_every=5"}).find("checkpoint_every"), std::string::npos);
  EXPECT_NE(error_of({"link_delay=1", "algorithm=cmix"}).find("link_"), std::string::npos);
  EXPECT_NE(error_of({"lossy_tracking=push"}).find("lossy_tracking"), std::string::npos);
  EXPECT_NE(error_of({"straggler_rate=0.5", "straggler_count=4"}).find("straggler_count"), std::string::npos);
  EXPECT_EQ(error_of({"straggler_rate=0.5", "straggler_count=3"}), "");
}

}  // namespace
