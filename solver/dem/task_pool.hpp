// A pool of helper threads for one run's contact pass and drift: run(count, task) executes
// task(k, worker) for k = 0 .. count - 1 on the calling thread and the helpers, and returns once
// all are done. The caller takes tasks too and waits only for tasks a helper has claimed, never for
// a helper to arrive: when another process holds a core and a helper is not running, the caller
// does the tasks itself instead of waiting for it (an OpenMP team barrier waits for every thread,
// and with a few barriers a step two threads ran several times slower than one on a busy machine,
// docs/performance.md). Waits spin briefly, then sleep in the kernel (std::atomic::wait).
//
// Each task has an owner, worker k % workers(), which takes it first; a worker takes another's
// task only once its own are all claimed, and only while no one has. So when run() is called with
// the same partition again (the contact pass's segments, the drift and the end-of-step pass over
// the segments' particles), a task mostly runs on the same core as last time and finds its
// particles and bonds in that core's caches; claiming in ticket order moved part of them between
// the cores every pass (docs/performance.md, Threads: 1.5-3 % of the two-thread step on this VM).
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
  static constexpr std::size_t kMaxTasks = 0xffff;

  void helper_loop(int worker);
  // Claims and runs the tasks of `generation` it can, its own first; returns once none is left.
  void take_all(std::uint64_t generation, std::size_t count, int worker);
  bool try_task(std::uint64_t generation, std::size_t count, std::size_t k, int worker);

  // (generation << 32) | (task count << 16), one word: publishes a run to the helpers.
  std::atomic<std::uint64_t> ticket_{0};
  // Per task: 2 * generation while it is open in that run, 2 * generation + 1 once claimed. The
  // caller stamps the open value before publishing, so a claim can succeed only within its own
  // run: a helper still scanning an earlier run expects that run's open value and finds none.
  std::vector<std::atomic<std::uint64_t>> claim_;
  std::atomic<std::uint32_t> done_{0};
  std::atomic<bool> stop_{false};
  const Task* task_ = nullptr;  // set before the generation is published
  std::uint32_t count_ = 0;     // the caller's copy
  std::mutex error_mutex_;
  std::exception_ptr error_;  // a task's exception, for run() to rethrow
  std::vector<std::thread> helpers_;
};

}  // namespace shpb::solver
