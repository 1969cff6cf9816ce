// Scenes as data: JSON validation errors name their path, the resolved form round-trips, and the
// physics checks of the scenes: an elastic Brazilian disk's centre stress against 2P/(pi D t), and
// an elastic specimen between the bars in dynamic equilibrium.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "solver/run_scene.hpp"
#include "solver/io/scene_json.hpp"
#include "solver/scenes/scene_run.hpp"

using namespace shpb::solver;
using nlohmann::json;

namespace {

bool has_error(const std::vector<InputError>& errors, const std::string& path, const std::string& word) {
  for (const auto& e : errors)
    if (e.path == path && e.message.find(word) != std::string::npos) return true;
  return false;
}

// A coarse specimen (resolution scale 4: a few hundred particles, the paper's macroscopic
// properties), unbreakable when `elastic`.
json coarse_scene(const std::string& type, bool elastic) {
  json j = {{"type", type}, {"specimen", {{"resolution_scale", 4.0}}}};
  if (elastic) j["contact"] = {{"nb_N", 1e20}, {"sb_N", 1e20}};
  return j;
}

}  // namespace

TEST(SceneJson, ErrorsNameTheirPath) {
  json j = {{"type", "shpb_brazilian"},
            {"specimen", {{"radius_min_mm", "0.15"}, {"diamter_mm", 12.7}}},
            {"contact", {{"friction", -1.0}}},
            {"wave", {{"preset", "wave9"}}}};
  const auto errors = validate_scene(j);
  EXPECT_TRUE(has_error(errors, "/specimen/radius_min_mm", "expected a number"));
  EXPECT_TRUE(has_error(errors, "/specimen/diamter_mm", "unknown key"));
  EXPECT_TRUE(has_error(errors, "/contact/friction", "out of range"));
  EXPECT_TRUE(has_error(errors, "/wave/preset", "wave1"));
  EXPECT_EQ(errors.size(), 4u);
}

TEST(SceneJson, MissingCsvAndWrongSceneKeys) {
  json j = {{"type", "static_ucs"}, {"wave", {{"shape", "csv"}, {"file", "/nonexistent/pulse.csv"}}}};
  const auto errors = validate_scene(j);
  EXPECT_TRUE(has_error(errors, "/wave/file", "/nonexistent/pulse.csv"));
  EXPECT_TRUE(has_error(errors, "/wave", "static"));
  EXPECT_TRUE(has_error(validate_scene({{"type", "shpb_brazlian"}}), "/type", "shpb_brazilian"));
  EXPECT_TRUE(has_error(validate_scene({{"specimen", json::object()}}), "/type", "missing"));
  EXPECT_TRUE(has_error(
      validate_scene({{"type", "static_ucs"}, {"specimen", {{"radius_min_mm", 0.3}, {"radius_max_mm", 0.2}}}}),
      "/specimen/radius_min_mm", "exceeds"));
}

TEST(SceneJson, ResolvedFormRoundTrips) {
  for (const char* type : {"static_ucs", "static_brazilian", "shpb_brazilian", "shpb_compression"}) {
    const json resolved = resolve_scene({{"type", type}});
    EXPECT_EQ(resolve_scene(resolved), resolved) << type;
    EXPECT_TRUE(validate_scene(resolved).empty()) << type;
  }
  const json trapezoid = resolve_scene(
      {{"type", "shpb_brazilian"}, {"wave", {{"shape", "trapezoid"}, {"amplitude_MPa", 80.0}, {"rise_us", 40.0}}}});
  EXPECT_EQ(trapezoid["wave"]["amplitude_MPa"], 80.0);
  EXPECT_EQ(trapezoid["wave"]["rise_us"], 40.0);
  EXPECT_EQ(resolve_scene(trapezoid), trapezoid);
}

// The parser reads the kind table: every registered kind resolves and round-trips, and an unknown
// or missing type names them all.
TEST(SceneKinds, TheTableIsWhatTheParserReads) {
  for (const SceneKind* kind : scene_kinds()) {
    const json resolved = resolve_scene({{"type", kind->name}});
    EXPECT_EQ(resolved["type"], kind->name);
    EXPECT_EQ(resolve_scene(resolved), resolved) << kind->name;
    EXPECT_EQ(find_scene_kind(kind->name), kind);
    EXPECT_EQ(resolved.contains("loading"), kind->rig == TestRig::platens) << kind->name;
    // The default step by rig (scene.hpp default_dt_safety): 0.8 static, 0.4 SHPB.
    EXPECT_EQ(resolved["solver"]["dt_safety"].get<double>(), kind->rig == TestRig::bars ? 0.4 : 0.8) << kind->name;
    if (*kind->static_reference) {
      ASSERT_NE(find_scene_kind(kind->static_reference), nullptr) << kind->name;
      EXPECT_EQ(find_scene_kind(kind->static_reference)->rig, TestRig::platens) << kind->name;
    }
    EXPECT_TRUE(has_error(validate_scene({{"type", "no_such_kind"}}), "/type", kind->name)) << kind->name;
    EXPECT_TRUE(has_error(validate_scene(json::object()), "/type", kind->name)) << kind->name;
  }
  EXPECT_EQ(find_scene_kind("no_such_kind"), nullptr);
}

