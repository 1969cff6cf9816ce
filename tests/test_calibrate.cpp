// Calibration: the moduli windows on a synthetic curve with a known answer, the scaling search on a
// synthetic model (exact scalings plus coupling), target subsets, and the real static tests of a
// coarse specimen searched back to targets its defaults miss.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "solver/calibrate.hpp"
#include "solver/scenes/platen_rig.hpp"

using namespace shpb::solver;
using nlohmann::json;

namespace {

// A curve elastic with E = 20 GPa, nu = 0.15 up to the first break at 40 MPa (sample 40), then
// softening to its peak of 100 MPa (sample 100); below 2 MPa a seating toe with a tenth of the slope.
constexpr double kE0 = 20e9, kNu0 = 0.15;
double strain_of(double stress) {
  double e = stress < 2e6 ? stress / (0.1 * kE0) : 2e6 / (0.1 * kE0) + (stress - 2e6) / kE0;
  if (stress > 40e6) e += (stress - 40e6) * (stress - 40e6) / (kE0 * 100e6);  // softening
  return e;
}
double lateral_of(double strain) { return kNu0 * (strain - strain_of(2e6) + 2e6 / kE0); }

StaticCurve synthetic_curve() {
  StaticCurve c;
  for (int i = 0; i <= 120; ++i) {
    const double stress = 1e6 * (i <= 100 ? i : 200 - i);  // 1 MPa steps up to the peak, then down
    const double strain = i <= 100 ? strain_of(stress) : strain_of(100e6) + 1e-5 * (i - 100);
    c.time.push_back(i);
    c.displacement.push_back(strain);
    c.force.push_back(stress);
    c.stress.push_back(stress);
    c.strain.push_back(strain);
    c.lateral_strain.push_back(lateral_of(strain));
    c.broken_bonds.push_back(i > 40 ? i - 40 : 0);
  }
  return c;
}

}  // namespace

TEST(Moduli, ElasticWindowIsBeforeTheFirstBreakAboveTheSeating) {
  const StaticCurve c = synthetic_curve();
  const ElasticModuli m = elastic_moduli(c, true, 0.05);  // seating 5 MPa: above the toe
  ASSERT_TRUE(m.ok) << m.note;
  EXPECT_EQ(m.first, 5u);
  EXPECT_EQ(m.last, 40u);
  EXPECT_NEAR(m.modulus, kE0, 1e-9 * kE0);
  EXPECT_NEAR(m.poisson, kNu0, 1e-9);
  EXPECT_DOUBLE_EQ(m.stress_lo, 5e6);
  EXPECT_DOUBLE_EQ(m.stress_hi, 40e6);
  // A window too short is not measured, and says why.
  StaticCurve early = c;
  for (std::size_t i = 8; i < early.broken_bonds.size(); ++i) early.broken_bonds[i] = 1;
  const ElasticModuli none = elastic_moduli(early, true, 0.05);
  EXPECT_FALSE(none.ok);
  EXPECT_NE(none.note.find("3 samples"), std::string::npos) << none.note;
}

TEST(Moduli, Secant50IsTheFirstCrossingOfHalfThePeak) {
  StaticCurve c = synthetic_curve();
  const SecantModuli m = secant50_moduli(c, true);
  // 50 MPa lies on a sample (number 50): E = 50 MPa / strain_of(50 MPa), nu = lateral / axial there.
  const double strain = strain_of(50e6);
  EXPECT_DOUBLE_EQ(m.strain, strain);
  EXPECT_NEAR(m.modulus, 50e6 / strain, 1e-12 * m.modulus);
  EXPECT_NEAR(m.poisson, lateral_of(strain) / strain, 1e-12);
  // Between samples the crossing is interpolated: stresses at odd MPa only.
  StaticCurve odd;
  for (double s : {0.0, 49e6, 51e6, 100e6}) {
    odd.stress.push_back(s);
    odd.strain.push_back(s / 25e9);
    odd.lateral_strain.push_back(0.2 * s / 25e9);
  }
  const SecantModuli i = secant50_moduli(odd, true);
  EXPECT_NEAR(i.modulus, 25e9, 1e-6 * 25e9);
  EXPECT_NEAR(i.poisson, 0.2, 1e-12);
  // The tangent at 40-60 % sees the softening the elastic window leaves out.
  EXPECT_LT(tangent_moduli(c, true).modulus, 0.99 * elastic_moduli(c, true).modulus);
}

namespace {

// A smooth model with the scalings the search assumes, and couplings it does not know:
// E = 3 kn^0.9 a^0.3, nu = 0.5 / (1 + 6 a) + 0.01 log kn, UCS = 12 nb^0.5 sb^0.5 kn^0.1,
// TS = 9 nb^0.85 sb^0.15.
Properties model(const ContactPoint& p) {
  const double a = p.ks_MN_per_m / p.kn_MN_per_m;
  return {3.0 * std::pow(p.kn_MN_per_m, 0.9) * std::pow(a, 0.3), 0.5 / (1.0 + 6.0 * a) + 0.01 * std::log(p.kn_MN_per_m),
          12.0 * std::pow(p.nb_N, 0.5) * std::pow(p.sb_N, 0.5) * std::pow(p.kn_MN_per_m, 0.1),
          9.0 * std::pow(p.nb_N, 0.85) * std::pow(p.sb_N, 0.15)};
}

}  // namespace

