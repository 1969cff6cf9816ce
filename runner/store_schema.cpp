// runner/store_schema: see store_schema.hpp.
#include "runner/store_schema.hpp"

#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <stdexcept>
#include <string>

namespace shpb::runner {

double now_s() { return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count(); }

namespace {

const char* const kSchemaV1 = R"sql(
CREATE TABLE study (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL,
  spec TEXT NOT NULL,
  created_at REAL NOT NULL,
  cancelled INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE run (
  id INTEGER PRIMARY KEY,
  hash TEXT NOT NULL UNIQUE,
  kind TEXT NOT NULL CHECK (kind IN ('dynamic', 'static')),
  scene TEXT NOT NULL,
  state TEXT NOT NULL DEFAULT 'queued' CHECK (state IN ('queued', 'running', 'done', 'failed', 'cancelled')),
  attempts INTEGER NOT NULL DEFAULT 0,
  max_attempts INTEGER NOT NULL,
  timeout_s REAL NOT NULL,
  lease_token INTEGER NOT NULL DEFAULT 0,
  lease_owner TEXT,
  lease_expires REAL,
  error TEXT,
  exit_status INTEGER,
  result TEXT,
  dynamic_strength_MPa REAL,
  peak_stress_MPa REAL,
  strain_rate_1_per_s REAL,
  strain_rate_2_per_s REAL,
  strain_rate_3_per_s REAL,
  loading_rate_GPa_per_s REAL,
  equilibrium_error REAL,
  equilibrium_ok INTEGER,
  wall_s REAL,
  energy_error REAL,
  h5_path TEXT,
  created_at REAL NOT NULL,
  started_at REAL,
  finished_at REAL
);
CREATE INDEX run_state ON run(state);
CREATE TABLE study_run (
  study_id INTEGER NOT NULL REFERENCES study(id) ON DELETE CASCADE,
  position INTEGER NOT NULL,
  run_id INTEGER NOT NULL REFERENCES run(id),
  role TEXT NOT NULL CHECK (role IN ('run', 'static')),
  static_run_id INTEGER REFERENCES run(id),
  labels TEXT,
  PRIMARY KEY (study_id, position)
);
CREATE INDEX study_run_run ON study_run(run_id);
)sql";

// Version 2: the lease token is a random secret (lease_key), not the claim counter lease_token, so that
// the token of one run or claim is never valid on another. Running runs of an older store hold no key:
// their workers' calls are refused and their leases expire into the queue as usual.
const char* const kSchemaV2 = R"sql(
ALTER TABLE run ADD COLUMN lease_key TEXT;
)sql";

}  // namespace

namespace {

namespace fs = std::filesystem;

std::unique_ptr<Db> open_and_migrate(const fs::path& file) {
  auto db = std::make_unique<Db>(file);
  if (db->user_version() == kSchemaVersion) return db;
  Tx tx(*db);
  const int v = db->user_version();  // re-read under the write lock: another process may have migrated
  if (v == kSchemaVersion) return db;
  if (v > kSchemaVersion)
    throw std::runtime_error("database " + file.string() + " has schema version " + std::to_string(v) +
                             ", newer than this shpb understands (" + std::to_string(kSchemaVersion) + ")");
  if (v == 0) db->exec(kSchemaV1);
  if (v <= 1) db->exec(kSchemaV2);
  db->exec("PRAGMA user_version=" + std::to_string(kSchemaVersion));
  tx.commit();
  return db;
}

size_t count_entries(const fs::path& dir) {
  std::error_code ec;
  size_t n = 0;
  for (auto it = fs::directory_iterator(dir, ec); !ec && it != fs::directory_iterator(); it.increment(ec)) ++n;
  return n;
}

// A new database is built beside the final name and linked into place, so that shpb.sqlite is never
// an empty file of its own making: an empty one is then always damage (a copy cut short, a full disk)
// and is refused instead of being read as an empty store. link() fails when another process won the
// race; its database is the one used.
void create_store_db(const fs::path& file) {
  fs::path tmp = file;
  tmp += ".new-" + std::to_string(::getpid()) + "-" +
         std::to_string(std::chrono::steady_clock::now().time_since_epoch().count());
  const auto remove_tmp = [&] {
    std::error_code ec;
    for (const char* suffix : {"", "-wal", "-shm", "-journal"}) fs::remove(fs::path(tmp.string() + suffix), ec);
  };
  try {
    open_and_migrate(tmp);  // closed at once: the last close checkpoints the WAL into the file
  } catch (...) {
    remove_tmp();
    throw;
  }
  if (::link(tmp.c_str(), file.c_str()) != 0 && errno != EEXIST) {
    std::error_code ec;
    if (!fs::exists(file, ec)) fs::rename(tmp, file);  // a file system without hard links
  }
  remove_tmp();
}

}  // namespace

std::unique_ptr<Db> open_store_db(const fs::path& file) {
  const fs::path runs = file.parent_path() / "runs";
  std::error_code ec;
  const bool present = fs::exists(file, ec);
  if (present && fs::is_regular_file(file, ec) && fs::file_size(file, ec) == 0 && !ec)
    throw std::runtime_error("the study database " + file.string() +
                             " is empty (0 bytes): it is damaged (a copy cut short, a full disk?); restore it from a "
                             "backup, or move it away to start a new store (" +
                             std::to_string(count_entries(runs)) + " run files in " + runs.string() +
                             " are kept but no longer listed)");
  try {
    if (!present) {
      if (const size_t n = count_entries(runs); n > 0)
        throw std::runtime_error("the study database " + file.string() + " is missing but " + runs.string() +
                                 " holds " + std::to_string(n) +
                                 " run files: restore shpb.sqlite from a backup, or move runs/ away to start a new "
                                 "store in this folder");
      create_store_db(file);
    }
    return open_and_migrate(file);
  } catch (const DbError& e) {
    if (e.transient()) throw;
    throw std::runtime_error("cannot use the study database " + file.string() + ": " + e.what() + "; " +
                             db_error_advice(e.code(), file));
  }
}

}  // namespace shpb::runner
