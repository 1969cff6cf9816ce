// runner/store: see store.hpp.
#include "runner/store.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <system_error>

namespace shpb::runner {

using nlohmann::json;
namespace fs = std::filesystem;

double now_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

fs::path resolve_data_dir(const std::string& flag_value) {
  if (!flag_value.empty()) return flag_value;
  if (const char* env = std::getenv("SHPB_DATA"); env && *env) return env;
  return "data";
}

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

std::optional<double> num(const json& r, const char* key) {
  if (r.contains(key) && r[key].is_number()) {
    const double v = r[key].get<double>();
    if (std::isfinite(v)) return v;
  }
  return std::nullopt;
}

}  // namespace

Store::Store(const fs::path& data_dir) : data_dir_(data_dir) {
  fs::create_directories(data_dir_ / "runs");
  fs::create_directories(tmp_dir());
  fs::create_directories(packing_cache());
  db_ = std::make_unique<Db>(db_path());
  migrate();
}

void Store::migrate() {
  if (db_->user_version() == kSchemaVersion) return;
  Tx tx(*db_);
  const int v = db_->user_version();  // re-read under the write lock: another process may have migrated
  if (v == kSchemaVersion) return;
  if (v > kSchemaVersion)
    throw std::runtime_error("database " + db_path().string() + " has schema version " + std::to_string(v) +
                             ", newer than this shpb understands (" + std::to_string(kSchemaVersion) + ")");
  if (v == 0) db_->exec(kSchemaV1);
  db_->exec("PRAGMA user_version=" + std::to_string(kSchemaVersion));
  tx.commit();
}

SubmitResult Store::submit(const StudyPlan& plan) {
  SubmitResult res;
  const double t = now_s();
  Tx tx(*db_);
  db_->prepare("INSERT INTO study(name, spec, created_at) VALUES (?, ?, ?)")
      .bind(1, plan.name.empty() ? std::string("study") : plan.name)
      .bind(2, plan.spec.dump())
      .bind(3, t)
      .run();
  res.study_id = db_->last_insert_id();

  auto insert = db_->prepare(
      "INSERT INTO run(hash, kind, scene, max_attempts, timeout_s, created_at) VALUES (?, ?, ?, ?, ?, ?) "
      "ON CONFLICT(hash) DO NOTHING");
  auto find = db_->prepare("SELECT id, state FROM run WHERE hash = ?");
  auto requeue = db_->prepare(
      "UPDATE run SET state='queued', attempts=0, error=NULL, exit_status=NULL, lease_owner=NULL, "
      "lease_expires=NULL WHERE id=? AND state='cancelled'");
  const auto upsert = [&](const std::string& hash, const char* kind, const json& scene) -> int64_t {
    insert.reset();
    insert.bind(1, hash).bind(2, kind).bind(3, scene.dump()).bind(4, plan.max_attempts).bind(5, plan.timeout_s).bind(6, t);
    insert.run();
    if (db_->changes() == 1) {
      ++res.new_runs;
      return db_->last_insert_id();
    }
    find.reset();
    find.bind(1, hash);
    find.step();
    const int64_t id = find.int64(0);
    if (find.text(1) == "cancelled") {
      requeue.reset();
      requeue.bind(1, id).run();
      res.requeued += db_->changes();
    }
    return id;
  };

  std::vector<int64_t> static_ids;
  for (const auto& s : plan.statics) static_ids.push_back(upsert(s.hash, "static", s.scene));
  auto link = db_->prepare(
      "INSERT INTO study_run(study_id, position, run_id, role, static_run_id, labels) VALUES (?, ?, ?, ?, ?, ?)");
  int64_t position = 0;
  for (const auto& r : plan.runs) {
    const int64_t id = upsert(r.hash, r.static_index >= 0 ? "dynamic" : "static", r.scene);
    link.reset();
    link.bind(1, res.study_id).bind(2, position++).bind(3, id).bind(4, "run");
    if (r.static_index >= 0) link.bind(5, static_ids[static_cast<size_t>(r.static_index)]);
    else link.bind_null(5);
    link.bind(6, r.labels.dump()).run();
  }
  for (size_t i = 0; i < static_ids.size(); ++i) {
    link.reset();
    link.bind(1, res.study_id).bind(2, position++).bind(3, static_ids[i]).bind(4, "static").bind_null(5).bind_null(6).run();
  }
  auto count = db_->prepare("SELECT COUNT(DISTINCT run_id) FROM study_run WHERE study_id=?");
  count.bind(1, res.study_id);
  count.step();
  res.runs = static_cast<int>(count.int64(0));
  tx.commit();
  return res;
}

