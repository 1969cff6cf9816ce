// runner/reports: see reports.hpp.
#include "runner/reports.hpp"

namespace shpb::runner {

using nlohmann::json;

std::optional<json> Reports::run_info(int64_t run_id) {
  auto s = db_.prepare(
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

std::vector<TableRow> Reports::table_rows(int64_t study_id) {
  auto s = db_.prepare(
      "SELECT sr.position, r.id, r.state, COALESCE(r.error, ''), sr.labels, r.kind, r.dynamic_strength_MPa, "
      "CASE WHEN r.kind='static' THEN r.peak_stress_MPa ELSE st.peak_stress_MPa END, r.strain_rate_1_per_s, "
      "r.strain_rate_2_per_s, r.strain_rate_3_per_s, r.loading_rate_GPa_per_s, r.equilibrium_error, "
      "r.equilibrium_ok, r.wall_s, r.energy_error, COALESCE(st.state, ''), "
      "CASE WHEN r.state='done' THEN json_extract(r.result, ?) END, "
      "CASE WHEN r.state='done' THEN json_extract(r.result, ?) END, "
      "CASE WHEN r.state='done' THEN json_extract(r.result, ?) END "
      "FROM study_run sr JOIN run r ON r.id = sr.run_id LEFT JOIN run st ON st.id = sr.static_run_id "
      "WHERE sr.study_id=? AND sr.role='run' ORDER BY sr.position");
  // A key as a JSON path ($."key", quotes doubled); an empty key reads nothing.
  const auto path = [](const std::string& key) {
    std::string p = "$.\"";
    for (char c : key) p += c == '"' ? std::string("\"\"") : std::string(1, c);
    return key.empty() ? std::string("$.\"\"") : p + "\"";
  };
  s.bind(1, path(results_.dif_lower_bound.key))
      .bind(2, path(results_.dif_bound_reason.key))
      .bind(3, path(results_.record_transmitted_rms.key))
      .bind(4, study_id);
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
    if (!s.is_null(17)) t.dif_lower_bound = s.int64(17) != 0;  // JSON true/false read as 1/0
    if (!s.is_null(18)) t.dif_bound_reason = s.text(18);
    t.record_transmitted_rms = s.opt_real(19);
    rows.push_back(std::move(t));
  }
  return rows;
}

std::string Reports::run_state(int64_t run_id) {
  auto s = db_.prepare("SELECT state FROM run WHERE id=?");
  s.bind(1, run_id);
  return s.step() ? s.text(0) : std::string();
}

int64_t Reports::count_runs(const std::vector<std::string>& states) {
  std::string sql = "SELECT COUNT(*) FROM run";
  for (size_t i = 0; i < states.size(); ++i) sql += i ? ", ?" : " WHERE state IN (?";
  if (!states.empty()) sql += ")";
  auto s = db_.prepare(sql);
  for (size_t i = 0; i < states.size(); ++i) s.bind(static_cast<int>(i) + 1, states[i]);
  s.step();
  return s.int64(0);
}

}  // namespace shpb::runner
