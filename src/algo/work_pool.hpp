// A small pool of threads for DePAint's iteration: parallel_for(count, body) runs
// body(0..count-1), the caller working too, and may be called again from inside a
// body (an agent's member loop inside the loop over agents). A thread that waits
// for its loop's last units helps nobody else, so nesting cannot deadlock: every
// unit it waits for is already running. Which thread runs a unit is not fixed;
// callers keep results independent of that (each unit writes its own buffers,
// reductions run afterwards in index order), so numbers do not depend on the
// thread count. The first exception of a loop (lowest index) is rethrown.
#pragma once

#include <condition_variable>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace depaint::algo {

class WorkPool {
 public:
  explicit WorkPool(int threads);  // threads - 1 workers beside the caller; 1: everything inline
  ~WorkPool();
  WorkPool(const WorkPool&) = delete;
  WorkPool& operator=(const WorkPool&) = delete;

  int threads() const { return static_cast<int>(workers_.size()) + 1; }
  void parallel_for(int count, const std::function<void(int)>& body);

 private:
  struct Loop {
    const std::function<void(int)>* body;
    int count, next = 0, done = 0;
    std::vector<std::exception_ptr> errors;
  };
  void worker_main();
  // With mutex_ held: claim the next unit of any open loop; false if none.
  bool claim(Loop*& loop, int& index);
  void run_unit(Loop& loop, int index);

  std::mutex mutex_;
  std::condition_variable work_cv_, done_cv_;
  std::vector<Loop*> open_;  // loops with unclaimed units, oldest first
  bool stop_ = false;
  std::vector<std::thread> workers_;
};

}  // namespace depaint::algo
