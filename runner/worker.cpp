// runner/worker: see worker.hpp.
#include "runner/worker.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/statvfs.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

namespace shpb::runner {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_stop_signal(int) { g_stop = 1; }

void sleep_s(double s) { std::this_thread::sleep_for(std::chrono::duration<double>(s)); }

std::string read_text(const fs::path& p, size_t limit = 4000) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  std::string s = ss.str();
  if (s.size() > limit) s = s.substr(0, limit) + "...";
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

[[noreturn]] void child_main(const Claim& claim, const SceneOps& ops, const ComputeContext& ctx) {
  try {
    json result = ops.compute(claim.scene, ctx);
    if (auto bad = find_non_finite(result))
      throw std::runtime_error("non-finite number in the result at " + (bad->empty() ? std::string("/") : *bad));
    std::ofstream(ctx.out_dir / "result.json") << result.dump(2) << "\n";
    std::_Exit(0);
  } catch (const std::exception& e) {
    std::ofstream(ctx.out_dir / "error.txt") << e.what() << "\n";
    std::_Exit(3);
  } catch (...) {
    std::ofstream(ctx.out_dir / "error.txt") << "unknown exception\n";
    std::_Exit(4);
  }
}

AttemptOutcome reap_status(int status, const fs::path& out_dir) {
  AttemptOutcome o;
  if (WIFEXITED(status)) {
    o.exit_status = WEXITSTATUS(status);
    if (*o.exit_status == 0) {
      try {
        o.result = json::parse(read_text(out_dir / "result.json", std::string::npos));
        o.kind = AttemptOutcome::Kind::ok;
        return o;
      } catch (const std::exception& e) {
        o.error = std::string("result.json unreadable: ") + e.what();
        return o;
      }
    }
    const std::string msg = read_text(out_dir / "error.txt");
    o.error = msg.empty() ? "exited with status " + std::to_string(*o.exit_status) : msg;
  } else if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    o.exit_status = 128 + sig;
    o.error = "killed by signal " + std::to_string(sig) + " (" + strsignal(sig) + ")";
  }
  return o;
}

// Bytes free for this user on the file system holding `dir`; nothing when it cannot be asked.
std::optional<double> free_bytes(const fs::path& dir) {
  struct statvfs st {};
  if (statvfs(dir.c_str(), &st) != 0) return std::nullopt;
  return static_cast<double>(st.f_bavail) * static_cast<double>(st.f_frsize);
}

// An attempt that failed on a full disk says nothing about its run: less than this free is "full".
constexpr double kFullDisk_bytes = 1 << 20;

bool disk_full(const fs::path& dir, const std::string& error) {
  if (error.find("No space left on device") != std::string::npos) return true;
  const auto free = free_bytes(dir);
  return free && *free < kFullDisk_bytes;
}

}  // namespace

std::optional<std::string> find_non_finite(const json& j, const std::string& path) {
  if (j.is_number_float() && !std::isfinite(j.get<double>())) return path;
  if (j.is_object())
    for (const auto& [k, v] : j.items())
      if (auto p = find_non_finite(v, path + "/" + k)) return p;
  if (j.is_array())
    for (size_t i = 0; i < j.size(); ++i)
      if (auto p = find_non_finite(j[i], path + "/" + std::to_string(i))) return p;
  return std::nullopt;
}

int run_threads(const Claim& claim, const WorkerOptions& options) {
  return claim.queued_after == 0 ? std::max(1, options.tail_threads) : 1;
}

