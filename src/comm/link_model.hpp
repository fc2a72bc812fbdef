// A model of unreliable links (docs/mpi.md, "Lost and late messages"): which
// messages of an iteration are lost, which agents skip it, which edges are down.
// Every event is a pure function of (seed, iteration, round, sender, receiver),
// hashed with util::mix_seed: no generator state, so every process of every
// backend draws the same events without talking, and a run is reproducible
// from its seed.
//
// Rules, for a message of round r sent by agent j to neighbour i at iteration s:
// - edge {i, j} is down at s with probability edge_down_rate (both directions,
//   both rounds of that iteration): the message is lost;
// - otherwise it is lost with probability drop_rate, independently per
//   (iteration, round, direction);
// - a straggler (probability straggler_rate per agent and iteration, from
//   iteration 1 on, among agents 0..straggler_count-1, or every agent when
//   straggler_count = 0; the initialisation never straggles) computes nothing, sends
//   nothing and receives nothing at that iteration and keeps its state;
// - a message that is not lost arrives `delay` iterations late: it is mixed by
//   the receiver at iteration s + delay (not at all if the receiver straggles
//   then). Nothing has arrived before iteration `delay`.
#pragma once

#include <cstdint>
#include <limits>

#include "comm/communicator.hpp"

namespace depaint::comm {

struct LinkOptions {
  double drop_rate = 0;       // link_drop_rate, [0, 1)
  int delay = 0;              // link_delay, iterations, >= 0
  double straggler_rate = 0;  // straggler_rate, [0, 1)
  int straggler_count = 0;    // straggler_count: only agents 0..count-1 straggle (0: every agent)
  double edge_down_rate = 0;  // edge_down_rate, [0, 1)
  // How the tracking round treats a missing message (lossy_tracking): false = the
  // running-sum rule that keeps the tracking invariant; true = the naive rule
  // (the plain mix with the missing weight moved to the receiver), for comparison.
  bool naive_tracking = false;
  std::uint64_t seed = 0;  // the run's seed
  // Events happen only at iterations < events_until (tests: losses that stop; not a config key).
  int events_until = std::numeric_limits<int>::max();
  // Any event possible? When false every backend takes its exact, lossless path.
  bool active() const { return drop_rate > 0 || delay > 0 || straggler_rate > 0 || edge_down_rate > 0; }
};

class LinkModel {
 public:
  LinkModel() = default;
  explicit LinkModel(LinkOptions options) : options_(options) {}
  const LinkOptions& options() const { return options_; }
  bool active() const { return options_.active(); }

  // Agent `agent` skips iteration `iteration`.
  bool straggles(int iteration, int agent) const;
  // Edge {a, b} is down for iteration `iteration` (symmetric in a, b).
  bool edge_down(int iteration, int a, int b) const;
  // The message of `round` sent by `from` to `to` at iteration `sent` is lost
  // (sender straggling at `sent`, receiver straggling when it would arrive, edge
  // down, or dropped). Sender and receiver agree on it without talking.
  bool lost(int sent, Round round, int from, int to) const;
  // What receiver `to` mixes from neighbour `from` at iteration `now`: the
  // iteration of the message that arrives (now - delay), or -1 when nothing
  // arrives (too early, lost, or the receiver straggles now).
  int arriving(int now, Round round, int from, int to) const;
  // Async MPI (no common iteration clock): the `attempt`-th message of `round` that
  // `from` tries to send `to` (counted per link) is dropped, with probability
  // drop_rate; a drawn loss is made up by the next attempt.
  bool dropped_attempt(int attempt, Round round, int from, int to) const;

 private:
  double draw(std::uint64_t kind, int iteration, std::uint64_t a, std::uint64_t b) const;
  LinkOptions options_;
};

}  // namespace depaint::comm
