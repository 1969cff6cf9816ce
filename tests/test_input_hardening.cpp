// Inputs from outside, on the solver and the study planner: wave files are read only when regular
// and small (FIFO, /dev/zero, oversized refused fast), their errors never quote their text, samples
// can come inline, the run identity covers a wave file's content (a changed file is a new run), a
// changed packing cache file is not reused, every scene's cost is estimated and limited before any
// work, out-of-range numbers and duplicate keys are refused by JSON pointer, and study errors point
// at the study entry that caused them.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>

#include "tests/service_test_util.hpp"
#include "runner/bounded_json.hpp"
#include "runner/run_hash.hpp"
#include "runner/store.hpp"
#include "runner/study.hpp"
#include "solver/run_scene.hpp"

using namespace shpb::solver;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

using shpb::testing::TempDir;  // a fresh folder under /tmp, removed with its contents

void write(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The error at `path` (empty when none).
std::string error_at(const std::vector<InputError>& errors, const std::string& path) {
  for (const auto& e : errors)
    if (e.path == path) return e.message;
  return "";
}

json csv_scene(const std::string& file) {
  return {{"type", "shpb_brazilian"}, {"wave", {{"shape", "csv"}, {"file", file}}}};
}

// A wave file must be refused within `limit_s`, at /wave/file, with each of `words` in the message.
void expect_refused(const std::string& file, const std::vector<std::string>& words, double limit_s = 2.0) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto errors = validate_scene(csv_scene(file));
  const double took = seconds_since(t0);
  EXPECT_LT(took, limit_s) << file;
  const std::string message = error_at(errors, "/wave/file");
  ASSERT_FALSE(message.empty()) << file;
  for (const auto& w : words) EXPECT_NE(message.find(w), std::string::npos) << message;
}

// The solver behind runner::SceneOps, as api/solver_ops.cpp wires it.
shpb::runner::SceneOps solver_ops(const fs::path& base_dir) {
  shpb::runner::SceneOps ops;
  ops.solver_version = kSolverVersion;
  ops.plan = [](json scene, const shpb::runner::InputPolicy& p) {
    CostLimits limits;
    for (const auto& [k, v] : p.limits) set_cost_limit(limits, k, v);
    ScenePlan plan = plan_scene(std::move(scene), {p.base_dir, p.root, p.files_allowed, p.refusal}, limits);
    shpb::runner::PlannedScene out;
    for (const auto& e : plan.errors) out.errors.push_back({e.path, e.message});
    out.admitted = plan.admitted;
    out.resolved = plan.resolved;
    out.labels = plan.labels;
    out.static_reference = plan.static_reference;
    out.cost_estimate = cost_estimate_json(plan.cost);
    return out;
  };
  ops.policy.files_allowed = true;
  ops.policy.base_dir = base_dir.string();
  ops.results.dynamic_strength = {"dynamic_strength_MPa", "MPa"};
  ops.results.static_strength = {"peak_stress_MPa", "MPa"};
  ops.results.strain_rate_1 = {"strain_rate_1_per_s", "1/s"};
  ops.results.strain_rate_2 = {"strain_rate_2_per_s", "1/s"};
  ops.results.strain_rate_3 = {"strain_rate_3_per_s", "1/s"};
  ops.results.loading_rate = {"loading_rate_GPa_per_s", "GPa/s"};
  ops.results.equilibrium_error = {"equilibrium_error", "1"};
  ops.results.equilibrium_ok = {"equilibrium_ok", "bool"};
  ops.results.wall_time = {"wall_s", "s"};
  ops.results.energy_error = {"energy_error", "1"};
  return ops;
}

std::string first_error_path(const shpb::runner::StudyParse& p) { return p.errors.empty() ? "" : p.errors[0].path; }

}  // namespace

// --- wave files: only regular files under the limits, errors without their text ---

TEST(WaveFileLimits, FifoIsRefusedWithoutBlocking) {
  TempDir dir;
  const fs::path fifo = dir.path / "pulse.csv";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  expect_refused(fifo.string(), {"not a regular file", "FIFO"});
}