int Store::requeue_expired_locked(double now) {
  db_->prepare(
         "UPDATE run SET state='queued', lease_owner=NULL, lease_expires=NULL, "
         "error='lease expired on attempt ' || attempts || ' (worker lost)' "
         "WHERE state='running' AND lease_expires < ? AND attempts < max_attempts")
      .bind(1, now)
      .run();
  int n = db_->changes();
  db_->prepare(
         "UPDATE run SET state='failed', lease_owner=NULL, lease_expires=NULL, finished_at=?, "
         "error='lease expired on attempt ' || attempts || ' (worker lost); attempts exhausted' "
         "WHERE state='running' AND lease_expires < ? AND attempts >= max_attempts")
      .bind(1, now)
      .bind(2, now)
      .run();
  return n + db_->changes();
}

int Store::requeue_expired() {
  Tx tx(*db_);
  const int n = requeue_expired_locked(now_s());
  tx.commit();
  return n;
}

std::optional<Claim> Store::claim(const std::string& owner, double lease_s) {
  const double t = now_s();
  Tx tx(*db_);
  requeue_expired_locked(t);
  auto pick = db_->prepare("SELECT id, hash, scene, timeout_s FROM run WHERE state='queued' ORDER BY id LIMIT 1");
  if (!pick.step()) {
    tx.commit();
    return std::nullopt;
  }
  Claim c;
  c.run_id = pick.int64(0);
  c.hash = pick.text(1);
  c.scene = json::parse(pick.text(2));
  c.timeout_s = pick.real(3);
  db_->prepare(
         "UPDATE run SET state='running', attempts=attempts+1, lease_token=lease_token+1, lease_owner=?, "
         "lease_expires=?, started_at=? WHERE id=?")
      .bind(1, owner)
      .bind(2, t + lease_s)
      .bind(3, t)
      .bind(4, c.run_id)
      .run();
  auto back = db_->prepare("SELECT attempts, lease_token FROM run WHERE id=?");
  back.bind(1, c.run_id).step();
  c.attempt = static_cast<int>(back.int64(0));
  c.token = back.int64(1);
  auto ref = db_->prepare(
      "SELECT s.peak_stress_MPa FROM study_run sr JOIN run s ON s.id = sr.static_run_id "
      "WHERE sr.run_id=? AND s.state='done' AND s.peak_stress_MPa IS NOT NULL LIMIT 1");
  ref.bind(1, c.run_id);
  c.static_strength_MPa = ref.step() ? ref.real(0) : std::nan("");
  tx.commit();
  return c;
}

bool Store::heartbeat(const Claim& c, double lease_s) {
  auto s = db_->prepare("UPDATE run SET lease_expires=? WHERE id=? AND lease_token=? AND state='running'");
  s.bind(1, now_s() + lease_s).bind(2, c.run_id).bind(3, c.token).run();
  return db_->changes() == 1;
}

bool Store::complete(const Claim& c, const json& r, const fs::path& tmp_h5) {
  Tx tx(*db_);
  auto check = db_->prepare("SELECT 1 FROM run WHERE id=? AND lease_token=? AND state='running'");
  check.bind(1, c.run_id).bind(2, c.token);
  if (!check.step()) return false;  // stale: taken over, cancelled or already finished
  std::string h5;
  std::error_code ec;
  if (!tmp_h5.empty() && fs::exists(tmp_h5, ec)) {
    // Under the write lock and with a current token: no newer attempt can be renaming at the same time.
    fs::rename(tmp_h5, h5_path(c.hash));
    h5 = h5_path(c.hash).string();
  }
  auto s = db_->prepare(
      "UPDATE run SET state='done', result=?, error=NULL, exit_status=0, lease_owner=NULL, lease_expires=NULL, "
      "finished_at=?, h5_path=?, dynamic_strength_MPa=?, peak_stress_MPa=?, strain_rate_1_per_s=?, "
      "strain_rate_2_per_s=?, strain_rate_3_per_s=?, loading_rate_GPa_per_s=?, equilibrium_error=?, "
      "equilibrium_ok=?, wall_s=?, energy_error=? WHERE id=? AND lease_token=? AND state='running'");
  s.bind(1, r.dump()).bind(2, now_s());
  if (h5.empty()) s.bind_null(3);
  else s.bind(3, h5);
  s.bind(4, num(r, "dynamic_strength_MPa")).bind(5, num(r, "peak_stress_MPa")).bind(6, num(r, "strain_rate_1_per_s"));
  s.bind(7, num(r, "strain_rate_2_per_s")).bind(8, num(r, "strain_rate_3_per_s"));
  s.bind(9, num(r, "loading_rate_GPa_per_s")).bind(10, num(r, "equilibrium_error"));
  if (r.contains("equilibrium_ok") && r["equilibrium_ok"].is_boolean()) s.bind(11, r["equilibrium_ok"].get<bool>() ? 1 : 0);
  else s.bind_null(11);
  s.bind(12, num(r, "wall_s")).bind(13, num(r, "energy_error")).bind(14, c.run_id).bind(15, c.token);
  s.run();
  const bool ok = db_->changes() == 1;
  tx.commit();
  return ok;
}

