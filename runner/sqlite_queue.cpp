// runner/sqlite_queue: see sqlite_queue.hpp.
#include "runner/sqlite_queue.hpp"

#include <sys/random.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <system_error>

#include "runner/store_schema.hpp"

namespace shpb::runner {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

std::optional<double> num(const json& r, const std::string& key) {
  if (r.contains(key) && r[key].is_number()) {
    const double v = r[key].get<double>();
    if (std::isfinite(v)) return v;
  }
  return std::nullopt;
}

// SQLite trouble reaches the worker with SQLite's message: a lock held elsewhere as the queue's
// transient error, anything else (full, read-only, damaged, I/O) as its permanent one, with advice.
// A run file that cannot be moved into DATA/runs is permanent too (the disk is full or read-only).
template <class F>
auto guarded(const DataDir& files, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const DbError& e) {
    if (e.transient()) throw QueueUnavailable(e.what());
    throw QueueFailure(std::string(e.what()) + "; " + db_error_advice(e.code(), files.db_path()));
  } catch (const fs::filesystem_error& e) {
    throw QueueFailure(std::string("cannot store a run file: ") + e.what() + "; check the disk holding " +
                       files.root().string() + " (full or read-only?)");
  }
}

}  // namespace

std::string new_lease_token() {
  unsigned char bytes[16];
  std::size_t got = 0;
  while (got < sizeof bytes) {
    const ssize_t n = getrandom(bytes + got, sizeof bytes - got, 0);
    if (n > 0) got += static_cast<std::size_t>(n);
    else if (n < 0 && errno != EINTR) break;
  }
  if (got < sizeof bytes) {  // no getrandom(2): the kernel's pool through its file
    std::ifstream urandom("/dev/urandom", std::ios::binary);
    if (!urandom.read(reinterpret_cast<char*>(bytes), sizeof bytes))
      throw QueueFailure("cannot draw a lease token: neither getrandom(2) nor /dev/urandom answers");
  }
  std::string hex;
  char buf[3];
  for (unsigned char b : bytes) {
    std::snprintf(buf, sizeof buf, "%02x", b);
    hex += buf;
  }
  return hex;
}