TEST(WaveFileLimits, DevZeroIsRefused) { expect_refused("/dev/zero", {"/dev/zero", "not a regular file"}); }

TEST(WaveFileLimits, OversizedFileIsRefusedByItsSize) {
  TempDir dir;
  const fs::path big = dir.path / "big.csv";
  write(big, "");
  fs::resize_file(big, 10'000'000);  // the size of a 10^6-row CSV, sparse
  expect_refused(big.string(), {"10000000 bytes", "the limit is 2097152 bytes"});
}

TEST(WaveFileLimits, TooManyRowsAreRefusedNamingTheLimit) {
  TempDir dir;
  std::string text;
  for (int i = 0; i <= 50000; ++i) text += std::to_string(i) + ",1\n";
  write(dir.path / "rows.csv", text);
  expect_refused((dir.path / "rows.csv").string(), {"line 50001", "more than 50000 data rows"});
}

TEST(WaveFileLimits, AFolderIsRefused) {
  TempDir dir;
  expect_refused(dir.path.string(), {"is a folder"});
}

TEST(WaveFileLimits, ErrorsNeverQuoteTheFile) {
  TempDir dir;
  write(dir.path / "secret.csv", "DB_PASSWORD=hunter2,x\n");
  const std::string m = error_at(validate_scene(csv_scene((dir.path / "secret.csv").string())), "/wave/file");
  EXPECT_NE(m.find("line 1: column time_us: not a number"), std::string::npos) << m;
  EXPECT_EQ(m.find("hunter2"), std::string::npos) << m;
  EXPECT_EQ(m.find("DB_PASSWORD"), std::string::npos) << m;
  write(dir.path / "late.csv", "0,0\n5,1\nsecret-42,1\n");
  const std::string late = error_at(validate_scene(csv_scene((dir.path / "late.csv").string())), "/wave/file");
  EXPECT_NE(late.find("line 3: column time_us: not a number"), std::string::npos) << late;
  EXPECT_EQ(late.find("secret"), std::string::npos) << late;
}

// --- inline samples ---

TEST(InlineSamples, SameBitsAsTheCsvFile) {
  TempDir dir;
  write(dir.path / "p.csv", "time_us,stress_MPa\n0,0\n33.3,120.7\n100,250.1\n170,0\n");
  std::vector<InputError> e1, e2;
  const Scene from_file = parse_scene(csv_scene((dir.path / "p.csv").string()), e1);
  const Scene inline_s =
      parse_scene({{"type", "shpb_brazilian"},
                   {"wave", {{"shape", "csv"}, {"samples", {{0, 0}, {33.3, 120.7}, {100, 250.1}, {170, 0}}}}}},
                  e2);
  ASSERT_TRUE(e1.empty() && e2.empty());
  const auto& a = std::get<Measured>(from_file.shpb.bars.wave);
  const auto& b = std::get<Measured>(inline_s.shpb.bars.wave);
  ASSERT_EQ(a.times_s.size(), 4u);
  EXPECT_EQ(a.times_s, b.times_s);  // exact: the same conversion of the same doubles
  EXPECT_EQ(a.stresses_Pa, b.stresses_Pa);
  // The resolved form carries the samples and reads back to the same scene without the file.
  json resolved = resolve_scene(csv_scene((dir.path / "p.csv").string()));
  EXPECT_EQ(resolved["wave"]["samples"].size(), 4u);
  fs::remove(dir.path / "p.csv");
  EXPECT_EQ(resolve_scene(resolved), resolved);
}