bool Store::fail_attempt(const Claim& c, const std::string& error, std::optional<int> exit_status) {
  Tx tx(*db_);
  auto s = db_->prepare(
      "UPDATE run SET state = CASE WHEN attempts >= max_attempts THEN 'failed' ELSE 'queued' END, "
      "finished_at = CASE WHEN attempts >= max_attempts THEN ? ELSE NULL END, "
      "error=?, exit_status=?, lease_owner=NULL, lease_expires=NULL "
      "WHERE id=? AND lease_token=? AND state='running'");
  s.bind(1, now_s()).bind(2, "attempt " + std::to_string(c.attempt) + ": " + error);
  if (exit_status) s.bind(3, *exit_status);
  else s.bind_null(3);
  s.bind(4, c.run_id).bind(5, c.token).run();
  const bool ok = db_->changes() == 1;
  tx.commit();
  return ok;
}

bool Store::release(const Claim& c) {
  Tx tx(*db_);
  db_->prepare(
         "UPDATE run SET state='queued', attempts=attempts-1, lease_owner=NULL, lease_expires=NULL "
         "WHERE id=? AND lease_token=? AND state='running'")
      .bind(1, c.run_id)
      .bind(2, c.token)
      .run();
  const bool ok = db_->changes() == 1;
  tx.commit();
  return ok;
}

std::optional<int> Store::cancel_study(int64_t id) {
  Tx tx(*db_);
  auto s = db_->prepare("UPDATE study SET cancelled=1 WHERE id=?");
  s.bind(1, id).run();
  if (db_->changes() == 0) return std::nullopt;
  db_->prepare(
         "UPDATE run SET state='cancelled', lease_owner=NULL, lease_expires=NULL, finished_at=?, "
         "error='cancelled' WHERE state IN ('queued', 'running') "
         "AND id IN (SELECT run_id FROM study_run WHERE study_id=?) "
         "AND id NOT IN (SELECT sr.run_id FROM study_run sr JOIN study st ON st.id=sr.study_id "
         "               WHERE st.cancelled=0)")
      .bind(1, now_s())
      .bind(2, id)
      .run();
  const int n = db_->changes();
  tx.commit();
  return n;
}

bool Store::study_exists(int64_t id) {
  auto s = db_->prepare("SELECT 1 FROM study WHERE id=?");
  s.bind(1, id);
  return s.step();
}

std::optional<json> Store::study_status(int64_t id) {
  auto s = db_->prepare("SELECT name, created_at, cancelled FROM study WHERE id=?");
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  json j = {{"id", id}, {"name", s.text(0)}, {"created_at", s.real(1)}, {"cancelled", s.int64(2) != 0}};
  json counts = {{"queued", 0}, {"running", 0}, {"done", 0}, {"failed", 0}, {"cancelled", 0}};
  auto c = db_->prepare(
      "SELECT r.state, COUNT(*) FROM run r WHERE r.id IN (SELECT run_id FROM study_run WHERE study_id=?) "
      "GROUP BY r.state");
  c.bind(1, id);
  int64_t total = 0;
  while (c.step()) {
    counts[c.text(0)] = c.int64(1);
    total += c.int64(1);
  }
  auto roles = db_->prepare(
      "SELECT SUM(role='run'), COUNT(DISTINCT CASE WHEN role='static' THEN run_id END) FROM study_run WHERE study_id=?");
  roles.bind(1, id).step();
  auto times = db_->prepare(
      "SELECT MIN(started_at), MAX(finished_at), AVG(finished_at - started_at) FROM run WHERE state='done' AND "
      "id IN (SELECT run_id FROM study_run WHERE study_id=?)");
  times.bind(1, id).step();
  const int64_t finished = counts["done"].get<int64_t>() + counts["failed"].get<int64_t>() + counts["cancelled"].get<int64_t>();
  j["table_rows"] = roles.int64(0);
  j["static_references"] = roles.int64(1);
  j["total"] = total;
  j["counts"] = counts;
  j["finished"] = finished == total;
  j["progress"] = total ? static_cast<double>(finished) / static_cast<double>(total) : 1.0;
  return j;
}

