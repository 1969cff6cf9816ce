// TaskPool: a run published by a generation-tagged ticket, each task claimed by compare-and-swap on its
// own generation stamp (its owner first), completion by a counter.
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

TaskPool::TaskPool(int workers) : claim_(workers > 1 ? kMaxTasks : 0) {
  if (workers < 1) throw std::invalid_argument("TaskPool: workers must be at least 1");
  for (int w = 1; w < workers; ++w) helpers_.emplace_back([this, w] { helper_loop(w); });
}

TaskPool::~TaskPool() {
  stop_.store(true, std::memory_order_release);
  ticket_.fetch_add(std::uint64_t{1} << 32, std::memory_order_acq_rel);  // a new generation wakes them
  ticket_.notify_all();
  for (auto& t : helpers_) t.join();
}

bool TaskPool::try_task(std::uint64_t generation, std::size_t count, std::size_t k, int worker) {
  std::uint64_t open = 2 * generation;
  if (claim_[k].load(std::memory_order_relaxed) != open ||
      !claim_[k].compare_exchange_strong(open, open + 1, std::memory_order_acq_rel, std::memory_order_relaxed))
    return false;
  // The claim holds the run open (the caller waits for every claimed task), so task_ is this run's.
  // A task's exception is kept for the caller (the first one), not let out of a helper.
  try {
    (*task_)(k, worker);
  } catch (...) {
    std::lock_guard<std::mutex> lock(error_mutex_);
    if (!error_) error_ = std::current_exception();
  }
  if (done_.fetch_add(1, std::memory_order_acq_rel) + 1 == count) done_.notify_all();
  return true;
}

void TaskPool::take_all(std::uint64_t generation, std::size_t count, int worker) {
  const auto step = static_cast<std::size_t>(workers());
  for (std::size_t k = static_cast<std::size_t>(worker); k < count; k += step) try_task(generation, count, k, worker);
  for (std::size_t k = 0; k < count; ++k)
    if (k % step != static_cast<std::size_t>(worker)) try_task(generation, count, k, worker);
}

void TaskPool::run(std::size_t count, const Task& task) {
  if (count == 0) return;
  if (count > kMaxTasks) throw std::invalid_argument("TaskPool::run: at most 65,535 tasks a run");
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
  for (std::size_t k = 0; k < count; ++k) claim_[k].store(2 * generation, std::memory_order_relaxed);
  ticket_.store(generation << 32 | std::uint64_t{count_} << 16, std::memory_order_release);
  ticket_.notify_all();
  take_all(generation, count, 0);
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
    take_all(seen, (t >> 16) & 0xffffu, worker);
  }
}

}  // namespace shpb::solver