TEST(InlineSamples, CountAndShapeAreBounded) {
  json many = json::array();
  for (int i = 0; i <= 50000; ++i) many.push_back({i, 1.0});
  const auto errors = validate_scene({{"type", "shpb_brazilian"}, {"wave", {{"shape", "csv"}, {"samples", many}}}});
  EXPECT_NE(error_at(errors, "/wave/samples").find("50001 samples: the limit is 50000"), std::string::npos);
  const auto bad =
      validate_scene({{"type", "shpb_brazilian"}, {"wave", {{"shape", "csv"}, {"samples", {{0, 0}, {1, "x"}}}}}});
  EXPECT_NE(error_at(bad, "/wave/samples/1").find("expected [time_us, stress_MPa]"), std::string::npos);
  const auto order =
      validate_scene({{"type", "shpb_brazilian"}, {"wave", {{"shape", "csv"}, {"samples", {{0, 0}, {5, 1}, {5, 2}}}}}});
  EXPECT_NE(error_at(order, "/wave/samples").find("sample 2"), std::string::npos);
}

// --- run identity: the content of a wave file, not its path ---

TEST(RunIdentity, ChangedWaveFileIsANewRunAndNotReused) {
  TempDir dir;
  write(dir.path / "pulse.csv", "0,0\n50,18.1\n100,0\n");
  const json study = {{"name", "csv"},
                      {"base",
                       {{"type", "shpb_brazilian"},
                        {"specimen", {{"resolution_scale", 6}}},
                        {"wave", {{"shape", "csv"}, {"file", "pulse.csv"}}}}}};
  const auto ops = solver_ops(dir.path);  // relative to the study file's folder
  const auto first = shpb::runner::plan_study(study, ops);
  ASSERT_TRUE(first.plan) << first_error_path(first);
  shpb::runner::Store store(dir.path / "data", ops.results);
  EXPECT_EQ(store.catalog().submit(*first.plan).new_runs, 2);  // the run and its static reference
  const auto same = shpb::runner::plan_study(study, ops);
  EXPECT_EQ(same.plan->runs[0].hash, first.plan->runs[0].hash);
  EXPECT_EQ(store.catalog().submit(*same.plan).new_runs, 0);  // same content: reused

  write(dir.path / "pulse.csv", "0,0\n50,600\n100,0\n");  // same path, a 600 MPa pulse
  const auto changed = shpb::runner::plan_study(study, ops);
  ASSERT_TRUE(changed.plan);
  EXPECT_NE(changed.plan->runs[0].hash, first.plan->runs[0].hash);
  EXPECT_EQ(changed.plan->runs[0].scene["wave"]["samples"][1][1].get<double>(), 600.0);
  EXPECT_EQ(store.catalog().submit(*changed.plan).new_runs, 1);  // not the stored 18.1 MPa run
}

// --- the packing cache is keyed by content ---

TEST(PackingCache, ChangedOrCorruptFileIsNotReused) {
  TempDir dir;
  const json scene = {
      {"type", "static_brazilian"}, {"specimen", {{"resolution_scale", 6}}}, {"loading", {{"max_strain", 0.002}}}};
  RunOptions o;
  o.packing_cache = dir.path / "packings";
  const json r1 = run_scene(scene, o);
  EXPECT_FALSE(r1["packing"]["cached"].get<bool>());
  const json r2 = run_scene(scene, o);
  EXPECT_TRUE(r2["packing"]["cached"].get<bool>());
  EXPECT_EQ(r2["peak_stress_MPa"], r1["peak_stress_MPa"]);
  // Flip one byte of the cached file: it no longer matches its content hash and is made again.
  fs::path file;
  for (const auto& e : fs::directory_iterator(o.packing_cache))
    if (e.path().extension() == ".h5") file = e.path();  // not the packing's lock file
  ASSERT_FALSE(file.empty());
  {
    std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(-100, std::ios::end);
    const char c = static_cast<char>(f.get());
    f.seekp(-100, std::ios::end);
    f.put(static_cast<char>(c ^ 0x5a));
  }
  const json r3 = run_scene(scene, o);
  EXPECT_FALSE(r3["packing"]["cached"].get<bool>());
  EXPECT_EQ(r3["peak_stress_MPa"], r1["peak_stress_MPa"]);  // bit-identical: the same genesis
  // The estimate is in result.json, and near what the run did.
  const double particles = r1["cost_estimate"]["particles"].get<double>();
  const double made = r1["particles"].get<double>();
  EXPECT_GT(particles, 0.5 * made);
  EXPECT_LT(particles, 2.0 * made);
}