TEST(SceneJson, StaticReferenceSharesThePacking) {
  json a = {{"type", "shpb_brazilian"}, {"contact", {{"beta_n", 127000.0}}}, {"wave", {{"preset", "wave1"}}}};
  json b = {{"type", "shpb_brazilian"}, {"contact", {{"beta_n", 318000.0}}}, {"wave", {{"preset", "wave3"}}}};
  const json ra = static_reference_scene(a), rb = static_reference_scene(b);
  EXPECT_EQ(ra, rb);
  EXPECT_EQ(ra["type"], "static_brazilian");
  EXPECT_EQ(ra["contact"]["beta_n"], 0.0);
  EXPECT_EQ(static_reference_scene({{"type", "shpb_compression"}})["type"], "static_ucs");
  EXPECT_TRUE(static_reference_scene({{"type", "static_ucs"}}).is_null());
  // The reference takes the static default step whatever the SHPB run's step: SHPB runs at every
  // dt_safety share one static run (its strength does not depend on the step:
  // Convergence.StaticStrengthDoesNotDependOnTheStep).
  EXPECT_EQ(ra["solver"]["dt_safety"], kStaticDtSafety);
  a["solver"] = {{"dt_safety", 0.1}};
  EXPECT_EQ(static_reference_scene(a), ra);
}

// A scene is parsed once (plan_scene): its resolved form, labels and static reference, all derived
// from the typed scene, are what resolving the JSON again and again gave (the run hashes rest on
// them), and a scene's errors come back all at once.
TEST(SceneJson, PlanDerivesFromOneParseWhatTheJsonRoundTripsGave) {
  const std::vector<json> scenes = {
      {{"type", "shpb_brazilian"}, {"contact", {{"beta_n", 127000.0}}}, {"wave", {{"preset", "wave1"}}}},
      {{"type", "shpb_compression"},
       {"specimen", {{"resolution_scale", 3.0}, {"seed", 7}}},
       {"contact", {{"rate_velocity", "instantaneous"}, {"beta_s", 31.8e4}}},
       {"wave", {{"shape", "trapezoid"}, {"amplitude_MPa", 150.0}}},
       {"solver", {{"dt_safety", 0.1}}}},
      {{"type", "static_ucs"}, {"specimen", {{"diameter_mm", 10.1}, {"genesis_kn_MN_per_m", 3.3}}}},
      {{"type", "static_brazilian"}, {"loading", {{"platen_speed_m_per_s", 0.0333}}}}};
  for (const json& scene : scenes) {
    const ScenePlan p = plan_scene(scene, {}, CostLimits{});
    ASSERT_TRUE(p.errors.empty()) << scene;
    const json resolved = resolve_scene(scene);
    EXPECT_EQ(p.resolved.dump(), resolved.dump()) << scene;
    const json ref = static_reference_scene(resolved);
    EXPECT_EQ(p.static_reference.dump(), (ref.is_null() ? ref : resolve_scene(ref)).dump()) << scene;
    EXPECT_EQ(p.labels["type"], scene["type"]);
    EXPECT_EQ(p.labels["seed"], resolved["specimen"]["seed"]);
    EXPECT_EQ(p.labels["beta_n"], resolved["contact"]["beta_n"]);
    EXPECT_EQ(p.labels["beta_s"], resolved["contact"]["beta_s"]);
    std::vector<InputError> errors;
    EXPECT_EQ(p.cost.particles, estimate_cost(parse_scene(scene, errors)).particles);
  }
  const std::vector<json> waves = {"wave1", "trapezoid", nullptr, nullptr};
  for (std::size_t k = 0; k < scenes.size(); ++k)
    EXPECT_EQ(plan_scene(scenes[k], {}, CostLimits{}).labels["wave"], waves[k]) << scenes[k];
  const ScenePlan bad =
      plan_scene({{"type", "shpb_brazilian"}, {"contact", {{"beta_n", -1.0}, {"friction", "x"}}}}, {}, CostLimits{});
  EXPECT_TRUE(bad.admitted);
  EXPECT_TRUE(has_error(bad.errors, "/contact/beta_n", "out of range"));
  EXPECT_TRUE(has_error(bad.errors, "/contact/friction", "expected a number"));
  CostLimits tight;
  tight.particles = 10;
  const ScenePlan costly = plan_scene({{"type", "static_ucs"}}, {}, tight);
  EXPECT_FALSE(costly.admitted);
  EXPECT_TRUE(has_error(costly.errors, "/specimen", "particles"));
}

