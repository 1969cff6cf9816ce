// runner/sqlite_db: see sqlite_db.hpp.
#include "runner/sqlite_db.hpp"

#include <sqlite3.h>

#include <chrono>
#include <cmath>
#include <thread>

namespace shpb::runner {

namespace {
[[noreturn]] void fail(sqlite3* db, int rc, const std::string& sql) {
  throw DbError("sqlite: " + std::string(db ? sqlite3_errmsg(db) : sqlite3_errstr(rc)) + " (in: " + sql + ")", rc);
}
}  // namespace

bool DbError::transient() const {
  const int primary = code_ & 0xff;
  return primary == SQLITE_BUSY || primary == SQLITE_LOCKED;
}

std::string db_error_advice(int code, const std::filesystem::path& file) {
  const std::string dir = file.parent_path().string();
  switch (code & 0xff) {
    case SQLITE_FULL:
      return "the disk holding " + dir + " is full: free space there and start again";
    case SQLITE_READONLY:
      return "the data folder " + dir + " is read-only (mount or permissions): make it writable or use another --data";
    case SQLITE_CANTOPEN:
    case SQLITE_PERM:
    case SQLITE_AUTH:
      return "cannot open " + file.string() + " for writing (folder removed, read-only or no permission): check " + dir;
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      return file.string() +
             " is damaged or not an shpb database: restore it from a backup, or move it away to "
             "start a new store (the run files in " +
             dir + "/runs are kept)";
    case SQLITE_IOERR:
      return "the disk holding " + dir + " failed a read or write (full, removed or failing): check it and start again";
    default:
      return "check the data folder " + dir;
  }
}

Db::Db(const std::filesystem::path& file, int busy_timeout_ms) {
  const int rc =
      sqlite3_open_v2(file.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
    sqlite3_close(db_);
    db_ = nullptr;
    throw DbError("cannot open " + file.string() + ": " + msg, rc);
  }
  sqlite3_busy_timeout(db_, busy_timeout_ms);
  // Switching to WAL needs a moment of exclusive access; with many processes opening at once it can
  // report busy even with the timeout set, so retry a few times.
  for (int i = 0;; ++i) {
    try {
      exec("PRAGMA journal_mode=WAL");
      break;
    } catch (const DbError& e) {
      if (i > 50 || (e.code() != SQLITE_BUSY && e.code() != SQLITE_LOCKED)) throw;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  exec("PRAGMA foreign_keys=ON; PRAGMA synchronous=NORMAL");
}

Db::~Db() { sqlite3_close_v2(db_); }

void Db::exec(const std::string& sql) {
  char* msg = nullptr;
  const int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &msg);
  if (rc != SQLITE_OK) {
    const std::string text = msg ? msg : sqlite3_errstr(rc);
    sqlite3_free(msg);
    throw DbError("sqlite: " + text + " (in: " + sql + ")", rc);
  }
}

Stmt Db::prepare(const std::string& sql) { return Stmt(db_, sql); }
int64_t Db::last_insert_id() const { return sqlite3_last_insert_rowid(db_); }
int Db::changes() const { return sqlite3_changes(db_); }
int Db::user_version() {
  auto s = prepare("PRAGMA user_version");
  s.step();
  return static_cast<int>(s.int64(0));
}

Stmt::Stmt(sqlite3* db, const std::string& sql) : db_(db), sql_(sql) {
  const int rc = sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt_, nullptr);
  if (rc != SQLITE_OK) fail(db, rc, sql);
}
Stmt::~Stmt() { sqlite3_finalize(stmt_); }
Stmt::Stmt(Stmt&& o) noexcept : db_(o.db_), stmt_(o.stmt_), sql_(std::move(o.sql_)) { o.stmt_ = nullptr; }

Stmt& Stmt::bind(int i, int64_t v) {
  if (int rc = sqlite3_bind_int64(stmt_, i, v); rc != SQLITE_OK) fail(db_, rc, sql_);
  return *this;
}
Stmt& Stmt::bind(int i, double v) {
  if (!std::isfinite(v)) return bind_null(i);
  if (int rc = sqlite3_bind_double(stmt_, i, v); rc != SQLITE_OK) fail(db_, rc, sql_);
  return *this;
}
Stmt& Stmt::bind(int i, const std::string& v) {
  if (int rc = sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT); rc != SQLITE_OK)
    fail(db_, rc, sql_);
  return *this;
}
Stmt& Stmt::bind_null(int i) {
  if (int rc = sqlite3_bind_null(stmt_, i); rc != SQLITE_OK) fail(db_, rc, sql_);
  return *this;
}

bool Stmt::step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  fail(db_, rc, sql_);
}
void Stmt::reset() {
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
}

bool Stmt::is_null(int col) const { return sqlite3_column_type(stmt_, col) == SQLITE_NULL; }
int64_t Stmt::int64(int col) const { return sqlite3_column_int64(stmt_, col); }
double Stmt::real(int col) const { return is_null(col) ? std::nan("") : sqlite3_column_double(stmt_, col); }
std::optional<double> Stmt::opt_real(int col) const {
  if (is_null(col)) return std::nullopt;
  return sqlite3_column_double(stmt_, col);
}
std::string Stmt::text(int col) const {
  const auto* p = sqlite3_column_text(stmt_, col);
  return p ? std::string(reinterpret_cast<const char*>(p), static_cast<size_t>(sqlite3_column_bytes(stmt_, col)))
           : std::string();
}

Tx::Tx(Db& db) : db_(db) { db_.exec("BEGIN IMMEDIATE"); }
Tx::~Tx() {
  if (!done_) {
    try {
      db_.exec("ROLLBACK");
    } catch (...) {}
  }
}
void Tx::commit() {
  db_.exec("COMMIT");
  done_ = true;
}

}  // namespace shpb::runner
