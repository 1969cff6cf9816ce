// tests/fake_scene_ops: see fake_scene_ops.hpp.
#include "tests/fake_scene_ops.hpp"
#include "tests/synthetic_run_h5.hpp"
#include "solver/io/result_keys.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

namespace shpb::testing {

using nlohmann::json;

namespace {

void check_keys(const json& obj, const std::string& path, const std::set<std::string>& known,
                std::vector<runner::PathError>& errors) {
  for (const auto& [k, v] : obj.items())
    if (!known.count(k)) errors.push_back({path + "/" + k, "unknown key"});
}

std::vector<runner::PathError> validate(const json& s) {
  std::vector<runner::PathError> e;
  if (!s.is_object()) return {{"", "expected an object"}};
  check_keys(s, "", {"type", "wave", "contact", "specimen", "fake"}, e);
  const std::string type = s.value("type", "");
  if (type != "fake" && type != "fake_static") e.push_back({"/type", "expected \"fake\" or \"fake_static\""});
  if (s.contains("wave")) {
    if (!s["wave"].is_object()) e.push_back({"/wave", "expected an object"});
    else {
      check_keys(s["wave"], "/wave", {"preset"}, e);
      const json& p = s["wave"].value("preset", json("wave1"));
      if (!p.is_string() || (p != "wave1" && p != "wave2" && p != "wave3"))
        e.push_back({"/wave/preset", "unknown wave preset " + p.dump() + " (expected wave1, wave2, wave3)"});
    }
  }
  if (s.contains("contact")) {
    check_keys(s["contact"], "/contact", {"beta_n", "beta_s"}, e);
    for (const char* k : {"beta_n", "beta_s"})
      if (s["contact"].contains(k) && (!s["contact"][k].is_number() || s["contact"][k].get<double>() < 0))
        e.push_back({std::string("/contact/") + k, "expected a number >= 0, got " + s["contact"][k].dump()});
  }
  if (s.contains("specimen")) {
    check_keys(s["specimen"], "/specimen", {"seed", "resolution_scale"}, e);
    if (s["specimen"].contains("seed") && !s["specimen"]["seed"].is_number_integer())
      e.push_back({"/specimen/seed", "expected an integer"});
    if (s["specimen"].contains("resolution_scale") &&
        (!s["specimen"]["resolution_scale"].is_number() || !(s["specimen"]["resolution_scale"].get<double>() > 0)))
      e.push_back({"/specimen/resolution_scale", "expected a number > 0"});
  }
  if (s.contains("fake"))
    check_keys(
        s["fake"], "/fake",
        {"sleep_s", "strength", "crash", "hang", "nan", "no_strength", "throw", "h5", "h5_bytes", "file", "file_text"},
        e);
  return e;
}

// "fake": {"file": F} is read under the policy into "file_text" (as a wave CSV is inlined), so the
// run's hash covers the file's content.
std::vector<runner::PathError> admit(json& s, const runner::InputPolicy& policy) {
  if (!s.is_object() || !s.contains("fake") || !s["fake"].is_object() || !s["fake"].contains("file")) return {};
  if (!s["fake"]["file"].is_string()) return {{"/fake/file", "expected a file name"}};
  if (!policy.files_allowed) return {{"/fake/file", "file paths are not accepted here: " + policy.refusal}};
  std::filesystem::path p = s["fake"]["file"].get<std::string>();
  if (p.is_relative() && !policy.base_dir.empty()) p = std::filesystem::path(policy.base_dir) / p;
  std::ifstream in(p);
  if (!in) return {{"/fake/file", "cannot read the file"}};
  std::stringstream text;
  text << in.rdbuf();
  s["fake"]["file_text"] = text.str();
  return {};
}

json resolve(const json& s) {
  json r = s;
  if (!r.contains("wave")) r["wave"] = json::object();
  if (!r["wave"].contains("preset")) r["wave"]["preset"] = "wave1";
  for (const char* k : {"beta_n", "beta_s"})
    if (!r["contact"].contains(k)) r["contact"][k] = 0;
  if (!r["specimen"].contains("seed")) r["specimen"]["seed"] = 1;
  if (!r["fake"].contains("sleep_s")) r["fake"]["sleep_s"] = 0.0;
  if (!r["fake"].contains("strength")) r["fake"]["strength"] = r["type"] == "fake" ? 20.0 : 10.0;
  return r;
}

json static_reference(const json& s) {
  if (s.value("type", "") != "fake") return nullptr;
  return {{"type", "fake_static"}, {"specimen", {{"seed", s["specimen"]["seed"]}}}, {"fake", {{"strength", 10.0}}}};
}

json compute(const json& s, const runner::ComputeContext& ctx) {
  if (const char* log = std::getenv("SHPB_FAKE_LOG")) {
    const std::string line = std::to_string(ctx.run_id) + " " + ctx.lease_token + " " + std::to_string(ctx.attempt) +
                             " " + std::to_string(getpid()) + "\n";
    const int fd = open(log, O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      [[maybe_unused]] auto n = write(fd, line.data(), line.size());
      close(fd);
    }
  }
  const json& f = s["fake"];
  std::this_thread::sleep_for(std::chrono::duration<double>(f.value("sleep_s", 0.0)));
  if (f.value("crash", false)) std::abort();
  if (f.value("hang", false))
    while (true) std::this_thread::sleep_for(std::chrono::seconds(1));
  if (f.value("throw", false)) throw std::runtime_error("fake solver failure");
  // "h5": true (or a number of breaks, 40 by default): a real run.h5 with known signals
  // (tests/synthetic_run_h5.hpp), so run figures work.
  const int breaks = f.contains("h5") && f["h5"].is_number_unsigned() ? f["h5"].get<int>()
                     : f.value("h5", json(false)) == true             ? 40
                                                                      : 0;
  if (breaks > 0)
    write_synthetic_run_h5(
        ctx.out_dir / "run.h5",
        {s["type"] == "fake" ? "shpb_brazilian" : "static_ucs", s, {}, breaks, f.value("strength", 10.0)});
  else if (f.contains("h5_bytes") && f["h5_bytes"].is_number_unsigned())  // a large upload
    std::ofstream(ctx.out_dir / "run.h5") << std::string(f["h5_bytes"].get<std::size_t>(), 'h');
  else std::ofstream(ctx.out_dir / "run.h5") << "token " << ctx.lease_token << "\n";
  const double strength = f.value("strength", 10.0);
  namespace K = shpb::solver::result_keys;
  json r = {{"scene", s},
            {K::kWallTime, 0.5},
            {K::kEnergyError, 0.01},
            {"lease_token", ctx.lease_token},
            {"attempt", ctx.attempt},
            {"threads", ctx.threads}};
  // "no_strength": true leaves out the strength the run's kind exists for (a solver that forgot it).
  const bool no_strength = f.value("no_strength", false);
  if (s["type"] == "fake_static") {
    if (!no_strength) r[K::kPeakStress] = strength;
  } else {
    const std::string w = s["wave"]["preset"];
    const double wave = w == "wave1" ? 1 : w == "wave2" ? 2 : 3;
    // A known resolution dependence: the rate term shrinks as 1 / (1 + 0.12 (4 - s)) at scale s (the
    // same beta' gives a smaller DIF with finer particles; unit factor without a scale).
    const double scale = s["specimen"].value("resolution_scale", 4.0);
    const double rate_term = s["contact"]["beta_n"].get<double>() / 1e6 / (1 + 0.12 * (4 - scale));
    if (!no_strength) r[K::kDynamicStrength] = f.value("nan", false) ? std::nan("") : strength * (1 + rate_term);
    r[K::kStrainRate1] = 10 * wave;
    r[K::kStrainRate2] = 20 * wave;
    r[K::kStrainRate3] = 30 * wave;
    r[K::kLoadingRate] = 100 * wave;
    r[K::kEquilibriumError] = 0.05 * wave;
    r[K::kEquilibriumOk] = wave < 3;
    r[K::kDifIsLowerBound] = wave == 3 && s["contact"]["beta_n"].get<double>() >= 1e6;
    if (r[K::kDifIsLowerBound]) r[K::kDifBoundReason] = "the fake pulse set the peak";
  }
  return r;
}

json labels(const json& s) {
  json l = json::object();
  const auto get = [&](const char* ptr) -> json {
    const json::json_pointer p(ptr);
    return s.contains(p) ? s.at(p) : json();
  };
  l["wave"] = get("/wave/preset");
  l["beta_n"] = get("/contact/beta_n");
  l["beta_s"] = get("/contact/beta_s");
  l["seed"] = get("/specimen/seed");
  l["type"] = get("/type");
  return l;
}

// The planner's one call, as the real solver's (api/solver_ops.cpp): the files admitted, else the
// scene's errors, else its resolved form, labels and resolved static reference.
runner::PlannedScene plan(json s, const runner::InputPolicy& policy) {
  runner::PlannedScene p;
  p.errors = admit(s, policy);
  if (!p.errors.empty()) {
    p.admitted = false;
    return p;
  }
  p.errors = validate(s);
  if (!p.errors.empty()) return p;
  p.resolved = resolve(s);
  p.labels = labels(p.resolved);
  const json ref = static_reference(p.resolved);
  p.static_reference = ref.is_null() ? ref : resolve(ref);
  return p;
}

}  // namespace

runner::ResultSchema fake_result_schema() { return runner::result_keys_schema(); }

runner::SceneOps fake_scene_ops() {
  runner::SceneOps ops;
  ops.solver_version = "fake-1";
  ops.plan = plan;
  ops.compute = compute;
  ops.results = fake_result_schema();
  return ops;
}

}  // namespace shpb::testing
