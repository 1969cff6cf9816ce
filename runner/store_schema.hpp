// runner/store_schema: the study database's tables and their migration (PRAGMA user_version).
//
// Tables (version 2):
//   study(id, name, spec, created_at, cancelled)
//   run(id, hash UNIQUE, kind 'dynamic'|'static', scene, state, attempts, max_attempts, timeout_s,
//       lease_token (claims so far), lease_key (the current claim's secret token), lease_owner, lease_expires,
//       error, exit_status, result, key numbers, h5_path, times)
//   study_run(study_id, position, run_id, role 'run'|'static', static_run_id, labels)
// The key numbers (dynamic_strength_MPa ... energy_error) are the runner's slots of a ResultSchema
// (runner/result_schema.hpp), copied out of the result JSON on completion so that tables are queries.
// Run states: queued -> running -> done | failed | cancelled (runner/sqlite_queue.hpp has the protocol).
// Times are wall-clock seconds since the epoch (shared between processes).
#pragma once

#include <filesystem>
#include <memory>

#include "runner/sqlite_db.hpp"

namespace shpb::runner {

constexpr int kSchemaVersion = 2;

double now_s();

// Opens the database file (creating it) and brings its schema to kSchemaVersion in one transaction;
// throws when the file has a newer schema than this shpb understands. A new database is created under a
// temporary name and linked into place, so an empty (0-byte) file is never one of ours: it is refused
// as damaged, as is a missing file while DATA/runs holds run files (they would be orphaned) and a file
// SQLite cannot read (not a database, corrupt). Every refusal names the file and what to do; a
// permanent SQLite error (read-only, full, cannot open) carries db_error_advice().
std::unique_ptr<Db> open_store_db(const std::filesystem::path& file);

}  // namespace shpb::runner
