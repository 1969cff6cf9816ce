// A pool of helper threads for one run's contact pass and drift: run(count, task) executes
// task(k, worker) for k = 0 .. count - 1 on the calling thread and the helpers, and returns once
// all are done. The caller takes tasks too and waits only for tasks a helper has claimed, never for
// a helper to arrive: when another process holds a core and a helper is not running, the caller
// does the tasks itself instead of waiting for it (an OpenMP team barrier waits for every thread,
// and with a few barriers a step two threads ran several times slower than one on a busy machine,
// docs/performance.md). Waits spin briefly, then sleep in the kernel (std::atomic::wait).
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace shpb::solver {

class TaskPool {
 public:
  using Task = std::function<void(std::size_t task, int worker)>;  // worker 0: the caller

  explicit TaskPool(int workers);  // the caller and workers - 1 helpers
  ~TaskPool();
  TaskPool(const TaskPool&) = delete;
  TaskPool& operator=(const TaskPool&) = delete;

  int workers() const { return static_cast<int>(helpers_.size()) + 1; }
  // Runs every task once (count < 65,536); the order among them is not fixed, so tasks must not
  // depend on it. If tasks throw, every task still runs to its end and the first exception is
  // rethrown here.
  void run(std::size_t count, const Task& task);

 private:
  void helper_loop(int worker);
  bool take_one(std::uint64_t generation, int worker);

  // (generation << 32) | (task count << 16) | next task index, one word: a helper claims a task by
  // advancing the index within its generation, so it never takes a task of a later run, or of an
  // earlier run with a later run's count.
  std::atomic<std::uint64_t> ticket_{0};
  std::atomic<std::uint32_t> done_{0};
  std::atomic<bool> stop_{false};
  const Task* task_ = nullptr;  // set before the generation is published
  std::uint32_t count_ = 0;     // the caller's copy
  std::mutex error_mutex_;
  std::exception_ptr error_;  // a task's exception, for run() to rethrow
  std::vector<std::thread> helpers_;
};

}  // namespace shpb::solver
