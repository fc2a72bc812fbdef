#include "comm/link_model.hpp"

#include <algorithm>

#include "util/random.hpp"

namespace depaint::comm {

namespace {
// One purpose word per kind of event, so the draws of different kinds are unrelated.
constexpr std::uint64_t kStraggle = 0x57a6, kEdgeDown = 0xed9e, kDropTracking = 0xd70a, kDropParameters = 0xd70b,
                        kDropAsyncTracking = 0xa70a, kDropAsyncParameters = 0xa70b;
}  // namespace

double LinkModel::draw(std::uint64_t kind, int iteration, std::uint64_t a, std::uint64_t b) const {
  const std::uint64_t h =
      util::mix_seed(util::mix_seed(options_.seed, kind, static_cast<std::uint64_t>(iteration)), a, b);
  return static_cast<double>(h >> 11) * 0x1.0p-53;
}

bool LinkModel::straggles(int iteration, int agent) const {
  if (options_.straggler_count > 0 && agent >= options_.straggler_count) return false;
  return options_.straggler_rate > 0 && iteration >= 1 && iteration < options_.events_until &&
         draw(kStraggle, iteration, static_cast<std::uint64_t>(agent), 0) < options_.straggler_rate;
}

bool LinkModel::edge_down(int iteration, int a, int b) const {
  if (options_.edge_down_rate <= 0 || iteration >= options_.events_until) return false;
  const auto lo = static_cast<std::uint64_t>(std::min(a, b)), hi = static_cast<std::uint64_t>(std::max(a, b));
  return draw(kEdgeDown, iteration, lo, hi) < options_.edge_down_rate;
}

bool LinkModel::lost(int sent, Round round, int from, int to) const {
  // A straggler sends nothing, and takes nothing in at the iteration the message would arrive.
  if (straggles(sent, from) || straggles(sent + options_.delay, to) || edge_down(sent, from, to)) return true;
  return options_.drop_rate > 0 && sent < options_.events_until &&
         draw(round == Round::kTracking ? kDropTracking : kDropParameters, sent, static_cast<std::uint64_t>(from),
              static_cast<std::uint64_t>(to)) < options_.drop_rate;
}

int LinkModel::arriving(int now, Round round, int from, int to) const {
  const int sent = now - options_.delay;
  if (sent < 0 || lost(sent, round, from, to)) return -1;
  return sent;
}

bool LinkModel::dropped_attempt(int attempt, Round round, int from, int to) const {
  return options_.drop_rate > 0 &&
         draw(round == Round::kTracking ? kDropAsyncTracking : kDropAsyncParameters, attempt,
              static_cast<std::uint64_t>(from), static_cast<std::uint64_t>(to)) < options_.drop_rate;
}

}  // namespace depaint::comm
