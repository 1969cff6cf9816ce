// runner/catalog: the studies of the study database: submit, cancel, status, list.
//
// A run is keyed by its hash (resolved scene + solver version), so a run shared by several studies, or a
// study submitted twice, is computed once: study_run only links. submit() is one BEGIN IMMEDIATE
// transaction (a killed submitter leaves the study whole or absent); resubmitting queues cancelled runs
// again, failed runs stay parked (retry() queues them again). cancel() marks the study cancelled and
// cancels its queued and running runs unless a live study shares them.
// Identical submissions: with reuse_identical, a study that would run exactly what a stored study (not
// cancelled) runs is not stored again: the same name, max_attempts and timeout_s, and the same runs in
// the same order with the same labels and static references, compared by their hashes (so a wave file
// whose content changed makes new runs and a new study, while a change of spacing or key order does
// not). The newest such study among the 20 newest of that name
// is returned with duplicate_of set (the CLI and HTTP default; `--new` / ?resubmit=1 ask for a new row).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "runner/sqlite_db.hpp"
#include "runner/study.hpp"

namespace shpb::runner {

struct SubmitResult {
  int64_t study_id = 0;
  int runs = 0;              // distinct runs linked (including static references)
  int new_runs = 0;          // runs that did not exist before
  int requeued = 0;          // existing cancelled runs queued again
  int64_t duplicate_of = 0;  // reuse_identical found this study (== study_id); 0: a new study
};

struct RetryResult {
  enum class Status { ok, no_study, not_in_study, not_failed, cancelled, nothing_failed } status = Status::ok;
  std::vector<int64_t> runs;  // requeued
  std::string state;          // not_failed: the run's state
};

// `study list` filters; every field optional.
struct StudyFilter {
  std::string name;   // substring of the study's name
  std::string state;  // "active" (unfinished, not cancelled), "finished", "failed" (has failed runs), "cancelled"
  int64_t limit = 0;  // the newest `limit` matching studies (0: all), still listed by id
};

class StudyCatalog {
 public:
  explicit StudyCatalog(Db& db) : db_(db) {}

  SubmitResult submit(const StudyPlan& plan, bool reuse_identical = false);
  // Queues the study's failed runs again (only `run` when given) with their attempts reset; the
  // reason when nothing was queued.
  RetryResult retry(int64_t study_id, std::optional<int64_t> run = std::nullopt);
  // The number of runs cancelled; nothing when there is no such study.
  std::optional<int> cancel(int64_t id);
  bool exists(int64_t id);
  // {"id", "name", "created_at", "cancelled", "counts" by state, "total", "table_rows",
  //  "static_references", "finished", "progress", "elapsed_s", "eta_s", "held": [{"run_id", "owner",
  //  "attempt", "lease_left_s"}] for its running runs}; nothing when there is no such study.
  // eta_s: the study's queued and running runs times the mean duration (started_at to finished_at) of
  // its done runs, over the runs computing at once in the whole store (at least one); so it depends on
  // the runs only, and two studies that share their remaining runs get the same time left whenever
  // they were submitted. Null before any run of the study is done, 0 when all are finished.
  std::optional<nlohmann::json> status(int64_t id);
  nlohmann::json list(const StudyFilter& filter = {});  // status of the matching studies, by id

 private:
  int64_t find_identical(const StudyPlan& plan);  // 0: none
  Db& db_;
};

}  // namespace shpb::runner
