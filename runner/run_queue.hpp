// runner/run_queue: the queue protocol a worker talks to, whatever holds the queue.
//
// A worker claims one run at a time and holds it under a lease: it heartbeats within the lease, then
// completes it (the result JSON and the attempt's HDF5 file), fails it (the error and the child's exit
// status; the queue decides between retry and parking), or releases it (shutting down; the attempt is
// not counted). Every call after claim carries the claim's lease token; a call whose token is no longer
// current (the lease expired and the run was claimed again, or the study was cancelled) is refused and
// returns false, so a worker that lost its lease can never overwrite a newer result. Tokens are random
// (not a counter), so a worker holding one run cannot name the token of another.
// Implementations: SqliteQueue (runner/sqlite_queue.hpp, the embedded store); an HTTP client of
// `shpb serve` fits the same interface. Implementations throw QueueUnavailable for transient trouble
// (a locked database, a lost connection): the worker logs it and tries again; and QueueFailure for
// trouble that trying again does not cure (a full or read-only disk, a damaged database): the worker
// stops with the reason.
// Times are seconds; lease lengths are granted by the queue (Claim::lease_s).
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "runner/result_schema.hpp"

namespace shpb::runner {

// The longest lease a queue grants (the HTTP queue refuses longer ones; `shpb slurm` and
// `shpb worker --server` check it before they start).
constexpr double kMaxLease_s = 3600;

struct Claim {
  int64_t run_id = 0;
  std::string token;  // the lease token: 32 random hex digits (128 bits), new at every claim, valid on this run only
  int attempt = 0;    // 1 for the first claim of a run
  std::string hash;
  nlohmann::json scene;  // resolved
  double timeout_s = 0;
  double lease_s = 0;               // granted; heartbeat well within it
  double static_strength_MPa = 0;   // NaN when the reference is not done
  RunKind kind = RunKind::unknown;  // which strength its result must report (check_result)
  // Runs still queued once this one was claimed (-1: the queue does not say). 0: nothing waits for
  // a worker, so this run may take the cores that the other workers leave idle (WorkerOptions::tail_threads).
  int64_t queued_after = -1;
  // The largest HDF5 file the queue takes with the result (bytes; -1: it does not say). The HTTP
  // queue's server refuses a larger upload (413) before reading it, so a worker does not send one.
  int64_t max_upload_bytes = -1;
};

class QueueUnavailable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class QueueFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// complete() of a result that check_result (runner/result_schema.hpp) refuses: nothing was stored, the
// lease is still held; the worker records the attempt as failed with this reason.
class ResultRefused : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

class RunQueue {
 public:
  virtual ~RunQueue() = default;
  // The oldest queued run, leased to `owner` for about lease_s; nothing when none is queued.
  virtual std::optional<Claim> claim(const std::string& owner, double lease_s) = 0;
  // Extends the lease by lease_s from now. False: the lease is no longer ours.
  virtual bool heartbeat(const Claim& c, double lease_s) = 0;
  // Records a successful attempt; h5 (the attempt's HDF5 file; "" or absent = none) is taken over.
  // Throws ResultRefused, storing nothing, when the result does not pass the result schema.
  virtual bool complete(const Claim& c, const nlohmann::json& result, const std::filesystem::path& h5) = 0;
  // Records a failed attempt: queued again while attempts remain, else parked failed with the error.
  virtual bool fail(const Claim& c, const std::string& error, std::optional<int> exit_status) = 0;
  // Gives the run back without counting the attempt.
  virtual bool release(const Claim& c) = 0;
  // Some run is queued or running (a worker started with exit_when_idle stops when not).
  virtual bool has_unfinished() = 0;
};

}  // namespace shpb::runner
