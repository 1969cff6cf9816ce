// runner/pool: see pool.hpp.
#include "runner/pool.hpp"

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <thread>

extern char** environ;

namespace shpb::runner {

PoolReport run_pool(WorkerSpawner& spawner, int capacity, const std::function<bool()>& work_remaining,
                    const std::function<void()>& tick, double poll_s, int restart_budget) {
  PoolReport report;
  if (restart_budget < 0) restart_budget = 4 * capacity;
  int running = 0;
  while (work_remaining()) {
    while (running < capacity && report.spawned < capacity + restart_budget) {
      if (spawner.spawn() < 0) break;
      ++running;
      ++report.spawned;
    }
    if (running == 0) {
      report.gave_up = true;
      break;
    }
    if (auto done = spawner.wait_any(poll_s)) {
      --running;
      if (done->second != 0) ++report.exited_nonzero;
    }
    if (tick) tick();
  }
  // Work is done: ask the workers to leave (SIGTERM: a worker gives back a claim it still holds) and reap.
  spawner.stop_all();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (running > 0 && std::chrono::steady_clock::now() < deadline)
    if (spawner.wait_any(poll_s)) --running;
  if (tick) tick();
  return report;
}

ProcessSpawner::~ProcessSpawner() { stop_all(); }

int ProcessSpawner::spawn() {
  std::vector<std::string> argv_s;
  argv_s.push_back(exe_);
  argv_s.insert(argv_s.end(), args_.begin(), args_.end());
  std::vector<char*> argv;
  for (auto& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  if (posix_spawn(&pid, exe_.c_str(), nullptr, nullptr, argv.data(), environ) != 0) return -1;
  alive_.push_back(pid);
  return pid;
}

std::optional<std::pair<int, int>> ProcessSpawner::wait_any(double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (true) {
    for (size_t i = 0; i < alive_.size(); ++i) {
      int status = 0;
      if (waitpid(alive_[i], &status, WNOHANG) == alive_[i]) {
        const int pid = alive_[i];
        alive_.erase(alive_.begin() + static_cast<long>(i));
        const int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        return std::make_pair(pid, code);
      }
    }
    if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

void ProcessSpawner::stop_all() {
  for (int pid : alive_) kill(pid, SIGTERM);
}

}  // namespace shpb::runner
