// runner/pool: see pool.hpp.
#include "runner/pool.hpp"

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>

#include "runner/worker.hpp"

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
      if (done->second == kWorkerQueueFailure) {
        report.queue_failed = true;
        break;
      }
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

std::string describe_worker_exit(int status) {
  if (status > 128 && status < 128 + 65) {
    const int sig = status - 128;
    return "killed by signal " + std::to_string(sig) + " (" + strsignal(sig) + ")";
  }
  std::string s = "exited with status " + std::to_string(status);
  if (status == kWorkerQueueFailure) s += " (the store or its disk failed: see the worker's log line)";
  return s;
}

nlohmann::json worker_health_json(const WorkerHealth& h) {
  nlohmann::json j = {{"wanted", h.wanted},
                      {"alive", h.alive},
                      {"pids", h.pids},
                      {"restarts", h.restarts},
                      {"exits_in_a_row", h.exits_in_a_row},
                      {"backoff_s", h.backoff_s}};
  j["next_start_in_s"] = h.next_start_in_s ? nlohmann::json(*h.next_start_in_s) : nlohmann::json();
  j["last_exit"] = h.last_exit ? nlohmann::json{{"pid", h.last_exit->pid},
                                                {"status", h.last_exit->status},
                                                {"reason", h.last_exit->reason},
                                                {"uptime_s", h.last_exit->uptime_s},
                                                {"ago_s", h.last_exit->ago_s}}
                               : nlohmann::json();
  return j;
}

WorkerSupervisor::WorkerSupervisor(WorkerSpawner& spawner, int capacity, SupervisorOptions options)
    : spawner_(spawner), capacity_(capacity), options_(options) {}

WorkerSupervisor::~WorkerSupervisor() { stop(); }

void WorkerSupervisor::start() {
  if (capacity_ > 0 && !thread_.joinable()) thread_ = std::thread([this] { loop(); });
}

void WorkerSupervisor::stop() {
  stopping_ = true;
  if (thread_.joinable()) thread_.join();
}

void WorkerSupervisor::loop() {
  while (!stopping_) {
    const auto now = clock::now();
    {
      std::lock_guard<std::mutex> lock(mu_);
      while (static_cast<int>(started_.size()) < capacity_ && now >= next_start_) {
        const int pid = spawner_.spawn();
        if (pid < 0) {  // counts like an exit: the pause grows
          ++exits_in_a_row_;
          backoff_s_ = std::min(options_.backoff_max_s,
                                options_.backoff_min_s * std::pow(2.0, std::min(exits_in_a_row_ - 1, 30)));
          next_start_ = now + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(backoff_s_));
          last_exit_ = WorkerHealth::Exit{0, -1, "could not start a worker process", 0, 0};
          last_exit_at_ = now;
          break;
        }
        if (any_started_) ++restarts_;
        any_started_ = true;
        started_[pid] = now;
      }
    }
    if (auto done = spawner_.wait_any(options_.poll_s)) {
      const auto t = clock::now();
      std::lock_guard<std::mutex> lock(mu_);
      const auto it = started_.find(done->first);
      const double uptime = it == started_.end() ? 0 : std::chrono::duration<double>(t - it->second).count();
      if (it != started_.end()) started_.erase(it);
      exits_in_a_row_ = uptime >= options_.stable_s ? 1 : exits_in_a_row_ + 1;
      backoff_s_ =
          std::min(options_.backoff_max_s, options_.backoff_min_s * std::pow(2.0, std::min(exits_in_a_row_ - 1, 30)));
      next_start_ = t + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(backoff_s_));
      last_exit_ = WorkerHealth::Exit{done->first, done->second, describe_worker_exit(done->second), uptime, 0};
      last_exit_at_ = t;
    }
  }
  // Shutting down: ask the workers to leave (a worker gives back the claim it holds) and reap them.
  spawner_.stop_all();
  const auto deadline = clock::now() + std::chrono::seconds(10);
  while (true) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (started_.empty() || clock::now() >= deadline) break;
    }
    if (auto done = spawner_.wait_any(options_.poll_s)) {
      std::lock_guard<std::mutex> lock(mu_);
      started_.erase(done->first);
    }
  }
}

WorkerHealth WorkerSupervisor::health() const {
  std::lock_guard<std::mutex> lock(mu_);
  WorkerHealth h;
  const auto now = clock::now();
  h.wanted = capacity_;
  h.alive = static_cast<int>(started_.size());
  for (const auto& [pid, t] : started_) h.pids.push_back(pid);
  h.restarts = restarts_;
  h.exits_in_a_row = exits_in_a_row_;
  h.backoff_s = backoff_s_;
  if (h.alive < h.wanted && !stopping_)
    h.next_start_in_s = std::max(0.0, std::chrono::duration<double>(next_start_ - now).count());
  if (last_exit_) {
    h.last_exit = *last_exit_;
    h.last_exit->ago_s = std::chrono::duration<double>(now - last_exit_at_).count();
  }
  return h;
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
