// runner/sqlite_queue: the RunQueue of the embedded store, on the study database's run table.
//
// A claim is one BEGIN IMMEDIATE transaction: requeue expired leases, pick the oldest queued run, mark
// it running with attempts+1, lease_token+1 (the claim count) and a fresh lease_key (new_lease_token():
// 128 random bits, the Claim's token), read its static reference's strength if done. An
// expired lease returns a running run to queued, or parks it failed when its attempts are spent.
// heartbeat/complete/fail/release only succeed with the current token of that very run while it is
// running: a token is never valid on another run or on a later claim of the same run.
// complete() copies the key numbers named by the ResultSchema out of the result JSON into the run's
// columns and renames the attempt's HDF5 file to DataDir::h5_path(hash), under the write lock; a result
// check_result() refuses throws ResultRefused before anything is stored.
// held() reads the current lease of a run for callers that only have its id and token.
// SQLite errors leave as QueueUnavailable when a lock is held elsewhere (the worker retries) and as
// QueueFailure otherwise (full, read-only, damaged: the worker stops); the Db is the caller's.
#pragma once

#include <optional>
#include <string>

#include "runner/data_dir.hpp"
#include "runner/result_schema.hpp"
#include "runner/run_queue.hpp"
#include "runner/sqlite_db.hpp"

namespace shpb::runner {

// 32 lowercase hex digits from getrandom(2) (else /dev/urandom).
std::string new_lease_token();
// The form new_lease_token() writes (what a client may send as a token at all).
bool looks_like_lease_token(const std::string& s);

class SqliteQueue : public RunQueue {
 public:
  // Throws std::invalid_argument when check_result_schema(schema) finds errors.
  SqliteQueue(Db& db, const DataDir& files, ResultSchema schema);

  std::optional<Claim> claim(const std::string& owner, double lease_s) override;
  bool heartbeat(const Claim& c, double lease_s) override;
  bool complete(const Claim& c, const nlohmann::json& result, const std::filesystem::path& h5) override;
  bool fail(const Claim& c, const std::string& error, std::optional<int> exit_status) override;
  bool release(const Claim& c) override;
  bool has_unfinished() override;

  int requeue_expired();
  const ResultSchema& schema() const { return schema_; }
  // The claim (run_id, token, attempt, hash) while the run is running under exactly this token; nothing
  // once the lease was taken over, the run finished or was cancelled. The HTTP queue's server side
  // (api/queue_handlers.cpp) rebuilds a worker's Claim from it, so a worker never names the hash.
  std::optional<Claim> held(int64_t run_id, const std::string& token);

 private:
  int requeue_expired_locked(double now);
  Db& db_;
  const DataDir& files_;
  ResultSchema schema_;
};

}  // namespace shpb::runner
