// runner/export_json: the DIF table as one JSON document with both tables:
//   {"study": ID, "columns": [keys], "runs": [{key: value, ..., "error", "dif_bound_reason"}], "summary":
//    [{"wave", "beta_n", "beta_s", "n", "n_lower_bound", KEY: {"mean", "std", "n"} per summarized column}]}
// Values are JSON numbers, booleans, strings or null (never formatted text). Escaping is
// nlohmann::json's: quotes, backslashes and control characters inside strings are \-escaped.
#include <cmath>
#include <ostream>

#include "runner/table_writer.hpp"

namespace shpb::runner {

namespace {

using nlohmann::json;

json jnum(const std::optional<double>& v) { return v && std::isfinite(*v) ? json(*v) : json(); }

class JsonWriter : public TableWriter {
 public:
  std::string name() const override { return "json"; }
  std::string extension() const override { return "json"; }
  std::string content_type() const override { return "application/json"; }
  bool has_summary() const override { return false; }
  void write(const Table& table, const ExportOptions&, std::ostream& o) const override {
    json runs = json::array();
    for (const auto& r : table.rows) {
      json j = json::object();
      for (const auto& c : run_columns()) j[c.key] = c.value(r);
      j["error"] = r.error.empty() ? json() : json(r.error);
      j["dif_bound_reason"] = r.dif_bound_reason.empty() ? json() : json(r.dif_bound_reason);
      runs.push_back(j);
    }
    json cols = json::array();
    for (const auto& c : run_columns()) cols.push_back(c.key);
    json summary = json::array();
    for (const auto& s : summarize(table.rows)) {
      json j = {
          {"wave", s.wave}, {"beta_n", s.beta_n}, {"beta_s", s.beta_s}, {"n", s.n}, {"n_lower_bound", s.n_lower_bound}};
      for (const auto& c : run_columns())
        if (c.stat) {
          const Stat& st = s.*c.stat;
          j[c.key] = {{"mean", jnum(st.mean)}, {"std", jnum(st.std)}, {"n", st.n}};
        }
      summary.push_back(j);
    }
    o << json{{"study", table.study_id}, {"columns", cols}, {"runs", runs}, {"summary", summary}}.dump(2) << "\n";
  }
};

}  // namespace

const TableWriter& json_writer() {
  static const JsonWriter w;
  return w;
}

}  // namespace shpb::runner
