// runner/result_schema: see result_schema.hpp.
#include "runner/result_schema.hpp"

#include "solver/io/result_keys.hpp"

#include <cmath>
#include <limits>

namespace shpb::runner {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Every slot of a ResultSchema: its name, where it is, the unit the store keeps, and the range of a
// stored value (numbers only; "bool" slots take a JSON boolean).
struct Slot {
  const char* name;
  ResultField ResultSchema::*field;
  const char* unit;
  double min = -kInf;
  double max = kInf;
  bool optional = false;                   // a solver that does not report it leaves its key empty
  RunKind required_by = RunKind::unknown;  // a run of this kind must report it
};

const Slot kSlots[] = {
    {"dynamic_strength", &ResultSchema::dynamic_strength, "MPa", 0, kInf, false, RunKind::dynamic},
    {"static_strength", &ResultSchema::static_strength, "MPa", 0, kInf, false, RunKind::static_test},
    {"strain_rate_1", &ResultSchema::strain_rate_1, "1/s"},
    {"strain_rate_2", &ResultSchema::strain_rate_2, "1/s"},
    {"strain_rate_3", &ResultSchema::strain_rate_3, "1/s"},
    {"loading_rate", &ResultSchema::loading_rate, "GPa/s"},
    {"equilibrium_error", &ResultSchema::equilibrium_error, "1"},
    {"equilibrium_ok", &ResultSchema::equilibrium_ok, "bool"},
    {"wall_time", &ResultSchema::wall_time, "s", 0},
    {"energy_error", &ResultSchema::energy_error, "1"},
    {"dif_lower_bound", &ResultSchema::dif_lower_bound, "bool", -kInf, kInf, true},
    {"dif_bound_reason", &ResultSchema::dif_bound_reason, "text", -kInf, kInf, true},
    {"record_transmitted_rms", &ResultSchema::record_transmitted_rms, "1", 0, kInf, true},
};

std::string show(const nlohmann::json& v) {
  if (v.is_null()) return "null";
  std::string text = v.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return std::string(v.type_name()) + " " + text;
}

std::string number_text(double x) {
  std::string s = std::to_string(x);
  while (s.find('.') != std::string::npos && (s.back() == '0' || s.back() == '.')) {
    const bool dot = s.back() == '.';
    s.pop_back();
    if (dot) break;
  }
  return s;
}

std::string expectation(const Slot& slot) {
  if (std::string(slot.unit) == "bool") return "true or false";
  if (std::string(slot.unit) == "text") return "a string of at most 1000 characters";
  std::string e =
      std::string("a finite number") + (std::string(slot.unit) == "1" ? "" : std::string(" of ") + slot.unit);
  if (slot.min > -kInf && slot.max < kInf) e += " in [" + number_text(slot.min) + ", " + number_text(slot.max) + "]";
  else if (slot.min > -kInf) e += " >= " + number_text(slot.min);
  else if (slot.max < kInf) e += " <= " + number_text(slot.max);
  return e;
}

}  // namespace

RunKind run_kind_from_text(const std::string& text) {
  if (text == "dynamic") return RunKind::dynamic;
  if (text == "static") return RunKind::static_test;
  return RunKind::unknown;
}

const char* run_kind_text(RunKind kind) {
  switch (kind) {
    case RunKind::dynamic:
      return "dynamic";
    case RunKind::static_test:
      return "static";
    case RunKind::unknown:
      break;
  }
  return "";
}

ResultSchema result_keys_schema() {
  namespace K = solver::result_keys;
  ResultSchema r;
  r.dynamic_strength = {K::kDynamicStrength, "MPa"};
  r.static_strength = {K::kPeakStress, "MPa"};
  r.strain_rate_1 = {K::kStrainRate1, "1/s"};
  r.strain_rate_2 = {K::kStrainRate2, "1/s"};
  r.strain_rate_3 = {K::kStrainRate3, "1/s"};
  r.loading_rate = {K::kLoadingRate, "GPa/s"};
  r.equilibrium_error = {K::kEquilibriumError, "1"};
  r.equilibrium_ok = {K::kEquilibriumOk, "bool"};
  r.wall_time = {K::kWallTime, "s"};
  r.energy_error = {K::kEnergyError, "1"};
  r.dif_lower_bound = {K::kDifIsLowerBound, "bool"};
  r.dif_bound_reason = {K::kDifBoundReason, "text"};
  r.record_transmitted_rms = {K::kRecordTransmittedRms, "1"};
  return r;
}

std::vector<std::string> check_result_schema(const ResultSchema& s) {
  std::vector<std::string> errors;
  for (const Slot& slot : kSlots) {
    const ResultField& field = s.*slot.field;
    if (field.key.empty()) {
      if (!slot.optional) errors.push_back(std::string(slot.name) + ": no result key");
      continue;
    }
    if (field.unit != slot.unit)
      errors.push_back(std::string(slot.name) + ": unit is '" + field.unit + "', the store keeps " + slot.unit);
  }
  return errors;
}

std::vector<ResultProblem> check_result(const ResultSchema& s, const nlohmann::json& result, RunKind kind) {
  if (!result.is_object()) return {{"", "expected a JSON object, got " + show(result)}};
  std::vector<ResultProblem> problems;
  for (const Slot& slot : kSlots) {
    const std::string& key = (s.*slot.field).key;
    if (key.empty()) continue;
    if (!result.contains(key)) {
      if (kind != RunKind::unknown && slot.required_by == kind)
        problems.push_back({key, std::string("missing: a ") + run_kind_text(kind) + " run must report " +
                                     expectation(slot) + " here (its " +
                                     (kind == RunKind::dynamic ? "dynamic strength" : "static strength") + ")"});
      continue;
    }
    const nlohmann::json& v = result[key];
    bool ok = false;
    if (std::string(slot.unit) == "bool") {
      ok = v.is_boolean();
    } else if (std::string(slot.unit) == "text") {
      ok = v.is_string() && v.get_ref<const std::string&>().size() <= 1000;
    } else if (v.is_number()) {
      const double x = v.get<double>();
      ok = std::isfinite(x) && x >= slot.min && x <= slot.max;
    }
    if (!ok) problems.push_back({key, "expected " + expectation(slot) + ", got " + show(v)});
  }
  return problems;
}

std::string describe(const std::vector<ResultProblem>& problems) {
  std::string out;
  for (const auto& p : problems)
    out += (out.empty() ? "" : "; ") + (p.key.empty() ? std::string("result") : p.key) + ": " + p.message;
  return out;
}

}  // namespace shpb::runner