bool looks_like_lease_token(const std::string& s) {
  if (s.size() != 32) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

SqliteQueue::SqliteQueue(Db& db, const DataDir& files, ResultSchema schema)
    : db_(db), files_(files), schema_(std::move(schema)) {
  const auto errors = check_result_schema(schema_);
  if (!errors.empty()) {
    std::string msg = "result schema refused:";
    for (const auto& e : errors) msg += " " + e + ";";
    msg.pop_back();
    throw std::invalid_argument(msg);
  }
}

int SqliteQueue::requeue_expired_locked(double now) {
  db_.prepare(
         "UPDATE run SET state='queued', lease_owner=NULL, lease_expires=NULL, "
         "error='lease expired on attempt ' || attempts || ' (worker lost)' "
         "WHERE state='running' AND lease_expires < ? AND attempts < max_attempts")
      .bind(1, now)
      .run();
  int n = db_.changes();
  db_.prepare(
         "UPDATE run SET state='failed', lease_owner=NULL, lease_expires=NULL, finished_at=?, "
         "error='lease expired on attempt ' || attempts || ' (worker lost); attempts exhausted' "
         "WHERE state='running' AND lease_expires < ? AND attempts >= max_attempts")
      .bind(1, now)
      .bind(2, now)
      .run();
  return n + db_.changes();
}

int SqliteQueue::requeue_expired() {
  return guarded(files_, [&] {
    Tx tx(db_);
    const int n = requeue_expired_locked(now_s());
    tx.commit();
    return n;
  });
}

namespace {

// The order runs are claimed in: longest predicted first, so that the last runs of a study are short
// and no worker sits idle while another finishes a long one. Static references first (the longest
// runs, and every DIF of their study waits for one), then dynamic runs by predicted cost: the
// particle count (specimen volume over the cube of the mean radius times the resolution scale)
// times 1 + beta'_n / 3.18e5 (the rate law delays failure and pulverises the specimen: at the
// paper's resolution beta'_n = 1.59e6 runs take 3-4x beta'_n = 3.18e5's), then beta'_s, then age.
// Scenes without those keys (or not JSON) cost the same and keep the order they were queued in.
std::string scene_number(const char* path, const char* fallback) {
  return std::string("coalesce(json_extract(scene, '$.") + path + "'), " + fallback + ")";
}

const std::string& claim_order() {
  static const std::string order = [] {
    const std::string d = scene_number("specimen.diameter_mm", "1.0");
    const std::string r = "(" + scene_number("specimen.resolution_scale", "1.0") + " * (" +
                          scene_number("specimen.radius_min_mm", "1.0") + " + " +
                          scene_number("specimen.radius_max_mm", "1.0") + "))";
    const std::string particles = d + " * " + d + " * " + scene_number("specimen.thickness_mm", "1.0") +
                                  " / max(1e-9, " + r + " * " + r + " * " + r + ")";
    return "kind = 'static' DESC, CASE WHEN json_valid(scene) THEN " + particles + " * (1.0 + " +
           scene_number("contact.beta_n", "0.0") + " / 318000.0) ELSE 0 END DESC, CASE WHEN json_valid(scene) THEN " +
           scene_number("contact.beta_s", "0.0") + " ELSE 0 END DESC, id";
  }();
  return order;
}

}  // namespace

std::optional<Claim> SqliteQueue::claim(const std::string& owner, double lease_s) {
  return guarded(files_, [&]() -> std::optional<Claim> {
    const double t = now_s();
    Tx tx(db_);
    requeue_expired_locked(t);
    auto pick =
        db_.prepare(std::string("SELECT id, hash, scene, timeout_s, kind FROM run WHERE state='queued' ORDER BY ") +
                    claim_order() + " LIMIT 1");
    if (!pick.step()) {
      tx.commit();
      return std::nullopt;
    }
    Claim c;
    c.run_id = pick.int64(0);
    c.hash = pick.text(1);
    c.scene = json::parse(pick.text(2));
    c.timeout_s = pick.real(3);
    c.kind = run_kind_from_text(pick.text(4));
    c.lease_s = lease_s;
    c.token = new_lease_token();
    db_.prepare(
           "UPDATE run SET state='running', attempts=attempts+1, lease_token=lease_token+1, lease_key=?, "
           "lease_owner=?, lease_expires=?, started_at=? WHERE id=?")
        .bind(1, c.token)
        .bind(2, owner)
        .bind(3, t + lease_s)
        .bind(4, t)
        .bind(5, c.run_id)
        .run();
    auto back = db_.prepare("SELECT attempts FROM run WHERE id=?");
    back.bind(1, c.run_id).step();
    c.attempt = static_cast<int>(back.int64(0));
    auto ref = db_.prepare(
        "SELECT s.peak_stress_MPa FROM study_run sr JOIN run s ON s.id = sr.static_run_id "
        "WHERE sr.run_id=? AND s.state='done' AND s.peak_stress_MPa IS NOT NULL LIMIT 1");
    ref.bind(1, c.run_id);
    c.static_strength_MPa = ref.step() ? ref.real(0) : std::nan("");
    auto left = db_.prepare("SELECT count(*) FROM run WHERE state='queued'");
    left.step();
    c.queued_after = left.int64(0);
    tx.commit();
    return c;
  });
}

std::optional<Claim> SqliteQueue::held(int64_t run_id, const std::string& token) {
  if (!looks_like_lease_token(token)) return std::nullopt;
  return guarded(files_, [&]() -> std::optional<Claim> {
    auto s =
        db_.prepare("SELECT attempts, hash, timeout_s, kind FROM run WHERE id=? AND lease_key=? AND state='running'");
    s.bind(1, run_id).bind(2, token);
    if (!s.step()) return std::nullopt;
    Claim c;
    c.run_id = run_id;
    c.token = token;
    c.attempt = static_cast<int>(s.int64(0));
    c.hash = s.text(1);
    c.timeout_s = s.real(2);
    c.kind = run_kind_from_text(s.text(3));
    return c;
  });
}

bool SqliteQueue::heartbeat(const Claim& c, double lease_s) {
  return guarded(files_, [&] {
    auto s = db_.prepare("UPDATE run SET lease_expires=? WHERE id=? AND lease_key=? AND state='running'");
    s.bind(1, now_s() + lease_s).bind(2, c.run_id).bind(3, c.token).run();
    return db_.changes() == 1;
  });
}

bool SqliteQueue::complete(const Claim& c, const json& r, const fs::path& tmp_h5) {
  // Before the transaction: a refused result changes nothing, and the lease stays with its holder. The
  // run's kind is read here, not taken from the claim: the store's own word on which strength it needs.
  const RunKind kind = guarded(files_, [&] {
    auto k = db_.prepare("SELECT kind FROM run WHERE id=?");
    k.bind(1, c.run_id);
    return k.step() ? run_kind_from_text(k.text(0)) : RunKind::unknown;
  });
  if (const auto problems = check_result(schema_, r, kind); !problems.empty())
    throw ResultRefused("result refused: " + describe(problems));
  return guarded(files_, [&] {
    Tx tx(db_);
    auto check = db_.prepare("SELECT 1 FROM run WHERE id=? AND lease_key=? AND state='running'");
    check.bind(1, c.run_id).bind(2, c.token);
    if (!check.step()) return false;  // stale: taken over, cancelled or already finished
    std::string h5;
    std::error_code ec;
    if (!tmp_h5.empty() && fs::exists(tmp_h5, ec)) {
      // Under the write lock and with a current token: no newer attempt can be renaming at the same time.
      fs::rename(tmp_h5, files_.h5_path(c.hash));
      h5 = files_.h5_path(c.hash).string();
    }
    auto s = db_.prepare(
        "UPDATE run SET state='done', result=?, error=NULL, exit_status=0, lease_owner=NULL, lease_expires=NULL, "
        "finished_at=?, h5_path=?, dynamic_strength_MPa=?, peak_stress_MPa=?, strain_rate_1_per_s=?, "
        "strain_rate_2_per_s=?, strain_rate_3_per_s=?, loading_rate_GPa_per_s=?, equilibrium_error=?, "
        "equilibrium_ok=?, wall_s=?, energy_error=? WHERE id=? AND lease_key=? AND state='running'");
    s.bind(1, r.dump()).bind(2, now_s());
    if (h5.empty()) s.bind_null(3);
    else s.bind(3, h5);
    const ResultSchema& f = schema_;
    s.bind(4, num(r, f.dynamic_strength.key)).bind(5, num(r, f.static_strength.key));
    s.bind(6, num(r, f.strain_rate_1.key)).bind(7, num(r, f.strain_rate_2.key)).bind(8, num(r, f.strain_rate_3.key));
    s.bind(9, num(r, f.loading_rate.key)).bind(10, num(r, f.equilibrium_error.key));
    const std::string& ok = f.equilibrium_ok.key;
    if (r.contains(ok)) s.bind(11, r[ok].get<bool>() ? 1 : 0);  // check_result: a boolean when present
    else s.bind_null(11);
    s.bind(12, num(r, f.wall_time.key)).bind(13, num(r, f.energy_error.key)).bind(14, c.run_id).bind(15, c.token);
    s.run();
    const bool done = db_.changes() == 1;
    tx.commit();
    return done;
  });
}

bool SqliteQueue::fail(const Claim& c, const std::string& error, std::optional<int> exit_status) {
  return guarded(files_, [&] {
    Tx tx(db_);
    auto s = db_.prepare(
        "UPDATE run SET state = CASE WHEN attempts >= max_attempts THEN 'failed' ELSE 'queued' END, "
        "finished_at = CASE WHEN attempts >= max_attempts THEN ? ELSE NULL END, "
        "error=?, exit_status=?, lease_owner=NULL, lease_expires=NULL "
        "WHERE id=? AND lease_key=? AND state='running'");
    s.bind(1, now_s()).bind(2, "attempt " + std::to_string(c.attempt) + ": " + error);
    if (exit_status) s.bind(3, *exit_status);
    else s.bind_null(3);
    s.bind(4, c.run_id).bind(5, c.token).run();
    const bool ok = db_.changes() == 1;
    tx.commit();
    return ok;
  });
}

bool SqliteQueue::release(const Claim& c) {
  return guarded(files_, [&] {
    Tx tx(db_);
    db_.prepare(
           "UPDATE run SET state='queued', attempts=attempts-1, lease_owner=NULL, lease_expires=NULL "
           "WHERE id=? AND lease_key=? AND state='running'")
        .bind(1, c.run_id)
        .bind(2, c.token)
        .run();
    const bool ok = db_.changes() == 1;
    tx.commit();
    return ok;
  });
}

bool SqliteQueue::has_unfinished() {
  return guarded(files_, [&] {
    auto s = db_.prepare("SELECT 1 FROM run WHERE state IN ('queued', 'running') LIMIT 1");
    return s.step();
  });
}

}  // namespace shpb::runner
