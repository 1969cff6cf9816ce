// runner/pool: the coordinator's loop over worker processes, Ninja style (capacity, spawn, reap, record).
//
// The loop keeps `capacity` workers alive while work remains, reaps the ones that exit, replaces them
// (up to a restart budget, so a worker that cannot start does not fork forever), calls tick() between
// waits (the progress line), and when the work is done stops the workers (SIGTERM) and reaps them.
// A worker that exits with kWorkerQueueFailure (runner/worker.hpp: a full, read-only or damaged store)
// ends the loop at once (queue_failed): every other worker would meet the same trouble.
// Processes sit behind WorkerSpawner: ProcessSpawner runs `/proc/self/exe worker ...`; tests use a fake.
//
// WorkerSupervisor is the long-lived variant for `shpb serve`: it keeps `capacity` workers alive for as
// long as it runs, with no restart budget; a worker that exits is replaced after a pause that doubles
// with each exit in a row (backoff_min_s, 2x, 4x ... up to backoff_max_s) and falls back to
// backoff_min_s once a worker has stayed up stable_s. health() is its state for GET /api/health.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace shpb::runner {

class WorkerSpawner {
 public:
  virtual ~WorkerSpawner() = default;
  virtual int spawn() = 0;                                                    // returns an id, or -1 on failure
  virtual std::optional<std::pair<int, int>> wait_any(double timeout_s) = 0;  // (id, exit code)
  virtual void stop_all() = 0;                                                // SIGTERM to everything still alive
};

struct PoolReport {
  int spawned = 0;
  int exited_nonzero = 0;
  bool gave_up = false;       // restart budget exhausted with work left
  bool queue_failed = false;  // a worker stopped on permanent queue or disk trouble
};

PoolReport run_pool(WorkerSpawner& spawner, int capacity, const std::function<bool()>& work_remaining,
                    const std::function<void()>& tick, double poll_s = 0.2, int restart_budget = -1);

struct SupervisorOptions {
  double backoff_min_s = 1.0;
  double backoff_max_s = 60.0;
  double stable_s = 60.0;  // a worker up this long resets the backoff
  double poll_s = 0.2;
};

struct WorkerHealth {
  int wanted = 0;
  int alive = 0;
  std::vector<int> pids;                  // the live workers
  long restarts = 0;                      // workers started to replace one that exited
  int exits_in_a_row = 0;                 // exits since a worker last stayed up stable_s
  double backoff_s = 0;                   // the pause before the next replacement
  std::optional<double> next_start_in_s;  // while a replacement is waiting
  struct Exit {
    int pid = 0;
    int status = 0;  // exit status, 128 + signal when killed
    std::string reason;
    double uptime_s = 0;
    double ago_s = 0;
  };
  std::optional<Exit> last_exit;
};

// {"wanted", "alive", "pids", "restarts", "exits_in_a_row", "backoff_s", "next_start_in_s"|null,
//  "last_exit": {"pid", "status", "reason", "uptime_s", "ago_s"}|null}
nlohmann::json worker_health_json(const WorkerHealth& h);

// "exited with status 3 (...)", "killed by signal 9 (Killed)": for logs and health.
std::string describe_worker_exit(int status);

class WorkerSupervisor {
 public:
  WorkerSupervisor(WorkerSpawner& spawner, int capacity, SupervisorOptions options = {});
  ~WorkerSupervisor();  // stop()
  WorkerSupervisor(const WorkerSupervisor&) = delete;
  WorkerSupervisor& operator=(const WorkerSupervisor&) = delete;

  void start();  // the supervising thread (the workers' parent thread: keep it for their lifetime)
  void stop();   // SIGTERM to the workers, reaps them (up to 10 s), joins the thread
  WorkerHealth health() const;

 private:
  using clock = std::chrono::steady_clock;
  void loop();
  WorkerSpawner& spawner_;
  const int capacity_;
  const SupervisorOptions options_;
  std::atomic<bool> stopping_{false};
  std::thread thread_;
  mutable std::mutex mu_;
  std::map<int, clock::time_point> started_;  // live pid -> start
  long restarts_ = 0;
  int exits_in_a_row_ = 0;
  double backoff_s_ = 0;
  clock::time_point next_start_{};
  std::optional<WorkerHealth::Exit> last_exit_;
  clock::time_point last_exit_at_{};
  bool any_started_ = false;
};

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
