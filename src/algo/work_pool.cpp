#include "algo/work_pool.hpp"

#include <algorithm>

namespace depaint::algo {

WorkPool::WorkPool(int threads) {
  for (int w = 1; w < threads; ++w) workers_.emplace_back([this] { worker_main(); });
}

WorkPool::~WorkPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  work_cv_.notify_all();
  for (auto& t : workers_) t.join();
}

bool WorkPool::claim(Loop*& loop, int& index) {
  while (!open_.empty()) {
    Loop* l = open_.front();
    if (l->next < l->count) {
      loop = l;
      index = l->next++;
      if (l->next == l->count) open_.erase(open_.begin());
      return true;
    }
    open_.erase(open_.begin());
  }
  return false;
}

void WorkPool::run_unit(Loop& loop, int index) {
  try {
    (*loop.body)(index);
  } catch (...) {
    loop.errors[static_cast<std::size_t>(index)] = std::current_exception();
  }
  std::lock_guard<std::mutex> lock(mutex_);
  if (++loop.done == loop.count) done_cv_.notify_all();
}

void WorkPool::worker_main() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    Loop* loop = nullptr;
    int index = 0;
    work_cv_.wait(lock, [&] { return stop_ || claim(loop, index); });
    if (!loop) return;  // stop_ with nothing left to claim
    lock.unlock();
    run_unit(*loop, index);
    lock.lock();
  }
}

void WorkPool::parallel_for(int count, const std::function<void(int)>& body) {
  if (count <= 0) return;
  if (workers_.empty() || count == 1) {  // inline, with the same error rule
    std::exception_ptr first;
    for (int k = 0; k < count; ++k) {
      try {
        body(k);
      } catch (...) {
        if (!first) first = std::current_exception();
      }
    }
    if (first) std::rethrow_exception(first);
    return;
  }
  Loop loop{&body, count, 0, 0, std::vector<std::exception_ptr>(static_cast<std::size_t>(count))};
  std::unique_lock<std::mutex> lock(mutex_);
  open_.push_back(&loop);
  work_cv_.notify_all();
  // The caller takes units of its own loop only: units of an outer loop could
  // block it in their own inner loops and delay this one's end.
  while (loop.next < loop.count) {
    const int index = loop.next++;
    if (loop.next == loop.count) open_.erase(std::find(open_.begin(), open_.end(), &loop));
    lock.unlock();
    run_unit(loop, index);
    lock.lock();
  }
  done_cv_.wait(lock, [&] { return loop.done == loop.count; });
  lock.unlock();
  for (auto& e : loop.errors)
    if (e) std::rethrow_exception(e);
}

}  // namespace depaint::algo