// --- cost limits, before any work ---

namespace {

// run_scene with default limits must refuse `scene` in under a second naming `path`, the estimate
// and the limit; with `raise` the same check passes.
void expect_cost_refused(const json& scene, const std::string& path, const std::string& name,
                         const std::string& raise_to) {
  RunOptions o;
  o.limits = CostLimits{};
  const auto t0 = std::chrono::steady_clock::now();
  try {
    (void)run_scene(scene, o);
    FAIL() << "not refused: " << scene.dump();
  } catch (const SceneError& e) {
    EXPECT_LT(seconds_since(t0), 1.0);
    const std::string m = error_at(e.errors(), path);
    EXPECT_NE(m.find("the run would need about"), std::string::npos) << m;
    EXPECT_NE(m.find(name), std::string::npos) << m;
    EXPECT_NE(m.find("the limit is"), std::string::npos) << m;
  }
  std::vector<InputError> errors;
  const Scene s = parse_scene(scene, errors);
  ASSERT_TRUE(errors.empty());
  CostLimits raised;
  set_cost_limit(raised, name, std::stod(raise_to));
  set_cost_limit(raised, "memory_bytes", 1e300);
  if (name != "steps") set_cost_limit(raised, "steps", 1e300);
  EXPECT_EQ(error_at(check_cost(estimate_cost(s), raised), path), "") << name << " raised to " << raise_to;
}

}  // namespace

TEST(CostLimits, TinyBarElementsAreRefusedFast) {
  // 3.05 m of bars at 1.5e-6 mm: 2e9 elements.
  expect_cost_refused({{"type", "shpb_brazilian"}, {"bars", {{"element_length_mm", 1.5e-6}}}},
                      "/bars/element_length_mm", "bar_elements", "3e9");
}

TEST(CostLimits, TinyTimeStepIsRefusedFast) {
  expect_cost_refused({{"type", "shpb_brazilian"}, {"solver", {{"dt_s", 1e-300}}}}, "/solver/dt_s", "steps", "1e305");
}

TEST(CostLimits, HugeSpecimenIsRefusedFast) {
  // Just under the rough 3e6-sphere sanity bound of validate(): about 2.8e6 spheres.
  expect_cost_refused({{"type", "static_brazilian"}, {"specimen", {{"radius_min_mm", 0.05}, {"radius_max_mm", 0.054}}}},
                      "/specimen", "particles", "3e6");
}

TEST(CostLimits, PaperScenesPassTheDefaults) {
  for (const char* type : {"static_ucs", "static_brazilian", "shpb_brazilian", "shpb_compression"}) {
    std::vector<InputError> errors;
    const Scene s = parse_scene({{"type", type}, {"specimen", {{"preset", "paper"}}}}, errors);
    ASSERT_TRUE(errors.empty());
    const CostEstimate e = estimate_cost(s);
    EXPECT_TRUE(check_cost(e, CostLimits{}).empty()) << type;
    EXPECT_GT(e.particles, 30000) << type;  // the paper's specimen: 55,403
    EXPECT_LT(e.particles, 100000) << type;
  }
}

// --- numbers, duplicates, messages ---

TEST(BoundedJson, OutOfRangeNumberAndDuplicateKeysNameTheirPointer) {
  std::string where;
  EXPECT_THROW(shpb::runner::parse_bounded_json(std::string(R"({"solver": {"dt_s": 1e309}})"), &where),
               json::parse_error);
  EXPECT_EQ(where, "/solver/dt_s");
  where.clear();
  EXPECT_THROW(shpb::runner::parse_bounded_json(std::string(R"({"a": [1, {"b": [2, -1e400]}]})"), &where),
               json::parse_error);
  EXPECT_EQ(where, "/a/1/b/1");
  where.clear();
  try {
    (void)shpb::runner::parse_bounded_json(std::string(R"({"specimen": {"seed": 1, "seed": 2}})"), &where);
    FAIL();
  } catch (const json::parse_error& e) {
    EXPECT_NE(std::string(e.what()).find("/specimen/seed: duplicate key"), std::string::npos) << e.what();
  }
  EXPECT_EQ(where, "/specimen/seed");
  // Valid documents are what json::parse makes of them.
  const std::string text = R"({"a": [1, 2.5, {"b": null, "c": [true, "x"]}], "d": {}, "e": []})";
  EXPECT_EQ(shpb::runner::parse_bounded_json(text), json::parse(text));
}

