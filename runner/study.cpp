// runner/study: see study.hpp.
#include "runner/study.hpp"
#include "runner/bounded_json.hpp"

#include <map>
#include <set>

#include "runner/run_hash.hpp"

namespace shpb::runner {

using nlohmann::json;

namespace {

std::string type_name(const json& v) { return v.type_name(); }

// One value a study sets in the base scene: where in the scene, where in the study file, what.
struct Override {
  std::string pointer;
  std::string location;       // of the value
  std::string path_location;  // of the path that names `pointer` (an axis's "path", a row's key)
  json value;
};

struct Axis {
  std::vector<Override> choices;
};

}  // namespace

std::string to_pointer(const std::string& path) {
  if (!path.empty() && path[0] == '/') return path;
  std::string out;
  size_t start = 0;
  while (true) {
    const size_t dot = path.find('.', start);
    out += "/" + pointer_token(path.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  return out;
}

// A bad value in an error: its type and a short prefix of its JSON text (escaped by dump()),
// never the whole value, which can be megabytes.
std::string show_value(const json& v) {
  std::string text = v.dump(-1, ' ', false, json::error_handler_t::replace);
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return type_name(v) + " " + text;
}

StudyParse plan_study_text(const std::string& text, const SceneOps& ops) {
  json spec;
  std::string bad_path;  // a duplicate key or a number out of range
  try {
    spec = parse_bounded_json(text, &bad_path);
  } catch (const json::parse_error& e) {
    if (!bad_path.empty()) return {std::nullopt, {{bad_path, std::string("refused: ") + e.what()}}};
    return {std::nullopt, {{"", std::string("not valid JSON: ") + e.what()}}};
  } catch (const JsonTooDeep& e) {
    return {std::nullopt, {{e.path(), std::string("refused: ") + e.what()}}};
  }
  return plan_study(spec, ops);
}

StudyParse plan_study(const json& spec, const SceneOps& ops) {
  std::vector<PathError> errors;
  const auto err = [&](std::string path, std::string msg) { errors.push_back({std::move(path), std::move(msg)}); };
  if (!spec.is_object()) return {std::nullopt, {{"", "a study must be a JSON object, got " + type_name(spec)}}};

  static const std::set<std::string> known = {"name", "description",  "base",     "rows",
                                              "axes", "max_attempts", "timeout_s"};
  for (const auto& [key, value] : spec.items())
    if (!known.count(key))
      err("/" + pointer_token(key),
          "unknown key (expected one of: name, description, base, rows, axes, max_attempts, timeout_s)");

  StudyPlan plan;
  plan.spec = spec;
  if (spec.contains("name")) {
    if (!spec["name"].is_string()) err("/name", "expected a string, got " + type_name(spec["name"]));
    else plan.name = spec["name"].get<std::string>();
  }
  if (spec.contains("description") && !spec["description"].is_string())
    err("/description", "expected a string, got " + type_name(spec["description"]));
  if (spec.contains("max_attempts")) {
    const json& v = spec["max_attempts"];
    if (!v.is_number_integer() || v.get<int64_t>() < 1 || v.get<int64_t>() > 100)
      err("/max_attempts", "expected an integer in [1, 100], got " + show_value(v));
    else plan.max_attempts = v.get<int>();
  }
  if (spec.contains("timeout_s")) {
    const json& v = spec["timeout_s"];
    if (!v.is_number() || !(v.get<double>() > 0) || v.get<double>() > 7 * 86400.0)
      err("/timeout_s", "expected a number of seconds in (0, 604800], got " + show_value(v));
    else plan.timeout_s = v.get<double>();
  }
  // Every error of the submission is reported at once: only a study without a base scene, or one
  // whose sweep is too large to expand, stops before its scenes are checked.
  bool fatal = false;
  if (!spec.contains("base")) err("/base", "missing: the base scene (a JSON object) is required"), fatal = true;
  else if (!spec["base"].is_object())
    err("/base", "expected a scene object, got " + type_name(spec["base"])), fatal = true;

  // Explicit rows: each row is one point.
  std::vector<std::vector<Override>> rows;
  if (spec.contains("rows")) {
    const json& r = spec["rows"];
    if (!r.is_array() || r.empty()) err("/rows", "expected a non-empty array of objects {path: value}");
    else
      for (size_t i = 0; i < r.size(); ++i) {
        const std::string loc = "/rows/" + std::to_string(i);
        if (!r[i].is_object() || r[i].empty()) {
          err(loc, "expected a non-empty object {path: value}, got " + show_value(r[i]));
          continue;
        }
        std::vector<Override> row;
        for (const auto& [key, value] : r[i].items()) {
          if (key.empty()) err(loc, "empty path");
          else row.push_back({to_pointer(key), loc + "/" + pointer_token(key), loc + "/" + pointer_token(key), value});
        }
        rows.push_back(std::move(row));
      }
  }
  if (rows.empty()) rows.emplace_back();

  std::vector<Axis> axes;
  if (spec.contains("axes")) {
    const json& a = spec["axes"];
    if (!a.is_array()) err("/axes", "expected an array of {\"path\": ..., \"values\": [...]}");
    else
      for (size_t i = 0; i < a.size(); ++i) {
        const std::string loc = "/axes/" + std::to_string(i);
        if (!a[i].is_object()) {
          err(loc, "expected an object {\"path\": ..., \"values\": [...]}, got " + show_value(a[i]));
          continue;
        }
        for (const auto& [key, value] : a[i].items())
          if (key != "path" && key != "values")
            err(loc + "/" + pointer_token(key), "unknown key (expected path, values)");
        const bool path_ok =
            a[i].contains("path") && a[i]["path"].is_string() && !a[i]["path"].get<std::string>().empty();
        if (!path_ok) err(loc + "/path", "expected a non-empty string (dotted path or JSON pointer)");
        const bool values_ok = a[i].contains("values") && a[i]["values"].is_array() && !a[i]["values"].empty();
        if (!values_ok) err(loc + "/values", "expected a non-empty array of values");
        if (!path_ok || !values_ok) continue;
        Axis axis;
        const std::string ptr = to_pointer(a[i]["path"].get<std::string>());
        for (size_t j = 0; j < a[i]["values"].size(); ++j)
          axis.choices.push_back({ptr, loc + "/values/" + std::to_string(j), loc + "/path", a[i]["values"][j]});
        axes.push_back(std::move(axis));
      }
  }

  size_t total = rows.size();
  for (const auto& axis : axes) {
    total *= axis.choices.size();
    if (total > static_cast<size_t>(kMaxRunsPerStudy)) break;
  }
  if (total > static_cast<size_t>(kMaxRunsPerStudy)) {
    err(axes.empty() ? "/rows" : "/axes",
        "the sweep expands to more than " + std::to_string(kMaxRunsPerStudy) + " runs");
    fatal = true;
  }
  if (fatal) return {std::nullopt, errors};

  std::set<std::pair<std::string, std::string>> seen_errors;
  // The base as written: a value it sets is checked even when every row or axis overrides it (a
  // negative beta' there is an error, not a default that happens to be unused). Only errors at values
  // the base holds count (a key it leaves to the rows is not missing), and only once its files were
  // admitted under the policy (the admission's own errors, files and costs, are the runs' to report).
  if (!rows.front().empty() || !axes.empty()) {
    PlannedScene base;
    try {
      base = ops.plan(spec["base"], ops.policy);
    } catch (const std::exception&) {}  // valid as written: what cannot be resolved is the runs' to report
    if (base.admitted)
      for (const auto& e : base.errors) {
        bool written = false;
        try {
          written = !e.path.empty() && spec["base"].contains(json::json_pointer(e.path));
        } catch (const json::exception&) {}
        if (!written) continue;
        if (seen_errors.insert({"/base" + e.path, e.message}).second) err("/base" + e.path, e.message);
      }
  }

  // Expand: rows x axis_0 x ... x axis_k (last fastest).
  std::map<std::string, int> static_by_hash;
  for (size_t n = 0; n < total; ++n) {
    std::vector<const Override*> overrides;
    size_t rest = n;
    std::vector<size_t> picks(axes.size());
    for (size_t k = axes.size(); k-- > 0;) {
      picks[k] = rest % axes[k].choices.size();
      rest /= axes[k].choices.size();
    }
    for (const auto& o : rows[rest]) overrides.push_back(&o);
    for (size_t k = 0; k < axes.size(); ++k) overrides.push_back(&axes[k].choices[picks[k]]);

    json scene = spec["base"];
    json point = json::object();
    bool set_ok = true;
    for (const Override* o : overrides) {
      try {
        scene[json::json_pointer(o->pointer)] = o->value;
        point[o->pointer] = o->value;
      } catch (const json::exception& e) {
        if (seen_errors.insert({o->location, "p"}).second)
          err(o->location, "cannot set scene path " + o->pointer + ": " + e.what());
        set_ok = false;
      }
    }
    if (!set_ok) continue;
    // An error inside a value a row or axis set is blamed on that value; an unknown key that a row or
    // axis path made (or an unknown block above it) on that path; anything else on the base.
    const json& base = spec["base"];
    const auto locate = [&](const PathError& e) {
      std::string where = "/base" + e.path;
      const bool unknown = e.message.rfind("unknown key", 0) == 0;
      for (const Override* o : overrides) {
        const bool in_base = base.contains(json::json_pointer(e.path.empty() ? "" : e.path));
        if (e.path == o->pointer) where = unknown ? o->path_location : o->location;
        else if (e.path.rfind(o->pointer + "/", 0) == 0) where = o->location + e.path.substr(o->pointer.size());
        else if (o->pointer.rfind(e.path + "/", 0) == 0 && !in_base) where = o->path_location;
      }
      return where;
    };
    const auto report = [&](const std::vector<PathError>& found) {
      for (const auto& e : found) {
        const std::string where = locate(e);
        if (seen_errors.insert({where, e.message}).second) err(where, e.message);
        set_ok = false;
      }
    };
    const std::string resolve_location = overrides.empty() ? "/base" : overrides.back()->location;
    PlannedScene planned;  // the one parse of this run: its errors, resolved form, labels, reference
    try {
      planned = ops.plan(std::move(scene), ops.policy);
    } catch (const std::exception& e) {  // valid, but it cannot be resolved (its static reference is not valid)
      if (errors.size() <= 200) err(resolve_location, std::string("scene cannot be resolved: ") + e.what());
      continue;
    }
    report(planned.errors);
    if (!set_ok || errors.size() > 200) continue;
    PlannedRun run;
    run.scene = std::move(planned.resolved);
    run.hash = run_hash(run.scene, ops.solver_version);
    run.labels = planned.labels.is_object() ? std::move(planned.labels) : json::object();
    run.labels["point"] = point;
    if (!planned.static_reference.is_null()) {
      const std::string h = run_hash(planned.static_reference, ops.solver_version);
      auto [it, inserted] = static_by_hash.try_emplace(h, static_cast<int>(plan.statics.size()));
      if (inserted) plan.statics.push_back({std::move(planned.static_reference), h});
      run.static_index = it->second;
    }
    plan.runs.push_back(std::move(run));
  }
  if (!errors.empty()) return {std::nullopt, errors};
  return {std::move(plan), {}};
}

}  // namespace shpb::runner