AttemptOutcome run_attempt(RunQueue& queue, const Claim& claim, const SceneOps& ops, const fs::path& out_dir,
                           const DataDir& local, int threads) {
  ComputeContext ctx;
  ctx.threads = std::max(1, threads);
  ctx.out_dir = out_dir;
  ctx.packing_cache = local.packing_cache();
  ctx.start_folder = local.start_folder();
  ctx.static_strength_MPa = claim.static_strength_MPa;
  ctx.run_id = claim.run_id;
  ctx.lease_token = claim.token;
  ctx.attempt = claim.attempt;

  std::cout.flush();
  std::cerr.flush();
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) return {AttemptOutcome::Kind::failed, {}, std::string("fork failed: ") + strerror(errno), std::nullopt};
  if (pid == 0) {
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) std::_Exit(5);  // the worker died before prctl took effect
    // Stopping is the worker's decision: Slurm (scancel, a time limit, preemption) and a terminal's
    // Ctrl-C signal every process of the task or group at once, and a child that died of that signal
    // first would read as a failed attempt. The worker kills the child itself when it stops (and the
    // child dies with the worker, PR_SET_PDEATHSIG).
    signal(SIGTERM, SIG_IGN);
    signal(SIGINT, SIG_IGN);
    signal(SIGHUP, SIG_IGN);
    child_main(claim, ops, ctx);
  }

  using clock = std::chrono::steady_clock;
  const auto start = clock::now();
  auto last_beat = start;
  const auto kill_child = [&] {
    kill(pid, SIGKILL);
    int st = 0;
    waitpid(pid, &st, 0);
  };
  const auto stopped = [] { return AttemptOutcome{AttemptOutcome::Kind::stopped, {}, "worker stopped", std::nullopt}; };
  while (true) {
    int status = 0;
    const pid_t r = waitpid(pid, &status, WNOHANG);
    if (r == pid) {
      // A child killed by a signal while the worker is being stopped (the same scancel, time limit or
      // preemption reached both) is handed back, never counted as a failed attempt. A stop signal
      // meant for the whole task reaches the worker's handler within moments of the child's death.
      if (WIFSIGNALED(status)) {
        const int sig = WTERMSIG(status);
        if (sig == SIGTERM || sig == SIGINT || sig == SIGHUP) {
          const auto until = clock::now() + std::chrono::seconds(2);
          while (!g_stop && clock::now() < until) sleep_s(0.01);
        }
        if (g_stop) return stopped();
      }
      return reap_status(status, out_dir);  // a child that exited on its own: its own outcome
    }
    if (g_stop) {
      kill_child();
      return stopped();
    }
    const auto now = clock::now();
    const double elapsed = std::chrono::duration<double>(now - start).count();
    if (elapsed > claim.timeout_s) {
      kill_child();
      std::ostringstream msg;
      msg << "timed out after " << claim.timeout_s << " s (killed)";
      return {AttemptOutcome::Kind::failed, {}, msg.str(), 128 + SIGKILL};
    }
    if (std::chrono::duration<double>(now - last_beat).count() >= claim.lease_s / 3.0) {
      last_beat = now;
      try {
        if (!queue.heartbeat(claim, claim.lease_s)) {
          // Taken over after an expiry, or cancelled: the run is no longer ours.
          kill_child();
          return {AttemptOutcome::Kind::lease_lost, {}, "lease lost", std::nullopt};
        }
      } catch (const std::runtime_error& e) {  // unavailable or failed: recording the outcome decides
        std::cerr << "shpb worker: heartbeat failed (will retry): " << e.what() << "\n";
      }
    }
    sleep_s(0.01);
  }
}