json Store::list_studies() {
  json out = json::array();
  std::vector<int64_t> ids;
  auto s = db_->prepare("SELECT id FROM study ORDER BY id");
  while (s.step()) ids.push_back(s.int64(0));
  for (int64_t id : ids) out.push_back(*study_status(id));
  return out;
}

std::optional<json> Store::run_info(int64_t run_id) {
  auto s = db_->prepare(
      "SELECT hash, kind, scene, state, attempts, max_attempts, error, exit_status, result, h5_path, "
      "started_at, finished_at FROM run WHERE id=?");
  s.bind(1, run_id);
  if (!s.step()) return std::nullopt;
  json j = {{"id", run_id},
            {"hash", s.text(0)},
            {"kind", s.text(1)},
            {"scene", json::parse(s.text(2))},
            {"state", s.text(3)},
            {"attempts", s.int64(4)},
            {"max_attempts", s.int64(5)},
            {"error", s.is_null(6) ? json() : json(s.text(6))},
            {"exit_status", s.is_null(7) ? json() : json(s.int64(7))},
            {"result", s.is_null(8) ? json() : json::parse(s.text(8))},
            {"h5_path", s.is_null(9) ? json() : json(s.text(9))}};
  return j;
}

std::vector<TableRow> Store::table_rows(int64_t study_id) {
  auto s = db_->prepare(
      "SELECT sr.position, r.id, r.state, COALESCE(r.error, ''), sr.labels, r.kind, r.dynamic_strength_MPa, "
      "CASE WHEN r.kind='static' THEN r.peak_stress_MPa ELSE st.peak_stress_MPa END, r.strain_rate_1_per_s, "
      "r.strain_rate_2_per_s, r.strain_rate_3_per_s, r.loading_rate_GPa_per_s, r.equilibrium_error, "
      "r.equilibrium_ok, r.wall_s, r.energy_error, COALESCE(st.state, '') "
      "FROM study_run sr JOIN run r ON r.id = sr.run_id LEFT JOIN run st ON st.id = sr.static_run_id "
      "WHERE sr.study_id=? AND sr.role='run' ORDER BY sr.position");
  s.bind(1, study_id);
  std::vector<TableRow> rows;
  while (s.step()) {
    TableRow t;
    t.position = s.int64(0);
    t.run_id = s.int64(1);
    t.state = s.text(2);
    t.error = s.text(3);
    t.labels = s.is_null(4) ? json::object() : json::parse(s.text(4));
    t.kind = s.text(5);
    t.dynamic_strength_MPa = s.opt_real(6);
    t.static_strength_MPa = s.opt_real(7);
    t.strain_rate_1 = s.opt_real(8);
    t.strain_rate_2 = s.opt_real(9);
    t.strain_rate_3 = s.opt_real(10);
    t.loading_rate_GPa_per_s = s.opt_real(11);
    t.equilibrium_error = s.opt_real(12);
    if (!s.is_null(13)) t.equilibrium_ok = s.int64(13) != 0;
    t.wall_s = s.opt_real(14);
    t.energy_error = s.opt_real(15);
    t.static_state = s.text(16);
    rows.push_back(std::move(t));
  }
  return rows;
}

bool Store::any_unfinished() {
  auto s = db_->prepare("SELECT 1 FROM run WHERE state IN ('queued', 'running') LIMIT 1");
  return s.step();
}

std::string Store::run_state(int64_t run_id) {
  auto s = db_->prepare("SELECT state FROM run WHERE id=?");
  s.bind(1, run_id);
  return s.step() ? s.text(0) : std::string();
}

}  // namespace shpb::runner
