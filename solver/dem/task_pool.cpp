// TaskPool: claims by compare-and-swap on a generation-tagged ticket, completion by a counter.
#include "solver/dem/task_pool.hpp"

#include <mutex>
#include <stdexcept>
#include <utility>

namespace shpb::solver {

namespace {

constexpr int kSpins = 4000;  // about 10-40 us of pause loops before a wait sleeps

inline void pause() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

}  // namespace

TaskPool::TaskPool(int workers) {
  if (workers < 1) throw std::invalid_argument("TaskPool: workers must be at least 1");
  for (int w = 1; w < workers; ++w) helpers_.emplace_back([this, w] { helper_loop(w); });
}

TaskPool::~TaskPool() {
  stop_.store(true, std::memory_order_release);
  ticket_.fetch_add(std::uint64_t{1} << 32, std::memory_order_acq_rel);  // a new generation wakes them
  ticket_.notify_all();
  for (auto& t : helpers_) t.join();
}

bool TaskPool::take_one(std::uint64_t generation, int worker) {
  std::uint64_t t = ticket_.load(std::memory_order_acquire);
  for (;;) {
    const std::uint32_t count = static_cast<std::uint32_t>(t >> 16) & 0xffffu,
                        next = static_cast<std::uint32_t>(t) & 0xffffu;
    if ((t >> 32) != generation || next >= count) return false;
    if (ticket_.compare_exchange_weak(t, t + 1, std::memory_order_acq_rel, std::memory_order_acquire)) {
      // The claim holds the run open (the caller waits for every claimed task), so task_ is this run's.
      // A task's exception is kept for the caller (the first one), not let out of a helper.
      try {
        (*task_)(next, worker);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex_);
        if (!error_) error_ = std::current_exception();
      }
      if (done_.fetch_add(1, std::memory_order_acq_rel) + 1 == count) done_.notify_all();
      return true;
    }
  }
}

void TaskPool::run(std::size_t count, const Task& task) {
  if (count == 0) return;
  if (count > 0xffffu) throw std::invalid_argument("TaskPool::run: at most 65,535 tasks a run");
  if (helpers_.empty() || count == 1) {
    std::exception_ptr first;
    for (std::size_t k = 0; k < count; ++k) {
      try {
        task(k, 0);
      } catch (...) {
        if (!first) first = std::current_exception();
      }
    }
    if (first) std::rethrow_exception(first);
    return;
  }
  // No helper is inside a task now (the last run waited for all of its tasks), so these plain
  // stores are published to the helpers by the release of the new generation.
  task_ = &task;
  count_ = static_cast<std::uint32_t>(count);
  done_.store(0, std::memory_order_relaxed);
  const std::uint64_t generation = (ticket_.load(std::memory_order_relaxed) >> 32) + 1;
  ticket_.store(generation << 32 | std::uint64_t{count_} << 16, std::memory_order_release);
  ticket_.notify_all();
  while (take_one(generation, 0)) {}
  for (int s = 0; done_.load(std::memory_order_acquire) != count_; ++s) {
    if (s < kSpins) {
      pause();
      continue;
    }
    const std::uint32_t d = done_.load(std::memory_order_acquire);
    if (d != count_) done_.wait(d, std::memory_order_acquire);
  }
  if (error_) {
    std::exception_ptr e = std::exchange(error_, nullptr);
    std::rethrow_exception(e);
  }
}

void TaskPool::helper_loop(int worker) {
  std::uint64_t seen = 0;  // the generation this helper last worked on
  for (;;) {
    std::uint64_t t = ticket_.load(std::memory_order_acquire);
    for (int s = 0; (t >> 32) == seen; ++s) {
      if (s < kSpins) pause();
      else ticket_.wait(t, std::memory_order_acquire);
      t = ticket_.load(std::memory_order_acquire);
    }
    if (stop_.load(std::memory_order_acquire)) return;
    seen = t >> 32;
    while (take_one(seen, worker)) {}
  }
}

}  // namespace shpb::solver