TEST(CalibrationSearch, ReachesTargetsThirtyPercentOffOnASmoothModel) {
  const ContactPoint start{7.0, 2.57, 0.95, 5.5};
  const Properties m0 = model(start);
  CalibrationSpec spec;
  spec.targets = {1.3 * m0[kE], m0[kNu] + 0.03, 1.3 * m0[kUcs], 0.8 * m0[kTs]};
  spec.tolerances = default_tolerances();
  int calls = 0;
  const CalibrationResult r = calibrate_search(start, spec, [&](const ContactPoint& p) {
    ++calls;
    return model(p);
  });
  std::string trace;
  for (const CalibrationStep& s : r.steps)
    trace += "\n" + std::to_string(s.errors[kE]) + " " + std::to_string(s.errors[kNu]) + " " +
             std::to_string(s.errors[kUcs]) + " " + std::to_string(s.errors[kTs]);
  ASSERT_TRUE(r.converged) << "distance " << r.steps[r.best].distance << trace;
  EXPECT_LE(calls, spec.max_iterations);
  EXPECT_LE(r.steps.back().distance, 1.0);
  EXPECT_EQ(r.best, r.steps.size() - 1);
}

TEST(CalibrationSearch, OnlyTheTargetedParametersMove) {
  const ContactPoint start{7.0, 2.57, 0.95, 5.5};
  CalibrationSpec spec;
  spec.targets = {NAN, NAN, NAN, 0.8 * model(start)[kTs]};
  spec.tolerances = default_tolerances();
  const CalibrationResult r = calibrate_search(start, spec, model);
  ASSERT_TRUE(r.converged);
  for (const CalibrationStep& s : r.steps) {
    EXPECT_EQ(s.point.kn_MN_per_m, start.kn_MN_per_m);
    EXPECT_EQ(s.point.ks_MN_per_m, start.ks_MN_per_m);
    EXPECT_NEAR(s.point.sb_N / s.point.nb_N, start.sb_N / start.nb_N, 1e-12);  // nb, sb scaled together
  }
  spec.targets = {NAN, 0.2, NAN, NAN};
  for (const CalibrationStep& s : calibrate_search(start, spec, model).steps) {
    EXPECT_EQ(s.point.kn_MN_per_m, start.kn_MN_per_m);
    EXPECT_EQ(s.point.nb_N, start.nb_N);
    EXPECT_EQ(s.point.sb_N, start.sb_N);
  }
}

// The real static tests of a coarse specimen (6.35 x 6.35 mm at resolution scale 3: 256 particles,
// platens at 0.05 m/s, about 1.5 s a point): targets the defaults miss by about 30 % (E x 1.3,
// TS x 1.3, nu + 0.03, elastic moduli) are reached within the cap, and the final contact block
// reproduces them. UCS is not a target here: at 256 particles the UCS and TS of one packing move
// by tens of percent between neighbouring points (a few bonds decide them), so both together do
// not settle within 3 % in a dozen points.
TEST(CalibrationSearch, CoarseSpecimenReachesTargetsItsDefaultsMissByThirtyPercent) {
  const json scene = {{"type", "static_ucs"},
                      {"specimen", {{"preset", "paper"}, {"diameter_mm", 6.35}, {"thickness_mm", 6.35}, {"resolution_scale", 3.0}}},
                      {"loading", {{"platen_speed_m_per_s", 0.05}}}};
  const auto measure = [&](const ContactPoint& p) {
    return static_properties(run_static_tests(with_contact(scene, p), RunOptions{}, RunOptions{}), Moduli::elastic);
  };
  const ContactPoint start = contact_point(scene);
  const Properties defaults = measure(start);
  CalibrationSpec spec;
  spec.targets = {1.3 * defaults[kE], defaults[kNu] + 0.03, NAN, 1.3 * defaults[kTs]};
  spec.tolerances = default_tolerances();
  spec.max_iterations = 12;
  const CalibrationResult r = calibrate_search(start, spec, measure);
  ASSERT_TRUE(r.converged) << "distance " << r.steps[r.best].distance << " after " << r.steps.size() << " points";
  EXPECT_LE(r.steps.size(), 12u);
  const Properties again = measure(r.steps.back().point);
  for (std::size_t k : {kE, kNu, kTs}) {
    const double err = k == kNu ? again[k] - spec.targets[k] : (again[k] - spec.targets[k]) / spec.targets[k];
    EXPECT_LE(std::abs(err), spec.tolerances[k]) << kPropertyNames[k];
  }
}

// `shpb calibrate --jobs 2` runs the Brazilian test in a child `shpb run` beside the UCS: the real
// executable, the coarse specimen, every printed number identical to --jobs 1 (only wall_s differs).
TEST(CalibrateJobs, TwoJobsGiveTheNumbersOfOne) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("shpb-cal-jobs-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const json scene = {{"type", "static_ucs"},
                      {"specimen", {{"preset", "paper"}, {"diameter_mm", 6.35}, {"thickness_mm", 6.35}, {"resolution_scale", 3.0}}},
                      {"loading", {{"platen_speed_m_per_s", 0.05}}}};
  std::ofstream(dir / "coarse.json") << scene.dump();
  auto calibrate = [&](int jobs) {
    const std::filesystem::path out = dir / ("jobs" + std::to_string(jobs) + ".json");
    const std::string cmd = std::string(SHPB_EXE) + " calibrate " + (dir / "coarse.json").string() + " --json --jobs " +
                            std::to_string(jobs) + " > " + out.string();
    EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
    std::ifstream in(out);
    json j = json::parse(in);
    j.erase("wall_s");
    return j;
  };
  const json one = calibrate(1), two = calibrate(2);
  ASSERT_TRUE(one.contains("TS_MPa"));
  EXPECT_GT(one.at("TS_MPa").get<double>(), 1.0);
  EXPECT_EQ(one, two);  // exact: the same runs, in two processes
  std::filesystem::remove_all(dir);
}
