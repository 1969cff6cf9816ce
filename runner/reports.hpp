// runner/reports: read-only queries over the study database: a run's record, a study's DIF table
// rows, run counts by state.
//
// TableRow is one study run (role 'run', in study order) with the key numbers of its result (the slots
// of runner/result_schema.hpp; empty while not done) and its static reference's strength.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "runner/result_schema.hpp"
#include "runner/sqlite_db.hpp"

namespace shpb::runner {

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
  std::optional<bool> dif_lower_bound;  // the strength is only a lower bound (dif_bound_reason says why)
  std::string dif_bound_reason;
  std::optional<double> record_transmitted_rms;  // record-driven runs: the transmitted wave's relative RMS
  std::string static_state;                      // "" when the run has no reference
};

class Reports {
 public:
  // `results` names the result.json keys read from the stored result (the bound flag and its reason).
  explicit Reports(Db& db, ResultSchema results = {}) : db_(db), results_(std::move(results)) {}

  // {"id", "hash", "kind", "scene", "state", "attempts", "max_attempts", "error", "exit_status",
  //  "result", "h5_path"}; nothing when there is no such run.
  std::optional<nlohmann::json> run_info(int64_t run_id);
  std::vector<TableRow> table_rows(int64_t study_id);
  std::string run_state(int64_t run_id);  // "" when absent
  // Runs in any of `states` (all runs when empty).
  int64_t count_runs(const std::vector<std::string>& states = {});

 private:
  Db& db_;
  ResultSchema results_;
};

}  // namespace shpb::runner
