// runner/worker: one worker process's loop, and the isolation of each attempt in a forked child.
//
// Loop: claim a run from a RunQueue (runner/run_queue.hpp; which queue, SQLite or remote, is the
// caller's choice), fork a child that calls SceneOps::compute into a fresh attempt folder
// LOCAL/tmp/HASH-TOKEN, and while it runs heartbeat the lease every lease_s/3 and enforce the run's
// timeout. Then record: complete (the result and the attempt's run.h5, token-checked by the queue),
// fail (requeue or park), or nothing when the lease was lost (someone else owns the run now).
// The child is the blast wall: abort, segfault, exception, a non-finite number in the result or a hang
// end the child only. The child dies with the worker (PR_SET_PDEATHSIG), so a kill -9 of the worker
// leaves no orphan computing. The child never touches the queue.
// SIGTERM/SIGINT: the worker kills its child, gives the claim back (not counted) and exits 0. The
// child ignores SIGTERM, SIGINT and SIGHUP (Slurm's scancel, time limit and preemption signal every
// process of a task at once, a terminal's Ctrl-C the whole group), and a child that still died of one
// of those while the worker is being stopped (within 2 s of its death) is handed back too, never
// counted as a failed attempt.
// A result that check_result (runner/result_schema.hpp) refuses is a failed attempt naming the field,
// as is a ResultRefused from the queue's complete.
// A queue that stays unavailable while an outcome is recorded (QueueUnavailable from complete, fail or
// release) costs that attempt only: the worker logs it and goes on; the lease expires and the run is
// requeued. A claim that finds the queue unavailable is tried again with a growing pause (poll_s
// doubling up to 5 s), for at most unavailable_limit_s in a row when that is set.
// Permanent trouble ends the worker with kWorkerQueueFailure and the reason on the log: QueueFailure
// from any queue call (a full, read-only or damaged store), an attempt folder that cannot be made, an
// attempt that failed while the local disk is full (its claim is given back, not counted: the run is
// not at fault), or unavailable_limit_s spent.
// parent_pid: the coordinator that started this worker (`study run`, `serve`); the worker asks for
// SIGTERM when it dies (PR_SET_PDEATHSIG) and exits at once if it is already gone, so a kill -9 of the
// coordinator leaves no worker behind.
#pragma once

#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "runner/scene_ops.hpp"
#include "runner/data_dir.hpp"
#include "runner/run_queue.hpp"

namespace shpb::runner {

// The exit status of a worker stopped by permanent queue or disk trouble (the pool does not restart it
// at once: another worker would meet the same trouble).
constexpr int kWorkerQueueFailure = 3;

struct WorkerOptions {
  double lease_s = 30.0;           // asked for at each claim (the queue grants Claim::lease_s)
  double poll_s = 0.5;             // sleep between empty claims
  bool exit_when_idle = false;     // exit when nothing is queued or running anywhere
  int max_runs = -1;               // exit after this many attempts (-1: no limit)
  std::string owner;               // lease owner shown by `study status` ("" = "pid N")
  double unavailable_limit_s = 0;  // stop after the queue was unavailable this long in a row (0: never)
  int parent_pid = 0;              // the coordinator's pid (0: none; see above)
  // Threads for a run claimed when no other run is queued (Claim::queued_after == 0): the end of a
  // study, where the other workers finish their last runs and then idle, a single run, and each
  // small iteration of a fit. Every other run takes one thread: the workers fill the cores.
  int tail_threads = 1;
};

struct AttemptOutcome {
  enum class Kind { ok, failed, lease_lost, stopped } kind = Kind::failed;
  nlohmann::json result;
  std::string error;
  std::optional<int> exit_status;
};

// Runs one claimed attempt in a child process. Exposed for tests.
AttemptOutcome run_attempt(RunQueue& queue, const Claim& claim, const SceneOps& ops,
                           const std::filesystem::path& out_dir, const DataDir& local, int threads = 1);

// The threads a worker gives the run it claimed: tail_threads when nothing else is queued, else 1.
int run_threads(const Claim& claim, const WorkerOptions& options);

// The whole worker: returns the process exit code.
// `local` holds the attempt folders and the packing cache.
int run_worker(RunQueue& queue, const DataDir& local, const SceneOps& ops, const WorkerOptions& options,
               std::ostream& log);

// The first non-finite number in a JSON document, as a JSON pointer ("" when all are finite).
std::optional<std::string> find_non_finite(const nlohmann::json& j, const std::string& path = "");

}  // namespace shpb::runner
