// Checkpoints and resume for `depaint train`, the same for every backend:
// agent i's state after iteration t lives in OUT/checkpoints/agent<i>/iter<t>.bin
// (with MPI, agent i is rank i, and each rank writes only its own folder).
// A checkpoint file is a text header line, the run's config fingerprint, and
// the bytes of algo::Learner::save_agent_state; written atomically.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "algo/learner.hpp"
#include "io/config.hpp"
#include "io/metrics.hpp"

namespace depaint::run {

// FNV-1a of the resolved config without the keys that cannot change results
// (backend, threads, iterations, checkpoint_every, checkpoint_keep,
// comm_timeout_seconds, eval_episodes): a checkpoint resumes only a run with the same fingerprint.
std::uint64_t config_fingerprint(const io::RunConfig& config);

// Keys whose values differ between two configs, ignoring those the fingerprint ignores.
std::vector<std::string> differing_result_keys(const io::RunConfig& a, const io::RunConfig& b);

std::string checkpoint_path(const std::string& out_dir, int agent, int iteration);
// Saves the agent's state after its current iteration, then deletes that
// agent's checkpoints older than its newest `keep` (0: keeps all).
void save_checkpoint(const std::string& out_dir, const algo::Learner& learner, int local_index,
                     std::uint64_t fingerprint, int keep);
void load_checkpoint(const std::string& out_dir, algo::Learner& learner, int local_index, int iteration,
                     std::uint64_t fingerprint);
// Iterations agent `agent` has a checkpoint of, ascending.
std::vector<int> checkpoint_iterations(const std::string& out_dir, int agent);

// The latest iteration for which every agent has a checkpoint, or -1.
// `mine` holds the checkpoint iterations of each local agent; `min_over_all`
// returns the minimum of a value over every agent of the run (every process
// calls this the same number of times).
int common_checkpoint(const std::vector<std::vector<int>>& mine, const std::function<int(int)>& min_over_all);

// The rows of an existing metrics file with iteration <= `last` (resume keeps them).
std::vector<io::MetricsRow> metrics_rows_until(const std::string& path, int last);

// Test-only fault injection, read from the environment:
//   DEPAINT_TEST_EXIT_AT_ITERATION=t  _exit(1) right after iteration t (and its checkpoint),
//   DEPAINT_TEST_HANG_AT_ITERATION=t  stop responding (sleep) there instead,
//   DEPAINT_TEST_FAULT_RANK=r         only on agent/rank r (default: every process).
void test_fault_hook(int iteration, int rank);

}  // namespace depaint::run
