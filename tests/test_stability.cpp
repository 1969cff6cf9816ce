// Stability on stiff and extreme cases (ctest label "stability"): every case either ends
// with finite, sensible numbers or stops with a clear diagnostic; no NaN or infinity reaches a
// result. Coarse specimens (resolution scale 4: a few hundred particles) keep each case short.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "solver/run_scene.hpp"

using namespace shpb::solver;
using nlohmann::json;

namespace {

json coarse(const std::string& type) {
  json j = {{"type", type}, {"specimen", {{"resolution_scale", 4.0}}}};
  if (type.rfind("shpb_", 0) == 0) j["wave"] = {{"preset", "wave2"}};
  else j["loading"] = {{"platen_speed_m_per_s", 0.05}};  // fast: these cases test stability, not strength
  return j;
}

// Every number in the result is finite.
void expect_all_finite(const json& v, const std::string& path = "") {
  if (v.is_number_float()) {
    EXPECT_TRUE(std::isfinite(v.get<double>())) << path;
  }
  if (v.is_object())
    for (const auto& [k, x] : v.items()) expect_all_finite(x, path + "/" + k);
  if (v.is_array())
    for (std::size_t i = 0; i < v.size(); ++i) expect_all_finite(v[i], path + "/" + std::to_string(i));
}

json run(const json& scene) { return run_scene(scene, RunOptions{}); }

}  // namespace

TEST(Stability, StiffSpringsShrinkTheStepAndStayFinite) {
  const json base = run(coarse("shpb_brazilian"));
  json stiff = coarse("shpb_brazilian");
  stiff["contact"] = {{"kn_MN_per_m", 7.0e3}, {"ks_MN_per_m", 2.57e3}};
  const json r = run(stiff);
  expect_all_finite(r);
  // dt ~ sqrt(m / k): x1000 stiffer springs, a step near sqrt(1000) = 31.6 times smaller. Not
  // exactly: genesis with stiffer springs packs with smaller overlaps and fewer contacts per
  // sphere (test_world checks the exact sqrt(1000) on one packing); measured 24.4.
  const double ratio = base["dt_s"].get<double>() / r["dt_s"].get<double>();
  EXPECT_GT(ratio, 0.6 * std::sqrt(1000.0));
  EXPECT_LT(ratio, 1.2 * std::sqrt(1000.0));
  EXPECT_GT(r["dynamic_strength_MPa"].get<double>(), 0.0);
  EXPECT_LT(r["energy_error"].get<double>(), 0.05);
}

TEST(Stability, SoftSpringsStopAtGenesisOrRunWithAMatchingPressure) {
  // x1e-3 springs under the paper's 4.28 GPa genesis would press the spheres hundreds of radii
  // into each other: refused, naming the genesis pressure.
  json soft = coarse("shpb_brazilian");
  soft["contact"] = {{"kn_MN_per_m", 7.0e-3}, {"ks_MN_per_m", 2.57e-3}};
  soft["wave"] = {{"shape", "half_sine"}, {"amplitude_MPa", 0.05}, {"duration_us", 200.0}};
  bool refused = false;
  for (const auto& e : validate_scene(soft))
    refused = refused || (e.path == "/specimen/genesis_pressure_GPa" && e.message.find("radii") != std::string::npos);
  EXPECT_TRUE(refused);
  EXPECT_THROW(run(soft), SceneError);
  // With the genesis pressure scaled like the springs the soft model runs; its step is then set
  // by the bars (the particle limit grew by sqrt(1000)).
  soft["specimen"]["genesis_pressure_GPa"] = 4.28e-3;
  const json r = run(soft);
  expect_all_finite(r);
  EXPECT_EQ(r["dt_limited_by"], "bar_cfl");
}

TEST(Stability, ExtremeBetaBoundsTheExponent) {
  json j = coarse("shpb_brazilian");
  j["contact"] = {{"beta_n", 1e9}, {"beta_s", 1e9}};
  const json r = run(j);
  expect_all_finite(r);
  EXPECT_GT(r["exponent_bounded"].get<long>(), 0);
}

TEST(Stability, FiveGigapascalPulseShattersTheSpecimenFinitely) {
  json j = coarse("shpb_brazilian");
  j["wave"] = {
      {"shape", "trapezoid"}, {"amplitude_MPa", 5000.0}, {"rise_us", 20.0}, {"plateau_us", 50.0}, {"fall_us", 20.0}};
  const json r = run(j);
  expect_all_finite(r);
  // Shattered: most bonds broken.
  const double broken = r["bonds_broken_tension"].get<double>() + r["bonds_broken_shear"].get<double>();
  EXPECT_GT(broken, 0.5 * r["bonds"].get<double>());
}

TEST(Stability, ParticlesLeavingTheDomainAreFrozenAndCounted) {
  json j = coarse("shpb_brazilian");
  j["wave"] = {
      {"shape", "trapezoid"}, {"amplitude_MPa", 5000.0}, {"rise_us", 20.0}, {"plateau_us", 50.0}, {"fall_us", 20.0}};
  j["solver"] = {{"domain_mm", 9.0}};  // just outside the 6.35 mm disk radius: fragments leave it
  const json r = run(j);
  expect_all_finite(r);
  EXPECT_GT(r["particles_lost"].get<long>(), 0);
  EXPECT_LT(r["particles_lost"].get<long>(), r["particles"].get<long>());
}

TEST(Stability, FrictionZeroAndTen) {
  for (const double mu : {0.0, 10.0}) {
    json j = coarse("static_ucs");
    j["contact"] = {{"friction", mu}};
    const json r = run(j);
    expect_all_finite(r);
    EXPECT_GT(r["peak_stress_MPa"].get<double>(), 1.0) << "mu " << mu;
    EXPECT_LT(r["energy_error"].get<double>(), 0.05) << "mu " << mu;
  }
}

TEST(Stability, RadiusRatioTen) {
  // Radii 0.1-1.0 mm: the small spheres set the step, the large ones the grid cell.
  json j = {{"type", "static_brazilian"},
            {"specimen", {{"radius_min_mm", 0.1}, {"radius_max_mm", 1.0}}},
            {"loading", {{"platen_speed_m_per_s", 0.2}}}};
  const json r = run(j);
  expect_all_finite(r);
  EXPECT_GT(r["peak_stress_MPa"].get<double>(), 0.0);
}

TEST(Stability, StepJustBelowCriticalRunsJustAboveIsRefused) {
  const json base = run(coarse("static_brazilian"));
  const double critical = base["dt_critical_s"].get<double>();
  json below = coarse("static_brazilian");
  below["solver"] = {{"dt_s", 0.99 * critical}};
  const json r = run(below);
  expect_all_finite(r);
  EXPECT_NEAR(r["peak_stress_MPa"].get<double>(), base["peak_stress_MPa"].get<double>(),
              0.25 * base["peak_stress_MPa"].get<double>());
  json above = coarse("static_brazilian");
  above["solver"] = {{"dt_s", 1.01 * critical}};
  try {
    run(above);
    FAIL() << "a step above the critical one must be refused";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("exceeds the critical step"), std::string::npos) << e.what();
  }
}
