// A small in-process DePAint team for the algorithm tests: the learner, its
// communicator (optionally with the link model) and the figures of every
// iteration run so far, starting with the initialisation's.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "algo/depaint.hpp"
#include "comm/in_process.hpp"
#include "env/task.hpp"
#include "graph/mixing.hpp"

namespace depaint::testing {

struct TeamRun {
  std::unique_ptr<comm::InProcessCommunicator> comm;
  std::unique_ptr<algo::Depaint> learner;
  std::vector<algo::IterationStats> stats;
};

// A test's whole DePAint set-up in one value: the problem (horizon, seed,
// threads, ...) and DePAint's own options, each passed as its base.
struct DepaintSetup : algo::ProblemSettings, algo::DepaintOptions {};

// Small batches, one thread, a fixed seed: fast and bit-reproducible.
inline DepaintSetup small_options() {
  DepaintSetup o;
  o.batch = 4;
  o.horizon = 8;
  o.seed = 7;
  o.threads = 1;
  return o;
}

// Mean of one figure over iterations first .. first + count - 1 of a run's stats: the learning
// tests compare a window at the start with one at the end.
inline double window_mean(const std::vector<algo::IterationStats>& stats, std::size_t first, std::size_t count,
                          double algo::IterationStats::*field) {
  double sum = 0;
  for (std::size_t k = first; k < first + count; ++k) sum += stats[k].*field;
  return sum / static_cast<double>(count);
}

// The team of `task` on `topology`, initialised.
inline TeamRun start_team(const DepaintSetup& o, const env::TaskConfig& task, const std::string& topology,
                          const comm::LinkOptions& link = {}) {
  const auto topo = graph::make_topology(topology, env::task_shape(task).num_agents);
  TeamRun run;
  run.comm = std::make_unique<comm::InProcessCommunicator>(topo.graph, topo.weights, o.threads, link);
  run.learner = std::make_unique<algo::Depaint>(o, o, task, *run.comm);
  run.stats.push_back(run.learner->initialise());
  return run;
}

}  // namespace depaint::testing