TEST(SceneMessages, RadiiAreQuotedAsWritten) {
  const auto errors =
      validate_scene({{"type", "static_ucs"},
                      {"specimen", {{"radius_min_mm", 0.3}, {"radius_max_mm", 0.2}, {"resolution_scale", 8}}}});
  const std::string m = error_at(errors, "/specimen/radius_min_mm");
  EXPECT_NE(m.find("radius_min_mm 0.3 exceeds radius_max_mm 0.2"), std::string::npos) << m;
  EXPECT_EQ(m.find("2.4"), std::string::npos) << m;
}

// --- study errors point at the entry that caused them ---

TEST(StudyErrors, PointAtTheStudyEntry) {
  TempDir dir;
  const auto ops = solver_ops(dir.path);
  const json base = {{"type", "static_ucs"}, {"specimen", {{"resolution_scale", 6}}}};
  // An unknown path in an axis: the axis's path, not /base.
  auto p = shpb::runner::plan_study({{"base", base}, {"axes", {{{"path", "specimen.sed"}, {"values", {1, 2}}}}}}, ops);
  EXPECT_EQ(first_error_path(p), "/axes/0/path");
  p = shpb::runner::plan_study({{"base", base}, {"axes", {{{"path", "specimn.seed"}, {"values", {1}}}}}}, ops);
  EXPECT_EQ(first_error_path(p), "/axes/0/path");
  // A bad value in an axis: that value.
  p = shpb::runner::plan_study({{"base", base}, {"axes", {{{"path", "specimen.seed"}, {"values", {1, -2}}}}}}, ops);
  EXPECT_EQ(first_error_path(p), "/axes/0/values/1");
  // Too many rows in a study with no axes: /rows.
  json rows = json::array();
  for (int i = 0; i <= shpb::runner::kMaxRunsPerStudy; ++i) rows.push_back({{"specimen.seed", i}});
  p = shpb::runner::plan_study({{"base", base}, {"rows", rows}}, ops);
  EXPECT_EQ(first_error_path(p), "/rows");
  // A duplicate key in the study text: its pointer.
  p = shpb::runner::plan_study_text(R"({"base": {"type": "static_ucs", "type": "static_brazilian"}})", ops);
  EXPECT_EQ(first_error_path(p), "/base/type");
  p = shpb::runner::plan_study_text(R"({"base": {"type": "static_ucs", "solver": {"dt_s": 1e309}}})", ops);
  EXPECT_EQ(first_error_path(p), "/base/solver/dt_s");
  // A wave file that is not there: the row that named it.
  p = shpb::runner::plan_study(
      {{"base", {{"type", "shpb_brazilian"}}}, {"rows", {{{"wave.shape", "csv"}, {"wave.file", "absent.csv"}}}}}, ops);
  EXPECT_EQ(first_error_path(p), "/rows/0/wave.file");
  // A cost over the limit in a study: refused, and raised by the policy.
  json tiny = {{"base", {{"type", "shpb_brazilian"}, {"solver", {{"dt_s", 1e-300}}}}}};
  p = shpb::runner::plan_study(tiny, ops);
  EXPECT_EQ(first_error_path(p), "/base/solver/dt_s");
  auto raised = ops;
  raised.policy.limits = {{"steps", 1e305}, {"memory_bytes", 1e305}};
  p = shpb::runner::plan_study(tiny, raised);
  EXPECT_TRUE(p.plan) << first_error_path(p);
}
