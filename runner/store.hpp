// runner/store: the study database (SQLite, one file `shpb.sqlite` in the data folder) and the run queue.
//
// Owns: the schema (versioned by PRAGMA user_version), studies, runs and their results, the HDF5 files
// under DATA/runs/, the temporary attempt folders under DATA/tmp/.
// Tables:
//   study(id, name, spec, created_at, cancelled)
//   run(id, hash UNIQUE, kind 'dynamic'|'static', scene, state, attempts, max_attempts, timeout_s,
//       lease_token, lease_owner, lease_expires, error, exit_status, result, key numbers, h5_path, times)
//   study_run(study_id, position, run_id, role 'run'|'static', static_run_id, labels)
// A run is keyed by its hash (resolved scene + solver version), so a run shared by several studies, or a
// study submitted twice, is computed once: study_run only links.
// Run states: queued -> running -> done | failed (attempts capped) | cancelled. An expired lease returns a
// running run to queued (or parks it failed when its attempts are spent). Every claim increments
// lease_token; heartbeat/complete/fail only succeed with the current token while the run is running,
// so a worker that lost its lease (paused, partitioned, cancelled) can never overwrite a newer result.
// All writes that must be atomic are one BEGIN IMMEDIATE transaction (Tx).
// Times are wall-clock seconds since the epoch (shared between processes).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "runner/sqlite_db.hpp"
#include "runner/study.hpp"

namespace shpb::runner {

constexpr int kSchemaVersion = 1;

double now_s();

// DATA folder: --data DIR wins, then $SHPB_DATA, then ./data.
std::filesystem::path resolve_data_dir(const std::string& flag_value);

struct SubmitResult {
  int64_t study_id = 0;
  int runs = 0;        // distinct runs linked (including static references)
  int new_runs = 0;    // runs that did not exist before
  int requeued = 0;    // existing cancelled runs queued again
};

struct Claim {
  int64_t run_id = 0;
  int64_t token = 0;
  int attempt = 0;
  std::string hash;
  nlohmann::json scene;
  double timeout_s = 0;
  double static_strength_MPa = 0;  // NaN when the reference is not done
};

struct TableRow {
  int64_t position = 0;
  int64_t run_id = 0;
  std::string state;
  std::string error;
  nlohmann::json labels;
  std::string kind;
  std::optional<double> dynamic_strength_MPa, static_strength_MPa, strain_rate_1, strain_rate_2, strain_rate_3,
      loading_rate_GPa_per_s, equilibrium_error, wall_s, energy_error;
  std::optional<bool> equilibrium_ok;
  std::string static_state;  // "" when the run has no reference
};

class Store {
 public:
  explicit Store(const std::filesystem::path& data_dir);

  const std::filesystem::path& data_dir() const { return data_dir_; }
  std::filesystem::path db_path() const { return data_dir_ / "shpb.sqlite"; }
  std::filesystem::path h5_path(const std::string& hash) const { return data_dir_ / "runs" / (hash + ".h5"); }
  std::filesystem::path tmp_dir() const { return data_dir_ / "tmp"; }
  std::filesystem::path packing_cache() const { return data_dir_ / "packings"; }

  SubmitResult submit(const StudyPlan& plan);

  // Requeues expired leases, then takes the oldest queued run (or nothing).
  std::optional<Claim> claim(const std::string& owner, double lease_s);
  bool heartbeat(const Claim& c, double lease_s);
  // Records a successful attempt; moves tmp_h5 (if it exists) to h5_path(hash). False: refused (stale).
  bool complete(const Claim& c, const nlohmann::json& result, const std::filesystem::path& tmp_h5);
  // Records a failed attempt: back to queued while attempts < max_attempts, else parked failed.
  bool fail_attempt(const Claim& c, const std::string& error, std::optional<int> exit_status);
  // Gives a claim back without counting the attempt (worker shutting down).
  bool release(const Claim& c);
  int requeue_expired();

  // Cancels the study; its queued and running runs not shared with a live study become cancelled.
  std::optional<int> cancel_study(int64_t id);

  bool study_exists(int64_t id);
  std::optional<nlohmann::json> study_status(int64_t id);
  nlohmann::json list_studies();
  std::optional<nlohmann::json> run_info(int64_t run_id);
  std::vector<TableRow> table_rows(int64_t study_id);
  bool any_unfinished();                      // queued or running runs exist
  std::string run_state(int64_t run_id);      // "" when absent
  Db& db() { return *db_; }

 private:
  void migrate();
  int requeue_expired_locked(double now);
  std::filesystem::path data_dir_;
  std::unique_ptr<Db> db_;
};

}  // namespace shpb::runner
