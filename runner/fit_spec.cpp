// runner/fit_spec: the fit file (parse_fit_spec and its checks), the study of one iteration
// (iteration_study) and the seed statistics read back from its rows (read_study). See fit.hpp.
#include <algorithm>
#include <filesystem>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>

#include "runner/fit.hpp"
#include "runner/fit_util.hpp"
#include "runner/study.hpp"
#include "runner/table.hpp"

namespace shpb::runner::fit {

using detail::num;
using nlohmann::json;

namespace {

void check_keys(const json& obj, const std::string& path, const std::set<std::string>& known,
                std::vector<PathError>& errors) {
  for (const auto& [k, v] : obj.items())
    if (!known.count(k)) errors.push_back({path + "/" + k, "unknown key (expected one of the fit file's keys)"});
}

bool finite_number(const json& v) { return v.is_number() && std::isfinite(v.get<double>()); }

}  // namespace

FitSpec parse_fit_spec(const json& j, std::vector<PathError>& errors) {
  FitSpec s;
  if (!j.is_object()) {
    errors.push_back({"", "expected a JSON object (a fit file)"});
    return s;
  }
  check_keys(j, "",
             {"name", "description", "base", "parameters", "tied", "targets", "seeds", "max_iterations", "rel_tol",
              "confidence", "max_attempts", "timeout_s"},
             errors);
  if (j.contains("name")) {
    if (!j["name"].is_string() || j["name"].get<std::string>().empty() || j["name"].get<std::string>().size() > 200)
      errors.push_back({"/name", "expected a non-empty string of at most 200 characters"});
    else s.name = j["name"];
  }
  if (!j.contains("base") || !j["base"].is_object()) errors.push_back({"/base", "expected the base scene (an object)"});
  else s.base = j["base"];
  if (j.contains("parameters")) {
    if (!j["parameters"].is_array() || j["parameters"].empty() || j["parameters"].size() > 4)
      errors.push_back({"/parameters", "expected an array of 1 to 4 parameters"});
    else
      for (size_t i = 0; i < j["parameters"].size(); ++i) {
        const json& p = j["parameters"][i];
        const std::string at = "/parameters/" + std::to_string(i);
        if (!p.is_object()) {
          errors.push_back({at, "expected an object {\"path\", \"min\", \"max\"}"});
          continue;
        }
        check_keys(p, at, {"path", "min", "max", "start", "log"}, errors);
        Parameter q;
        if (!p.contains("path") || !p["path"].is_string() || p["path"].get<std::string>().empty())
          errors.push_back({at + "/path", "expected a scene path such as \"contact.beta_n\""});
        else q.path = p["path"];
        for (const char* k : {"min", "max"})
          if (!p.contains(k) || !finite_number(p[k])) errors.push_back({at + "/" + k, "expected a finite number"});
        if (p.contains("min") && finite_number(p["min"])) q.min = p["min"];
        if (p.contains("max") && finite_number(p["max"])) q.max = p["max"];
        if (!(q.max > q.min))
          errors.push_back({at + "/max", "expected max > min, got " + num(q.max) + " <= " + num(q.min)});
        if (p.contains("log")) {
          if (!p["log"].is_boolean()) errors.push_back({at + "/log", "expected true or false"});
          else q.log = p["log"];
          if (q.log && !(q.min > 0))
            errors.push_back({at + "/min", "a log parameter needs min > 0, got " + num(q.min)});
        }
        if (p.contains("start")) {
          if (!p["start"].is_array() || p["start"].empty() || p["start"].size() > 8)
            errors.push_back({at + "/start", "expected an array of 1 to 8 numbers"});
          else
            for (size_t k = 0; k < p["start"].size(); ++k) {
              const json& v = p["start"][k];
              if (!finite_number(v) || v.get<double>() < q.min || v.get<double>() > q.max)
                errors.push_back(
                    {at + "/start/" + std::to_string(k),
                     "expected a number in [min, max] = [" + num(q.min) + ", " + num(q.max) + "], got " + v.dump()});
              else q.start.push_back(v);
            }
        }
        s.parameters.push_back(q);
      }
  } else {
    s.parameters.push_back({"contact.beta_n", 0, 3e6, {1e5, 4e5}, false});
  }
  if (j.contains("tied")) {
    s.tied.clear();
    if (!j["tied"].is_array()) errors.push_back({"/tied", "expected an array of scene paths"});
    else
      for (size_t i = 0; i < j["tied"].size(); ++i) {
        if (!j["tied"][i].is_string() || j["tied"][i].get<std::string>().empty())
          errors.push_back({"/tied/" + std::to_string(i), "expected a scene path such as \"contact.beta_s\""});
        else s.tied.push_back(j["tied"][i]);
      }
  }
  for (size_t i = 0; i < s.tied.size(); ++i)
    for (const auto& p : s.parameters)
      if (to_pointer(p.path) == to_pointer(s.tied[i]))
        errors.push_back(
            {"/tied/" + std::to_string(i), "'" + s.tied[i] + "' is a fitted parameter: it cannot also be tied"});
  if (!j.contains("targets") || !j["targets"].is_array() || j["targets"].empty() || j["targets"].size() > 100) {
    errors.push_back({"/targets", "expected an array of 1 to 100 targets"});
  } else {
    for (size_t i = 0; i < j["targets"].size(); ++i) {
      const json& t = j["targets"][i];
      const std::string at = "/targets/" + std::to_string(i);
      if (!t.is_object()) {
        errors.push_back({at, "expected an object such as {\"wave\": \"wave2\", \"dif\": 3.1}"});
        continue;
      }
      check_keys(
          t, at,
          {"label", "wave", "set", "dif", "strength_MPa", "sd", "hold_out", "record", "analysis", "transmitted_rms"},
          errors);
      Target q;
      q.label = t.value("label", json("target " + std::to_string(i))).is_string()
                    ? t.value("label", "target " + std::to_string(i))
                    : "target " + std::to_string(i);
      if (t.contains("set")) {
        if (!t["set"].is_object())
          errors.push_back({at + "/set", "expected an object {\"wave.preset\": \"wave2\", ...}"});
        else q.set = t["set"];
      }
      if (t.contains("wave")) {
        if (!t["wave"].is_string()) errors.push_back({at + "/wave", "expected a wave preset name such as \"wave2\""});
        else q.set["wave.preset"] = t["wave"];
      }
      const bool has_dif = t.contains("dif"), has_strength = t.contains("strength_MPa");
      if (t.contains("record")) {
        if (!t["record"].is_string() || t["record"].get<std::string>().empty())
          errors.push_back({at + "/record", "expected the path of an imported record's record.json, got " +
                                                t["record"].dump().substr(0, 60)});
        else q.record = t["record"];
        if (t.contains("wave"))
          errors.push_back({at + "/wave", "a record target's pulse is the record's: give \"wave\" or \"record\""});
        if (has_dif)
          errors.push_back({at + "/dif",
                            "a record target matches the record's strength: give \"strength_MPa\" (an override) "
                            "or nothing (the record's own)"});
        q.quantity = "strength_MPa";
        q.value_given = has_strength;
        if (t.contains("analysis")) {
          if (!t["analysis"].is_object())
            errors.push_back({at + "/analysis", "expected an object {\"definitions\": \"isrm\", \"stress\": ...}"});
          else {
            check_keys(t["analysis"], at + "/analysis",
                       {"definitions", "stress", "strain_rate", "loading_rate", "rate_rise_from", "rate_rise_to"},
                       errors);
            q.analysis = t["analysis"];
          }
        }
        if (t.contains("transmitted_rms")) {
          if (!finite_number(t["transmitted_rms"]) || t["transmitted_rms"].get<double>() < 0 ||
              t["transmitted_rms"].get<double>() > 1e6)
            errors.push_back(
                {at + "/transmitted_rms", "expected a weight in [0, 1e6], got " + t["transmitted_rms"].dump()});
          else q.rms_weight = t["transmitted_rms"];
        }
      } else {
        for (const char* k : {"analysis", "transmitted_rms"})
          if (t.contains(k))
            errors.push_back({at + "/" + k, std::string("\"") + k + "\" belongs to a record target (\"record\")"});
        if (has_dif == has_strength) errors.push_back({at, "expected exactly one of \"dif\" and \"strength_MPa\""});
      }
      const char* key = has_dif ? "dif" : "strength_MPa";
      if (has_dif || has_strength) {
        if (!finite_number(t[key]) || !(t[key].get<double>() > 0))
          errors.push_back({at + "/" + key, "expected a number > 0, got " + t[key].dump()});
        else q.value = t[key];
        if (q.record.empty()) q.quantity = key;
      }
      if (t.contains("sd")) {
        if (!finite_number(t["sd"]) || t["sd"].get<double>() < 0)
          errors.push_back({at + "/sd", "expected a number >= 0"});
        else q.sd = t["sd"];
      }
      if (t.contains("hold_out")) {
        if (!t["hold_out"].is_boolean()) errors.push_back({at + "/hold_out", "expected true or false"});
        else q.hold_out = t["hold_out"];
      }
      s.targets.push_back(q);
    }
  }
  if (j.contains("seeds")) {
    s.seeds.clear();
    if (!j["seeds"].is_array() || j["seeds"].empty() || j["seeds"].size() > 64)
      errors.push_back({"/seeds", "expected an array of 1 to 64 integer seeds"});
    else
      for (size_t i = 0; i < j["seeds"].size(); ++i) {
        const json& v = j["seeds"][i];
        if (!v.is_number_integer() || v.get<int64_t>() < 0 || v.get<int64_t>() > 1000000000)
          errors.push_back({"/seeds/" + std::to_string(i), "expected an integer in [0, 1e9], got " + v.dump()});
        else if (std::find(s.seeds.begin(), s.seeds.end(), v.get<int>()) != s.seeds.end())
          errors.push_back({"/seeds/" + std::to_string(i), "seed " + v.dump() + " is listed twice"});
        else s.seeds.push_back(v.get<int>());
      }
  }
  const auto integer = [&](const char* k, int lo, int hi, int& out) {
    if (!j.contains(k)) return;
    if (!j[k].is_number_integer() || j[k].get<int64_t>() < lo || j[k].get<int64_t>() > hi)
      errors.push_back({std::string("/") + k, "expected an integer in [" + std::to_string(lo) + ", " +
                                                  std::to_string(hi) + "], got " + j[k].dump()});
    else out = j[k].get<int>();
  };
  const auto number = [&](const char* k, double lo, double hi, double& out) {
    if (!j.contains(k)) return;
    if (!finite_number(j[k]) || !(j[k].get<double>() > lo) || !(j[k].get<double>() < hi))
      errors.push_back(
          {std::string("/") + k, "expected a number in (" + num(lo) + ", " + num(hi) + "), got " + j[k].dump()});
    else out = j[k];
  };
  integer("max_iterations", 1, 100, s.max_iterations);
  integer("max_attempts", 1, 100, s.max_attempts);
  number("rel_tol", 0, 1, s.rel_tol);
  number("confidence", 0, 1, s.confidence);
  number("timeout_s", 0, 1e6, s.timeout_s);
  return s;
}

void resolve_record_targets(FitSpec& spec, const std::string& base_dir, const RecordReader& reader,
                            std::vector<PathError>& errors) {
  namespace fs = std::filesystem;
  for (size_t i = 0; i < spec.targets.size(); ++i) {
    Target& t = spec.targets[i];
    if (t.record.empty()) continue;
    const std::string at = "/targets/" + std::to_string(i);
    fs::path file(t.record);
    if (file.is_relative() && !base_dir.empty()) file = fs::path(base_dir) / file;
    if (fs::is_directory(file)) file /= "record.json";
    file = fs::absolute(file).lexically_normal();
    RecordData d;
    try {
      d = reader(file.string(), t.analysis);
    } catch (const RecordPathError& e) {
      errors.push_back({at + e.path, e.what()});
      continue;
    } catch (const std::exception& e) {
      const std::string what = e.what();  // named with its path once
      errors.push_back(
          {at + "/record", what.find(file.string()) != std::string::npos ? what : file.string() + ": " + what});
      continue;
    }
    if (!d.scene.is_object()) {
      errors.push_back({at + "/record", file.string() + ": the record's scene.json is not a scene"});
      continue;
    }
    // The record's scene with the base's specimen and contact: the record fixes the kind, bars,
    // gauges, specimen size and pulse; the base (the fit's resolution, packing, static block) the rest.
    // The resolution is the fit's: a record target runs at the base's specimen.resolution_scale like
    // every other target (and --correct-at-scale moves them all). A base that leaves it to its default
    // (1, the paper's resolution) while the record was imported at another scale is refused rather than
    // run at a resolution nobody chose.
    const json base_specimen = spec.base.value("specimen", json::object());
    const json record_scale = d.scene.contains("specimen") && d.scene["specimen"].is_object()
                                  ? d.scene["specimen"].value("resolution_scale", json(1.0))
                                  : json(1.0);
    if (!(base_specimen.is_object() && base_specimen.contains("resolution_scale")) && record_scale.is_number() &&
        record_scale.get<double>() != 1.0) {
      errors.push_back({at + "/record", file.string() + ": the record's scene is at specimen.resolution_scale " +
                                            num(record_scale.get<double>()) +
                                            " and the base leaves it to its default 1 (the paper's resolution): "
                                            "expected base.specimen.resolution_scale (e.g. " +
                                            num(record_scale.get<double>()) + ")"});
      continue;
    }
    json set = json::object();
    for (const auto& [k, v] : d.scene.items()) {
      if ((k == "specimen" || k == "contact") && v.is_object()) {
        const json base = spec.base.value(k, json::object());
        for (const auto& [kk, vv] : v.items())
          if ((!base.is_object() || !base.contains(kk)) && !(k == "specimen" && kk == "resolution_scale"))
            set[k + "." + kk] = vv;
      } else if (k != "wave") {
        set[k] = v;
      }
    }
    set["wave"] = {{"record", file.string()}};
    for (const auto& [k, v] : t.set.items()) set[k] = v;  // the target's own settings last
    t.set = set;
    t.record = file.string();
    t.record_strain_rate_2 = d.strain_rate_2_per_s;
    t.record_definitions = d.definitions;
    if (!t.value_given) {
      if (!(d.strength_MPa > 0) || !std::isfinite(d.strength_MPa))
        errors.push_back({at + "/record", file.string() + ": the record's analysis gives no strength (" +
                                              num(d.strength_MPa) + " MPa): give \"strength_MPa\""});
      else t.value = d.strength_MPa;
    }
  }
}

json iteration_study(const FitSpec& spec, const std::string& label, const std::vector<std::vector<double>>& candidates,
                     const std::vector<size_t>& targets, const json& base_override) {
  json base = spec.base;
  if (base_override.is_object())
    for (const auto& [k, v] : base_override.items()) base[json::json_pointer(to_pointer(k))] = v;
  json rows = json::array();
  for (const auto& x : candidates)
    for (size_t t : targets) {
      json row = json::object();
      for (const auto& [k, v] : spec.targets[t].set.items()) row[k] = v;
      // The override (the correction step's resolution scale) wins over a target's own setting.
      if (base_override.is_object())
        for (const auto& [k, v] : base_override.items())
          if (row.contains(k)) row[k] = v;
      for (size_t p = 0; p < spec.parameters.size(); ++p) row[spec.parameters[p].path] = x[p];
      for (const auto& tied : spec.tied) row[tied] = x[0];
      rows.push_back(row);
    }
  return {{"name", spec.name + ": " + label},
          {"description", "an iteration of shpb fit " + spec.name + " (candidates x targets x seeds)"},
          {"base", base},
          {"rows", rows},
          {"axes", json::array({{{"path", "specimen.seed"}, {"values", spec.seeds}}})},
          {"max_attempts", spec.max_attempts},
          {"timeout_s", spec.timeout_s}};
}

std::vector<std::vector<PointStat>> read_study(const FitSpec& spec, const std::vector<TableRow>& rows,
                                               const std::vector<std::vector<double>>& candidates,
                                               const std::vector<size_t>& targets) {
  const size_t n_candidates = candidates.size();
  std::vector<std::vector<PointStat>> out(n_candidates, std::vector<PointStat>(targets.size()));
  std::vector<std::vector<std::pair<int64_t, double>>> values(n_candidates * targets.size());
  // The point (pointer -> value) each (candidate, target) row sets, as the study's rows write it.
  std::map<std::string, size_t> index;
  const json study = iteration_study(spec, "", candidates, targets);
  for (size_t i = 0; i < study["rows"].size(); ++i) {
    json point = json::object();
    for (const auto& [k, v] : study["rows"][i].items()) point[to_pointer(k)] = v;
    index[point.dump()] = i;
  }
  std::string failure;
  std::vector<std::vector<double>> rates(values.size()), rms(values.size());
  for (const auto& r : rows) {
    json point = r.labels.value("point", json::object());
    if (!point.is_object()) continue;
    point.erase("/specimen/seed");
    const auto it = index.find(point.dump());
    if (it == index.end()) continue;
    const size_t idx = it->second;
    const size_t c = idx / targets.size(), t = idx % targets.size();
    const Target& target = spec.targets[targets[t]];
    std::optional<double> v;
    if (target.quantity == "dif") v = dif_of(r);
    else if (r.state == "done") v = r.dynamic_strength_MPa;
    if (r.state != "done" && failure.empty())
      failure = "run " + std::to_string(r.run_id) + " is " + r.state + (r.error.empty() ? "" : ": " + r.error);
    if (!v || !std::isfinite(*v)) continue;
    const json seed = r.labels.value("seed", json());
    values[idx].push_back({seed.is_number_integer() ? seed.get<int64_t>() : 0, *v});
    if (r.dif_lower_bound.value_or(false)) ++out[c][t].n_lower_bound;
    if (r.strain_rate_2) rates[idx].push_back(*r.strain_rate_2);
    if (r.record_transmitted_rms) rms[idx].push_back(*r.record_transmitted_rms);
  }
  for (size_t idx = 0; idx < values.size(); ++idx) {
    auto& vs = values[idx];
    std::sort(vs.begin(), vs.end());
    PointStat& s = out[idx / targets.size()][idx % targets.size()];
    s.n = static_cast<int>(vs.size());
    if (s.n == 0)
      throw std::runtime_error("candidate " + std::to_string(idx / targets.size()) + " on target '" +
                               spec.targets[targets[idx % targets.size()]].label + "' has no finished run" +
                               (failure.empty() ? "" : " (" + failure + ")"));
    double sum = 0, rate = 0;
    for (double x : rates[idx]) rate += x;
    if (!rates[idx].empty()) s.strain_rate_2 = rate / static_cast<double>(rates[idx].size());
    if (!rms[idx].empty()) {
      s.rms_n = static_cast<int>(rms[idx].size());
      double m = 0, ss = 0;
      for (double x : rms[idx]) m += x;
      m /= s.rms_n;
      for (double x : rms[idx]) ss += (x - m) * (x - m);
      s.rms_mean = m;
      if (s.rms_n > 1) s.rms_se = std::sqrt(ss / (s.rms_n - 1) / s.rms_n);
    }
    for (const auto& [seed, v] : vs) sum += v, s.values.push_back(v);
    s.mean = sum / s.n;
    if (s.n > 1) {
      double ss = 0;
      for (const auto& [seed, v] : vs) ss += (v - s.mean) * (v - s.mean);
      s.sd = std::sqrt(ss / (s.n - 1));
      s.se = s.sd / std::sqrt(static_cast<double>(s.n));
    }
  }
  return out;
}

}  // namespace shpb::runner::fit