int run_worker(RunQueue& queue, const DataDir& local, const SceneOps& ops, const WorkerOptions& options,
               std::ostream& log) {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);

  if (options.parent_pid > 0) {
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != options.parent_pid) {  // the coordinator died before prctl took effect
      log << "shpb worker: the coordinator (pid " << options.parent_pid << ") is gone; exiting\n";
      return 0;
    }
  }

  const std::string owner = options.owner.empty() ? "pid " + std::to_string(getpid()) : options.owner;
  const auto stop = [&](const std::string& why) {
    log << "shpb worker: stopping: " << why << "\n";
    return kWorkerQueueFailure;
  };
  // Gives a claim back after local trouble (not the run's fault); the queue may be broken too.
  const auto give_back = [&](const Claim& c) {
    try {
      queue.release(c);
    } catch (const std::exception& e) {
      log << "shpb worker: run " << c.run_id << ": claim not given back (" << e.what() << "); its lease will expire\n";
    }
  };
  int attempts = 0;
  int unavailable = 0;  // claims in a row that found the queue unavailable
  std::chrono::steady_clock::time_point unavailable_since;
  while (!g_stop) {
    if (options.parent_pid > 0 && getppid() != options.parent_pid) {
      log << "shpb worker: the coordinator (pid " << options.parent_pid << ") is gone; exiting\n";
      break;
    }
    std::optional<Claim> claim;
    try {
      claim = queue.claim(owner, options.lease_s);
      unavailable = 0;
    } catch (const QueueUnavailable& e) {
      const auto now = std::chrono::steady_clock::now();
      if (unavailable++ == 0) unavailable_since = now;
      const double for_s = std::chrono::duration<double>(now - unavailable_since).count();
      if (options.unavailable_limit_s > 0 && for_s >= options.unavailable_limit_s) {
        std::ostringstream why;
        why << "the queue has been unavailable for " << std::lround(for_s) << " s (" << unavailable
            << " claims in a row): " << e.what();
        return stop(why.str());
      }
      const double pause = std::min(5.0, options.poll_s * std::pow(2.0, std::min(unavailable - 1, 10)));
      log << "shpb worker: claim failed (will retry in " << pause << " s): " << e.what() << "\n";
      sleep_s(pause);
      continue;
    } catch (const QueueFailure& e) {
      return stop(e.what());
    }
    if (!claim) {
      try {
        if (options.exit_when_idle && !queue.has_unfinished()) break;
      } catch (const QueueUnavailable&) {
      } catch (const QueueFailure& e) {
        return stop(e.what());
      }
      sleep_s(options.poll_s);
      continue;
    }
    const fs::path out_dir = local.tmp_dir() / (claim->hash + "-" + claim->token);
    std::error_code ec;
    fs::remove_all(out_dir, ec);
    fs::create_directories(out_dir, ec);
    if (ec) {
      give_back(*claim);
      return stop("cannot make the attempt folder " + out_dir.string() + ": " + ec.message() +
                  " (is the disk holding " + local.root().string() + " full or read-only?)");
    }
    AttemptOutcome o = run_attempt(queue, *claim, ops, out_dir, local, run_threads(*claim, options));
    if (o.kind == AttemptOutcome::Kind::ok) {
      // A result the store would refuse is the run's failure (the solver wrote a bad value), not done.
      if (const auto problems = check_result(ops.results, o.result, claim->kind); !problems.empty()) {
        o.kind = AttemptOutcome::Kind::failed;
        o.error = "result refused: " + describe(problems);
      }
    }
    if (o.kind == AttemptOutcome::Kind::failed && disk_full(local.root(), o.error)) {
      fs::remove_all(out_dir, ec);  // may free what the attempt wrote
      give_back(*claim);
      return stop("run " + std::to_string(claim->run_id) + " attempt " + std::to_string(claim->attempt) +
                  " failed while the disk holding " + local.root().string() + " is full (" + o.error +
                  "): free space and start again");
    }
    try {
      switch (o.kind) {
        case AttemptOutcome::Kind::ok:
          try {
            if (!queue.complete(*claim, o.result, out_dir / "run.h5"))
              log << "shpb worker: run " << claim->run_id << " attempt " << claim->attempt
                  << ": result refused (lease taken over or run cancelled)\n";
          } catch (const ResultRefused& e) {  // the queue's schema check (a remote server's): a failed attempt
            log << "shpb worker: run " << claim->run_id << " attempt " << claim->attempt << " failed: " << e.what()
                << "\n";
            if (!queue.fail(*claim, e.what(), std::nullopt))
              log << "shpb worker: run " << claim->run_id << ": failure not recorded (lease no longer ours)\n";
          }
          break;
        case AttemptOutcome::Kind::failed:
          log << "shpb worker: run " << claim->run_id << " attempt " << claim->attempt << " failed: " << o.error
              << "\n";
          if (!queue.fail(*claim, o.error, o.exit_status))
            log << "shpb worker: run " << claim->run_id << ": failure not recorded (lease no longer ours)\n";
          break;
        case AttemptOutcome::Kind::lease_lost:
          log << "shpb worker: run " << claim->run_id << " attempt " << claim->attempt
              << ": lease lost, child stopped\n";
          break;
        case AttemptOutcome::Kind::stopped:
          queue.release(*claim);
          break;
      }
    } catch (const QueueUnavailable& e) {
      log << "shpb worker: run " << claim->run_id << " attempt " << claim->attempt
          << ": outcome not recorded, queue unavailable (the lease will expire and the run be requeued): " << e.what()
          << "\n";
    } catch (const QueueFailure& e) {
      fs::remove_all(out_dir, ec);
      return stop("run " + std::to_string(claim->run_id) + " attempt " + std::to_string(claim->attempt) +
                  ": outcome not recorded: " + e.what());
    }
    fs::remove_all(out_dir, ec);
    if (options.max_runs > 0 && ++attempts >= options.max_runs) break;
  }
  return 0;
}

}  // namespace shpb::runner
