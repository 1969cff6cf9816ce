// runner/sqlite_db: the one RAII wrapper around SQLite used by the study store.
//
// Owns: a connection (Db) and prepared statements (Stmt). Opening a Db always sets WAL journal mode,
// a busy timeout (so a writer waits for the lock instead of surfacing SQLITE_BUSY), foreign keys on and
// synchronous=NORMAL (durable in WAL at transaction boundaries).
// Transactions: Tx runs BEGIN IMMEDIATE (the write lock is taken up front, so two claimers never both
// read the same queued row and then race to update it); it rolls back unless commit() was called.
// Errors: every failing SQLite call throws DbError with the SQL text and SQLite's message. transient()
// tells the two kinds apart: a lock held by another connection (BUSY, LOCKED: wait and try again) and
// everything else (a full or read-only disk, a damaged file, an I/O error: trying again does not help).
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>

struct sqlite3;
struct sqlite3_stmt;

namespace shpb::runner {

class DbError : public std::runtime_error {
 public:
  DbError(const std::string& what, int code) : std::runtime_error(what), code_(code) {}
  int code() const { return code_; }
  bool transient() const;

 private:
  int code_;
};

// What to do about a permanent SQLite error of the study database at `file` (one sentence).
std::string db_error_advice(int code, const std::filesystem::path& file);

class Stmt;

class Db {
 public:
  explicit Db(const std::filesystem::path& file, int busy_timeout_ms = 30000);
  ~Db();
  Db(const Db&) = delete;
  Db& operator=(const Db&) = delete;

  void exec(const std::string& sql);  // one or more statements, no parameters
  Stmt prepare(const std::string& sql);
  int64_t last_insert_id() const;
  int changes() const;
  int user_version();
  sqlite3* handle() { return db_; }

 private:
  sqlite3* db_ = nullptr;
};

// A prepared statement. bind() is 1-based like SQLite; step() returns true while a row is available.
class Stmt {
 public:
  Stmt(sqlite3* db, const std::string& sql);
  ~Stmt();
  Stmt(Stmt&& other) noexcept;
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;

  Stmt& bind(int i, int64_t v);
  Stmt& bind(int i, int v) { return bind(i, static_cast<int64_t>(v)); }
  Stmt& bind(int i, double v);  // non-finite values are stored as NULL
  Stmt& bind(int i, const std::string& v);
  Stmt& bind(int i, const char* v) { return bind(i, std::string(v)); }
  Stmt& bind_null(int i);
  Stmt& bind(int i, const std::optional<double>& v) { return v ? bind(i, *v) : bind_null(i); }

  bool step();
  void run() {
    while (step()) {}
  }  // execute to completion
  void reset();

  bool is_null(int col) const;
  int64_t int64(int col) const;
  double real(int col) const;  // NULL reads as NaN
  std::optional<double> opt_real(int col) const;
  std::string text(int col) const;  // NULL reads as ""

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
  std::string sql_;
};

class Tx {
 public:
  explicit Tx(Db& db);  // BEGIN IMMEDIATE
  ~Tx();
  void commit();
  Tx(const Tx&) = delete;
  Tx& operator=(const Tx&) = delete;

 private:
  Db& db_;
  bool done_ = false;
};

}  // namespace shpb::runner
