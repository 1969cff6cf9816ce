// runner/pool: the coordinator's loop over worker processes, Ninja style (capacity, spawn, reap, record).
//
// The loop keeps `capacity` workers alive while work remains, reaps the ones that exit, replaces them
// (up to a restart budget, so a worker that cannot start does not fork forever), calls tick() between
// waits (the progress line), and when the work is done stops the workers (SIGTERM) and reaps them.
// Processes sit behind WorkerSpawner: ProcessSpawner runs `/proc/self/exe worker ...`; tests use a fake.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace shpb::runner {

class WorkerSpawner {
 public:
  virtual ~WorkerSpawner() = default;
  virtual int spawn() = 0;                                     // returns an id, or -1 on failure
  virtual std::optional<std::pair<int, int>> wait_any(double timeout_s) = 0;  // (id, exit code)
  virtual void stop_all() = 0;                                 // SIGTERM to everything still alive
};

struct PoolReport {
  int spawned = 0;
  int exited_nonzero = 0;
  bool gave_up = false;  // restart budget exhausted with work left
};

PoolReport run_pool(WorkerSpawner& spawner, int capacity, const std::function<bool()>& work_remaining,
                    const std::function<void()>& tick, double poll_s = 0.2, int restart_budget = -1);

// Spawns `exe args...` as child processes (posix_spawn) and reaps them.
class ProcessSpawner : public WorkerSpawner {
 public:
  ProcessSpawner(std::string exe, std::vector<std::string> args) : exe_(std::move(exe)), args_(std::move(args)) {}
  ~ProcessSpawner() override;
  int spawn() override;
  std::optional<std::pair<int, int>> wait_any(double timeout_s) override;
  void stop_all() override;

 private:
  std::string exe_;
  std::vector<std::string> args_;
  std::vector<int> alive_;
};

}  // namespace shpb::runner