TEST(StaticBrazilian, ElasticCentreStressMatchesClosedForm) {
  std::vector<InputError> errors;
  const Scene scene = effective(parse_scene(coarse_scene("static_brazilian", true), errors));
  ASSERT_TRUE(errors.empty());
  ASSERT_LT(scene.specimen.radius_min, 0.61e-3);
  ASSERT_GT(scene.specimen.radius_min, 0.59e-3);
  World world = scene_world(scene, scene_genesis(scene));
  const Particles& p = world.particles;
  double lo = 1e9, hi = -1e9;
  for (std::size_t i = 0; i < p.size(); ++i) {
    lo = std::min(lo, p.x[i].x() - p.wall_radius[i]);
    hi = std::max(hi, p.x[i].x() + p.wall_radius[i]);
  }
  for (double side : {1.0, -1.0}) {
    PlaneWall w;
    w.point = Vec3(side > 0 ? lo : hi, 0, 0);
    w.normal = Vec3(side, 0, 0);
    w.velocity = 0.05 * w.normal;
    w.kn = scene.contact.kn;
    world.walls.push_back(w);
  }
  world.params.damping = 0.7;
  world.start();
  world.params.dt = choose_time_step(world, 0.8, 0.0).chosen_s;
  // Squeeze by 0.1 % of the diameter, then hold the platens and let the disk settle.
  while (world.walls[1].point.x() - world.walls[0].point.x() > (hi - lo) * 0.999) world.step();
  for (auto& w : world.walls) w.velocity.setZero();
  for (int k = 0; k < 3000; ++k) world.step();
  const double P = 0.5 * (std::abs(world.walls[0].force.x()) + std::abs(world.walls[1].force.x()));
  const double D = scene.specimen.diameter, t = scene.specimen.thickness;
  const Eigen::Matrix3d sigma = contact_stress(world, Vec3::Zero(), 0.3 * 0.5 * D, t);
  const double closed = 2.0 * P / (std::numbers::pi * D * t);
  EXPECT_GT(P, 0.0);
  EXPECT_NEAR(sigma(1, 1), closed, 0.10 * closed) << "P = " << P << " N";
}

TEST(ShpbElastic, FaceForcesAgreeUnderASlowPulse) {
  json j = coarse_scene("shpb_brazilian", true);
  j["wave"] = {{"shape", "half_sine"}, {"amplitude_MPa", 20.0}, {"duration_us", 300.0}};
  const json r = run_scene(j, RunOptions{});
  EXPECT_LT(r["equilibrium_error"].get<double>(), 0.15);
  EXPECT_TRUE(r["equilibrium_ok"].get<bool>());
  EXPECT_EQ(r["bonds_broken_tension"].get<int>() + r["bonds_broken_shear"].get<int>(), 0);
  EXPECT_LT(r["energy_error"].get<double>(), 0.02);
}

TEST(ShpbRun, WritesResultAndH5) {
  const auto dir = std::filesystem::temp_directory_path() / "shpb_test_run";
  std::filesystem::remove_all(dir);
  json j = coarse_scene("shpb_brazilian", false);
  j["wave"] = {{"preset", "wave2"}};
  RunOptions options;
  options.out_dir = dir;
  options.static_strength_MPa = 10.0;
  const json r = run_scene(j, options);
  EXPECT_TRUE(std::filesystem::exists(dir / "run.h5"));
  std::ifstream in(dir / "result.json");
  const json stored = json::parse(in);
  EXPECT_EQ(stored["dynamic_strength_MPa"], r["dynamic_strength_MPa"]);
  EXPECT_GT(r["dynamic_strength_MPa"].get<double>(), 0.0);
  EXPECT_NEAR(r["DIF"].get<double>(), r["dynamic_strength_MPa"].get<double>() / 10.0, 1e-12);
  for (const char* key :
       {"scene", "particles", "contacts", "bonds", "bonds_broken_tension", "bonds_broken_shear", "steps", "dt_s",
        "dt_limited_by", "wall_s", "energy_error", "exponent_bounded", "strain_rate_1_per_s", "strain_rate_2_per_s",
        "strain_rate_3_per_s", "loading_rate_GPa_per_s", "equilibrium_error", "equilibrium_ok"})
    EXPECT_TRUE(r.contains(key)) << key;
  EXPECT_GT(r["bonds_broken_tension"].get<int>(), r["bonds_broken_shear"].get<int>());
  std::filesystem::remove_all(dir);
}

