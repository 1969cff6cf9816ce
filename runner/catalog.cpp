// runner/catalog: see catalog.hpp.
#include "runner/catalog.hpp"

#include <algorithm>
#include <cmath>

#include "runner/store_schema.hpp"

namespace shpb::runner {

using nlohmann::json;

namespace {

// One row of study_run as submit() writes it: role, the run's hash, its static reference's hash ("" for
// none), the labels' JSON text. A study's identity is the list of these in position order, plus its
// name and attempt/timeout settings: what would run and how it is shown, file contents included (the
// hashes cover them), whatever the text that named them.
struct Link {
  std::string role, hash, static_hash, labels;
  bool operator==(const Link&) const = default;
};

std::vector<Link> planned_links(const StudyPlan& plan) {
  std::vector<Link> links;
  for (const auto& r : plan.runs)
    links.push_back({"run", r.hash, r.static_index >= 0 ? plan.statics[static_cast<size_t>(r.static_index)].hash : "",
                     r.labels.dump()});
  for (const auto& st : plan.statics) links.push_back({"static", st.hash, "", ""});
  return links;
}

std::string study_name(const StudyPlan& plan) { return plan.name.empty() ? std::string("study") : plan.name; }

// The newest studies compared as duplicates (of the same name, not cancelled): an older identical one
// is then simply not found, and a new study is stored that shares its runs.
constexpr int kDuplicateCandidates = 20;

}  // namespace

int64_t StudyCatalog::find_identical(const StudyPlan& plan) {
  const std::vector<Link> want = planned_links(plan);
  std::vector<int64_t> candidates;
  std::vector<std::string> specs;
  auto same = db_.prepare("SELECT id, spec FROM study WHERE name=? AND cancelled=0 ORDER BY id DESC LIMIT ?");
  same.bind(1, study_name(plan)).bind(2, kDuplicateCandidates);
  while (same.step()) {
    candidates.push_back(same.int64(0));
    specs.push_back(same.text(1));
  }
  auto links = db_.prepare(
      "SELECT sr.role, r.hash, COALESCE(s.hash, ''), COALESCE(sr.labels, '') FROM study_run sr JOIN run r ON r.id = "
      "sr.run_id "
      "LEFT JOIN run s ON s.id = sr.static_run_id WHERE sr.study_id=? ORDER BY sr.position");
  for (size_t i = 0; i < candidates.size(); ++i) {
    const json spec = json::parse(specs[i], nullptr, /*allow_exceptions=*/false);
    if (!spec.is_object() || spec.value("max_attempts", 3) != plan.max_attempts ||
        spec.value("timeout_s", 3600.0) != plan.timeout_s)
      continue;
    links.reset();
    links.bind(1, candidates[i]);
    size_t n = 0;
    bool equal = true;
    while (equal && links.step()) {
      equal = n < want.size() && want[n] == Link{links.text(0), links.text(1), links.text(2), links.text(3)};
      ++n;
    }
    if (equal && n == want.size()) return candidates[i];
  }
  return 0;
}

SubmitResult StudyCatalog::submit(const StudyPlan& plan, bool reuse_identical) {
  SubmitResult res;
  const double t = now_s();
  Tx tx(db_);
  if (reuse_identical) {
    if (const int64_t same = find_identical(plan)) {
      res.study_id = res.duplicate_of = same;
      auto count = db_.prepare("SELECT COUNT(DISTINCT run_id) FROM study_run WHERE study_id=?");
      count.bind(1, res.study_id).step();
      res.runs = static_cast<int>(count.int64(0));
      tx.commit();
      return res;
    }
  }
  db_.prepare("INSERT INTO study(name, spec, created_at) VALUES (?, ?, ?)")
      .bind(1, study_name(plan))
      .bind(2, plan.spec.dump())
      .bind(3, t)
      .run();
  res.study_id = db_.last_insert_id();

  auto insert = db_.prepare(
      "INSERT INTO run(hash, kind, scene, max_attempts, timeout_s, created_at) VALUES (?, ?, ?, ?, ?, ?) "
      "ON CONFLICT(hash) DO NOTHING");
  auto find = db_.prepare("SELECT id, state FROM run WHERE hash = ?");
  auto requeue = db_.prepare(
      "UPDATE run SET state='queued', attempts=0, error=NULL, exit_status=NULL, lease_owner=NULL, "
      "lease_expires=NULL WHERE id=? AND state='cancelled'");
  const auto upsert = [&](const std::string& hash, const char* kind, const json& scene) -> int64_t {
    insert.reset();
    insert.bind(1, hash)
        .bind(2, kind)
        .bind(3, scene.dump())
        .bind(4, plan.max_attempts)
        .bind(5, plan.timeout_s)
        .bind(6, t);
    insert.run();
    if (db_.changes() == 1) {
      ++res.new_runs;
      return db_.last_insert_id();
    }
    find.reset();
    find.bind(1, hash);
    find.step();
    const int64_t id = find.int64(0);
    if (find.text(1) == "cancelled") {
      requeue.reset();
      requeue.bind(1, id).run();
      res.requeued += db_.changes();
    }
    return id;
  };

  std::vector<int64_t> static_ids;
  for (const auto& s : plan.statics) static_ids.push_back(upsert(s.hash, "static", s.scene));
  auto link = db_.prepare(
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
    link.bind(1, res.study_id)
        .bind(2, position++)
        .bind(3, static_ids[i])
        .bind(4, "static")
        .bind_null(5)
        .bind_null(6)
        .run();
  }
  auto count = db_.prepare("SELECT COUNT(DISTINCT run_id) FROM study_run WHERE study_id=?");
  count.bind(1, res.study_id);
  count.step();
  res.runs = static_cast<int>(count.int64(0));
  tx.commit();
  return res;
}

std::optional<int> StudyCatalog::cancel(int64_t id) {
  Tx tx(db_);
  auto s = db_.prepare("UPDATE study SET cancelled=1 WHERE id=?");
  s.bind(1, id).run();
  if (db_.changes() == 0) return std::nullopt;
  db_.prepare(
         "UPDATE run SET state='cancelled', lease_owner=NULL, lease_expires=NULL, finished_at=?, "
         "error='cancelled' WHERE state IN ('queued', 'running') "
         "AND id IN (SELECT run_id FROM study_run WHERE study_id=?) "
         "AND id NOT IN (SELECT sr.run_id FROM study_run sr JOIN study st ON st.id=sr.study_id "
         "               WHERE st.cancelled=0)")
      .bind(1, now_s())
      .bind(2, id)
      .run();
  const int n = db_.changes();
  tx.commit();
  return n;
}

RetryResult StudyCatalog::retry(int64_t study_id, std::optional<int64_t> run) {
  using S = RetryResult::Status;
  RetryResult res;
  Tx tx(db_);
  auto st = db_.prepare("SELECT cancelled FROM study WHERE id=?");
  st.bind(1, study_id);
  if (!st.step()) return {S::no_study, {}, ""};
  if (st.int64(0) != 0) return {S::cancelled, {}, ""};
  auto pick = db_.prepare(
      "SELECT DISTINCT r.id, r.state FROM run r JOIN study_run sr ON sr.run_id = r.id WHERE sr.study_id=? "
      "AND (? = 0 OR r.id = ?) ORDER BY r.id");
  pick.bind(1, study_id).bind(2, run ? 1 : 0).bind(3, run.value_or(0));
  while (pick.step()) {
    if (pick.text(1) == "failed") res.runs.push_back(pick.int64(0));
    else if (run) res.state = pick.text(1);
  }
  if (run && res.runs.empty()) return {res.state.empty() ? S::not_in_study : S::not_failed, {}, res.state};
  if (res.runs.empty()) return {S::nothing_failed, {}, ""};
  auto requeue = db_.prepare(
      "UPDATE run SET state='queued', attempts=0, error=NULL, exit_status=NULL, lease_owner=NULL, "
      "lease_expires=NULL, finished_at=NULL WHERE id=? AND state='failed'");
  for (int64_t id : res.runs) {
    requeue.reset();
    requeue.bind(1, id).run();
  }
  tx.commit();
  return res;
}

bool StudyCatalog::exists(int64_t id) {
  auto s = db_.prepare("SELECT 1 FROM study WHERE id=?");
  s.bind(1, id);
  return s.step();
}

std::optional<json> StudyCatalog::status(int64_t id) {
  auto s = db_.prepare("SELECT name, created_at, cancelled FROM study WHERE id=?");
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  json j = {{"id", id}, {"name", s.text(0)}, {"created_at", s.real(1)}, {"cancelled", s.int64(2) != 0}};
  json counts = {{"queued", 0}, {"running", 0}, {"done", 0}, {"failed", 0}, {"cancelled", 0}};
  auto c = db_.prepare(
      "SELECT r.state, COUNT(*) FROM run r WHERE r.id IN (SELECT run_id FROM study_run WHERE study_id=?) "
      "GROUP BY r.state");
  c.bind(1, id);
  int64_t total = 0;
  while (c.step()) {
    counts[c.text(0)] = c.int64(1);
    total += c.int64(1);
  }
  auto roles = db_.prepare(
      "SELECT SUM(role='run'), COUNT(DISTINCT CASE WHEN role='static' THEN run_id END) FROM study_run WHERE "
      "study_id=?");
  roles.bind(1, id).step();
  auto times = db_.prepare(
      "SELECT MAX(finished_at) FROM run WHERE state IN ('done', 'failed', 'cancelled') AND "
      "id IN (SELECT run_id FROM study_run WHERE study_id=?)");
  times.bind(1, id).step();
  const int64_t finished =
      counts["done"].get<int64_t>() + counts["failed"].get<int64_t>() + counts["cancelled"].get<int64_t>();
  // Elapsed since submission (until the last run finished, once all have). The time left comes from
  // the runs, not from the study's age: a study sharing runs done before it was submitted would
  // otherwise count them as its own progress (see catalog.hpp).
  const double created = s.real(1), last = times.is_null(0) ? created : times.real(0);
  const double elapsed = std::max(0.0, (finished == total ? std::max(last, created) : now_s()) - created);
  j["elapsed_s"] = elapsed;
  auto mean = db_.prepare(
      "SELECT AVG(finished_at - started_at) FROM run WHERE state='done' AND started_at IS NOT NULL AND "
      "finished_at >= started_at AND id IN (SELECT run_id FROM study_run WHERE study_id=?)");
  mean.bind(1, id).step();
  auto computing = db_.prepare("SELECT COUNT(*) FROM run WHERE state='running'");
  computing.step();
  const int64_t remaining = counts["queued"].get<int64_t>() + counts["running"].get<int64_t>();
  j["eta_s"] = remaining == 0    ? json(0.0)
               : mean.is_null(0) ? json()
                                 : json(mean.real(0) * static_cast<double>(remaining) /
                                        static_cast<double>(std::max<int64_t>(1, computing.int64(0))));
  j["table_rows"] = roles.int64(0);
  j["static_references"] = roles.int64(1);
  j["total"] = total;
  j["counts"] = counts;
  j["finished"] = finished == total;
  j["progress"] = total ? static_cast<double>(finished) / static_cast<double>(total) : 1.0;
  // Who holds each running run: the worker's owner string (host, pid, Slurm task) and its lease.
  json held = json::array();
  auto h = db_.prepare(
      "SELECT id, COALESCE(lease_owner, ''), attempts, lease_expires FROM run WHERE state='running' AND "
      "id IN (SELECT run_id FROM study_run WHERE study_id=?) ORDER BY id");
  h.bind(1, id);
  const double t = now_s();
  while (h.step())
    held.push_back({{"run_id", h.int64(0)},
                    {"owner", h.text(1)},
                    {"attempt", h.int64(2)},
                    {"lease_left_s", std::isfinite(h.real(3)) ? json(h.real(3) - t) : json()}});
  j["held"] = held;
  return j;
}

json StudyCatalog::list(const StudyFilter& f) {
  std::vector<int64_t> ids;
  auto s = db_.prepare("SELECT id FROM study WHERE instr(name, ?) > 0 ORDER BY id DESC");
  s.bind(1, f.name);
  while (s.step()) ids.push_back(s.int64(0));
  std::vector<json> picked;  // newest first
  for (int64_t id : ids) {
    if (f.limit > 0 && static_cast<int64_t>(picked.size()) >= f.limit) break;
    json st = *status(id);
    const bool cancelled = st["cancelled"].get<bool>(), finished = st["finished"].get<bool>();
    const bool keep = f.state.empty() || (f.state == "cancelled" && cancelled) ||
                      (f.state == "active" && !cancelled && !finished) || (f.state == "finished" && finished) ||
                      (f.state == "failed" && st["counts"]["failed"].get<int64_t>() > 0);
    if (keep) picked.push_back(std::move(st));
  }
  json out = json::array();
  for (auto it = picked.rbegin(); it != picked.rend(); ++it) out.push_back(std::move(*it));
  return out;
}

}  // namespace shpb::runner