// The load-drop rule ends the particle window once the specimen has failed. Everything the analysis
// takes lies before the peak of F_b, and the steps up to the sleep are the same, so a run with the
// rule must give exactly the numbers of the full window while stepping the particles for less time.
TEST(ShpbRun, FailureEndsTheWindowEarlyWithTheFullWindowsNumbers) {
  for (const char* type : {"shpb_brazilian", "shpb_compression"}) {
    json j = coarse_scene(type, false);
    j["wave"] = {{"preset", "wave2"}};
    j["contact"] = {{"beta_n", 318000.0}, {"beta_s", 318000.0}};
    RunOptions options;
    options.static_strength_MPa = 10.0;
    const json early = run_scene(j, options);
    j["bars"] = {{"stop_drop", 0.0}};
    const json full = run_scene(j, options);
    SCOPED_TRACE(type);
    EXPECT_EQ(early["particle_window_end"], "load_drop");
    EXPECT_EQ(full["particle_window_end"], "tail");
    EXPECT_LT(early["particle_window_us"].get<double>(), 0.8 * full["particle_window_us"].get<double>());
    EXPECT_LT(early["steps"].get<double>(), full["steps"].get<double>());
    for (const char* key : {"dynamic_strength_MPa", "strain_rate_1_per_s", "strain_rate_2_per_s", "strain_rate_3_per_s",
                            "loading_rate_GPa_per_s", "equilibrium_error", "peak_time_us"})
      EXPECT_EQ(early[key].get<double>(), full[key].get<double>()) << key;
    EXPECT_EQ(early["dif_is_lower_bound"], full["dif_is_lower_bound"]);
  }
}

// The contact defaults by resolution scale (calibrated_contacts()): at scale 3 and coarser exactly
// the scale-3 calibration of solver 0.2.0 (so those scenes, their run hashes and results are
// unchanged), at the paper's resolution (scale 1 and finer) the set searched there, in between each
// parameter geometric in log s; a key the scene gives wins.
TEST(SceneJson, ContactDefaultsFollowTheResolutionScale) {
  auto contact_at = [](double s, json contact = json::object()) {
    json j = {{"type", "static_brazilian"}, {"specimen", {{"resolution_scale", s}}}, {"contact", contact}};
    return resolve_scene(j).at("contact");
  };
  for (double s : {3.0, 4.0, 6.0}) {
    const json c = contact_at(s);
    EXPECT_EQ(c.at("kn_MN_per_m").get<double>(), 7.0) << s;
    EXPECT_EQ(c.at("ks_MN_per_m").get<double>(), 2.57) << s;
    EXPECT_EQ(c.at("nb_N").get<double>(), 0.95) << s;
    EXPECT_EQ(c.at("sb_N").get<double>(), 5.5) << s;
  }
  const CalibratedContact fine = calibrated_contacts().front();
  ASSERT_EQ(fine.resolution_scale, 1.0);
  for (double s : {1.0, 0.5}) {
    const json c = contact_at(s);
    EXPECT_DOUBLE_EQ(c.at("kn_MN_per_m").get<double>(), fine.kn / 1e6) << s;
    EXPECT_DOUBLE_EQ(c.at("ks_MN_per_m").get<double>(), fine.ks / 1e6) << s;
    EXPECT_DOUBLE_EQ(c.at("nb_N").get<double>(), fine.nb) << s;
    EXPECT_DOUBLE_EQ(c.at("sb_N").get<double>(), fine.sb) << s;
  }
  const double w = std::log(2.0) / std::log(3.0);  // s = 2 between the entries at 1 and 3
  EXPECT_NEAR(contact_at(2.0).at("kn_MN_per_m").get<double>(), fine.kn / 1e6 * std::pow(7.0e6 / fine.kn, w), 1e-12);
  EXPECT_NEAR(contact_at(2.0).at("sb_N").get<double>(), fine.sb * std::pow(5.5 / fine.sb, w), 1e-12);
  EXPECT_EQ(contact_at(1.0, {{"kn_MN_per_m", 9.0}}).at("kn_MN_per_m").get<double>(), 9.0);
  EXPECT_DOUBLE_EQ(contact_at(1.0, {{"kn_MN_per_m", 9.0}}).at("nb_N").get<double>(), fine.nb);
}
