// Calibration: the moduli windows on a synthetic curve with a known answer, the search on a
// synthetic model (exact scalings plus coupling), target subsets and a bound that holds it, the
// embedded scalings table, one packing for any kn, four rocks calibrated from the defaults on
// coarse specimens and their blocks run again, and targets out of the bonded model's reach.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>

#include <sys/wait.h>

#include "solver/calibrate.hpp"
#include "solver/calibrate_start.hpp"
#include "solver/run_scene.hpp"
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
    EXPECT_NEAR(s.point.kn_MN_per_m, start.kn_MN_per_m, 1e-12 * start.kn_MN_per_m);  // exp(log x): a few ulp
    EXPECT_NEAR(s.point.ks_MN_per_m, start.ks_MN_per_m, 1e-12 * start.ks_MN_per_m);  // exp(log x): a few ulp
    EXPECT_NEAR(s.point.sb_N / s.point.nb_N, start.sb_N / start.nb_N, 1e-12);        // nb, sb scaled together
  }
  spec.targets = {NAN, 0.2, NAN, NAN};
  for (const CalibrationStep& s : calibrate_search(start, spec, model).steps) {
    EXPECT_NEAR(s.point.kn_MN_per_m, start.kn_MN_per_m, 1e-12 * start.kn_MN_per_m);  // exp(log x): a few ulp
    EXPECT_NEAR(s.point.nb_N, start.nb_N, 1e-12 * start.nb_N);                       // exp(log x): a few ulp
    EXPECT_NEAR(s.point.sb_N, start.sb_N, 1e-12 * start.sb_N);                       // exp(log x): a few ulp
  }
}

// The embedded scalings table is studies/calibration/scalings.csv, and it parses to a full grid.
TEST(ScalingTable, EmbeddedIsTheStudyFile) {
  std::ifstream in(std::string(SHPB_SOURCE_DIR) + "/studies/calibration/scalings.csv");
  ASSERT_TRUE(in.good());
  const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(file, std::string(scaling_table_csv()));
  const ScalingTable& t = scaling_table();
  EXPECT_GE(t.a().size(), 4u);
  EXPECT_GE(t.r().size(), 4u);
  // The bonded model's elastic nu falls with ks/kn, and E rises with it.
  const std::string nu = table_column(kNu, Moduli::secant50, StrainMeasure::gauge);
  const std::string e = table_column(kE, Moduli::secant50, StrainMeasure::gauge);
  EXPECT_GT(t.value(nu, t.a().front(), 4.0), t.value(nu, t.a().back(), 4.0) + 0.1);
  EXPECT_LT(t.value(e, t.a().front(), 4.0), t.value(e, t.a().back(), 4.0));
  EXPECT_THROW(ScalingTable::parse("a,r,E_n\n0.1,1,2\n"), std::runtime_error);
}

namespace {

// The coarse specimen of the calibration tests: 12.7 x 12.7 mm at resolution scale 6 (256
// particles), platens at 0.05 m/s.
json coarse_scene(double scale = 6.0) {
  return {{"type", "static_ucs"},
          {"specimen", {{"preset", "paper"}, {"resolution_scale", scale}}},
          {"loading", {{"platen_speed_m_per_s", 0.05}}}};
}

struct RockCase {
  const char* name;
  Properties targets, tolerances;
  double scale = 6.0;
};

// Calibrates the coarse specimen from the defaults to a rock and runs the final block again.
void calibrate_rock(const RockCase& rock, int max_points) {
  const auto t0 = std::chrono::steady_clock::now();
  CalibrationOptions o;
  o.targets = rock.targets;
  o.tolerances = rock.tolerances;
  o.max_iterations = max_points;
  const CalibrationResult r = calibrate_to_target(coarse_scene(rock.scale), o);
  std::string trace;
  for (const CalibrationStep& s : r.steps)
    trace += "\n  E " + std::to_string(s.measured[kE]) + " nu " + std::to_string(s.measured[kNu]) + " UCS " +
             std::to_string(s.measured[kUcs]) + " TS " + std::to_string(s.measured[kTs]) + " (distance " +
             std::to_string(s.distance) + ")";
  ASSERT_TRUE(r.converged) << rock.name << ": " << r.unreachable << trace;
  EXPECT_TRUE(r.unreachable.empty());
  for (const CalibrationStep& s : r.steps) {  // every point inside the physical bounds
    const double a = s.point.ks_MN_per_m / s.point.kn_MN_per_m, ratio = s.point.sb_N / s.point.nb_N;
    EXPECT_GE(a, 0.02 - 1e-12);
    EXPECT_LE(a, 1.0 + 1e-12);
    EXPECT_GE(ratio, 0.5 - 1e-12);
    EXPECT_LE(ratio, 25.0 + 1e-12);
    EXPECT_GT(s.measured[kNu], 0.0);
    EXPECT_LT(s.measured[kNu], 0.5);
  }
  // The block is the whole set: the scene with it gives the targets again, run from scratch.
  const json again_scene = with_block(coarse_scene(rock.scale), r.block);
  ASSERT_TRUE(again_scene.at("specimen").contains("genesis_pressure_GPa"));
  ASSERT_TRUE(again_scene.at("specimen").contains("genesis_kn_MN_per_m"));
  const Properties again =
      static_properties(run_static_tests(again_scene, RunOptions{}, RunOptions{}), o.moduli, o.strain);
  for (std::size_t k = 0; k < 4; ++k) {
    if (std::isnan(rock.targets[k])) continue;
    const double err = k == kNu ? again[k] - rock.targets[k] : (again[k] - rock.targets[k]) / rock.targets[k];
    EXPECT_LE(std::abs(err), rock.tolerances[k]) << rock.name << " " << kPropertyNames[k];
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << rock.name << ": " << r.steps.size() << " points, distance " << r.steps.back().distance << ", " << wall
            << " s (with the rerun)\n";
}

}  // namespace

// Four rocks across the range, each from the defaults on a coarse specimen (published-style static
// values; E and nu are the mid-height gauge's elastic moduli, the default). Three properties each on
// 256 particles: UCS and TS together do not settle on specimens this small (docs/calibration.md).
TEST(CalibrateRocks, WeakSandstone) {
  const double n = NAN;
  calibrate_rock({"weak sandstone", {13.8, n, 52.0, n}, default_tolerances()}, 6);
}

TEST(CalibrateRocks, PaperTable4Rock) {
  const double n = NAN;
  calibrate_rock({"Table 4 rock", {27.3, 0.18, 125.0, n}, default_tolerances()}, 8);
}

TEST(CalibrateRocks, Limestone) {
  const double n = NAN;
  // TS on the Brazilian disk of 256 particles moves by 10-100 % between neighbouring points (a few
  // bonds decide it): this one runs at scale 4.5 (608 particles) with TS within 5 %.
  calibrate_rock({"limestone", {30.0, 0.25, n, 6.0}, {0.02, 0.01, 0.03, 0.05}, 4.5}, 8);
}

TEST(CalibrateRocks, StrongGranite) {
  const double n = NAN;
  calibrate_rock({"strong granite", {70.0, 0.22, 250.0, n}, default_tolerances()}, 8);
}

// All four targets: on 608 particles the Brazilian TS settles enough for UCS and TS together (on
// 256 it does not, with any search or with seed means: docs/calibration.md).
TEST(CalibrateRocks, SandstoneAllFourOn608Particles) {
  calibrate_rock({"weak sandstone, all four", {13.8, 0.20, 52.0, 5.5}, default_tolerances(), 4.5}, 8);
}

// specimen.genesis_kn_MN_per_m keeps one packing while kn changes: the same particles and bonds,
// and E of the elastic window in proportion to kn (what the search relies on); the gauge strain is
// smaller than the platen strain (end zones and platen contacts), the gauge nu inside (0, 0.5).
TEST(CalibrationPacking, OnePackingGivesEInProportionToKn) {
  json a = coarse_scene();
  a["specimen"]["genesis_kn_MN_per_m"] = 7.0;
  a["contact"]["kn_MN_per_m"] = 7.0;
  json b = a;
  b["contact"]["kn_MN_per_m"] = 10.5;
  b["contact"]["ks_MN_per_m"] = 1.5 * 2.57;
  a["contact"]["ks_MN_per_m"] = 2.57;
  const json ra = run_scene(static_test_scenes(a).ucs, RunOptions{});
  const json rb = run_scene(static_test_scenes(b).ucs, RunOptions{});
  EXPECT_EQ(ra.at("particles"), rb.at("particles"));
  EXPECT_EQ(ra.at("packing").at("coordination"), rb.at("packing").at("coordination"));
  EXPECT_EQ(ra.at("packing").at("porosity"), rb.at("packing").at("porosity"));
  const double ea = ra.at("E_elastic_gauge_GPa").get<double>(), eb = rb.at("E_elastic_gauge_GPa").get<double>();
  EXPECT_NEAR(eb / ea, 1.5, 0.003);  // measured 1.49947
  EXPECT_NEAR(rb.at("nu_elastic_gauge").get<double>(), ra.at("nu_elastic_gauge").get<double>(), 0.001);
  EXPECT_GT(ra.at("platen_to_gauge_strain").get<double>(), 1.0);
  EXPECT_GT(ra.at("nu_elastic_gauge").get<double>(), 0.0);
  EXPECT_LT(ra.at("nu_elastic_gauge").get<double>(), 0.5);
  std::cout << "E ratio " << eb / ea << ", nu " << ra.at("nu_elastic_gauge") << " / " << rb.at("nu_elastic_gauge")
            << ", platen/gauge " << ra.at("platen_to_gauge_strain") << "\n";
}

// Targets beyond the bonded model stop before any run and say which and by how much: the strong
// granite's UCS/TS of 16.7 (TS 15 MPa), and a nu of 0.45.
TEST(CalibrateRocks, UnreachableTargetsStopWithTheirMessage) {
  CalibrationOptions o;
  int runs = 0;
  o.run_tests = [&](const json& s) {
    ++runs;
    return run_static_tests(s, RunOptions{}, RunOptions{});
  };
  o.targets = {70.0, 0.22, 250.0, 15.0};
  try {
    calibrate_to_target(coarse_scene(), o);
    ADD_FAILURE() << "expected CalibrationUnreachable";
  } catch (const CalibrationUnreachable& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("UCS_MPa/TS_MPa=16.67"), std::string::npos) << m;
    EXPECT_NE(m.find("the largest"), std::string::npos) << m;
  }
  o.targets = {NAN, 0.45, NAN, NAN};
  try {
    calibrate_to_target(coarse_scene(), o);
    ADD_FAILURE() << "expected CalibrationUnreachable";
  } catch (const CalibrationUnreachable& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("nu=0.450"), std::string::npos) << m;
    EXPECT_NE(m.find("above it"), std::string::npos) << m;
  }
  EXPECT_EQ(runs, 0);
  // The command line: exit 2, the message on stderr, nothing on stdout but the usage line.
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("shpb-cal-reach-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "coarse.json") << coarse_scene().dump();
  const std::string cmd = std::string(SHPB_EXE) + " calibrate " + (dir / "coarse.json").string() +
                          " --target E_GPa=70,nu=0.22,UCS_MPa=250,TS_MPa=15 2> " + (dir / "err.txt").string() +
                          " > /dev/null";
  const int status = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << status;
  std::ifstream err(dir / "err.txt");
  const std::string text((std::istreambuf_iterator<char>(err)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("shpb calibrate: --target: UCS_MPa/TS_MPa=16.67 is out of the contact-bonded model's reach"),
            std::string::npos)
      << text;
  std::filesystem::remove_all(dir);
}

// A search that meets a bound stops there and says how far the target is: a synthetic model whose
// nu cannot exceed 0.3.
TEST(CalibrationSearch, ABoundThatHoldsTheTargetBackStopsTheSearch) {
  const ContactPoint start{7.0, 2.57, 0.95, 5.5};
  CalibrationSpec spec;
  spec.targets = {NAN, 0.35, NAN, NAN};
  spec.tolerances = default_tolerances();
  int calls = 0;
  const CalibrationResult r = calibrate_search(start, spec, [&](const ContactPoint& p) {
    ++calls;
    Properties m = model(p);
    m[kNu] = 0.3 * (1.0 - p.ks_MN_per_m / p.kn_MN_per_m);  // at most 0.294 inside the bounds
    return m;
  });
  EXPECT_FALSE(r.converged);
  EXPECT_NE(r.unreachable.find("nu=0.350"), std::string::npos) << r.unreachable;
  EXPECT_NE(r.unreachable.find("lower bound"), std::string::npos) << r.unreachable;
  EXPECT_LT(calls, spec.max_iterations);
  for (const CalibrationStep& s : r.steps) EXPECT_GE(s.point.ks_MN_per_m / s.point.kn_MN_per_m, 0.02 - 1e-12);
}

// `shpb calibrate --jobs 2` runs the Brazilian test in a child `shpb run` beside the UCS: the real
// executable, the coarse specimen, every printed number identical to --jobs 1 (only wall_s differs).
TEST(CalibrateJobs, TwoJobsGiveTheNumbersOfOne) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("shpb-cal-jobs-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const json scene = {
      {"type", "static_ucs"},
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

namespace {

// The smooth model with a strength that answers nb 2.5 times as strongly as the secant's kept unit
// slope says: its steps overshoot by 1.5x and never come nearer, so they stall.
Properties steep_model(const ContactPoint& p) {
  Properties m = model(p);
  m[kUcs] = 12.0 * std::pow(p.nb_N, 2.5) * std::pow(p.sb_N / p.nb_N, 0.5);
  return m;
}

}  // namespace

// Where the secant steps stall, NLopt's COBYLA goes on from the best point and converges; the
// secant alone does not in the same number of points.
TEST(CalibrationSearch, NLoptGoesOnWhereTheSecantStalls) {
  const ContactPoint start{7.0, 2.57, 0.95, 5.5};
  CalibrationSpec spec;
  spec.targets = {1.2 * model(start)[kE], NAN, 1.5 * steep_model(start)[kUcs], NAN};
  spec.tolerances = default_tolerances();
  spec.max_iterations = 25;
  spec.after_stall = Search::secant;
  const CalibrationResult alone = calibrate_search(start, spec, steep_model);
  EXPECT_FALSE(alone.converged);
  spec.after_stall = Search::cobyla;
  int calls = 0;
  const CalibrationResult r = calibrate_search(start, spec, [&](const ContactPoint& p) {
    ++calls;
    return steep_model(p);
  });
  ASSERT_TRUE(r.converged) << "distance " << r.steps[r.best].distance << " after " << r.steps.size();
  EXPECT_TRUE(r.unreachable.empty());
  EXPECT_EQ(calls, static_cast<int>(r.steps.size()));                          // the best point is not measured again
  EXPECT_GT(r.steps.size(), static_cast<std::size_t>(spec.stall_points + 1));  // the secant's points, then NLopt's
  EXPECT_LE(r.steps.size(), static_cast<std::size_t>(spec.max_iterations));
  EXPECT_EQ(r.best, r.steps.size() - 1);
  std::cout << "secant alone: distance " << alone.steps[alone.best].distance << " after " << alone.steps.size()
            << " points; secant + COBYLA: converged after " << r.steps.size() << "\n";
}

// Each NLopt method alone reaches the smooth model's targets, and a bound that holds nu back stops
// it with the secant's message.
TEST(CalibrationSearch, NLoptAloneConvergesAndStopsOnABound) {
  const ContactPoint start{7.0, 2.57, 0.95, 5.5};
  for (Search s : {Search::cobyla, Search::bobyqa, Search::sbplx}) {
    CalibrationSpec spec;
    const Properties m0 = model(start);
    spec.targets = {1.1 * m0[kE], m0[kNu] + 0.02, 0.9 * m0[kUcs], NAN};
    spec.tolerances = default_tolerances();
    spec.max_iterations = 60;
    spec.search = s;
    const CalibrationResult r = calibrate_search(start, spec, model);
    EXPECT_TRUE(r.converged) << search_name(s) << ": distance " << r.steps[r.best].distance;
    EXPECT_LE(r.steps.size(), 60u) << search_name(s);
    std::cout << search_name(s) << ": " << r.steps.size() << " points\n";
    spec.targets = {NAN, 0.35, NAN, NAN};
    const CalibrationResult held = calibrate_search(start, spec, [](const ContactPoint& p) {
      Properties m = model(p);
      m[kNu] = 0.3 * (1.0 - p.ks_MN_per_m / p.kn_MN_per_m);  // at most 0.294 inside the bounds
      return m;
    });
    EXPECT_FALSE(held.converged) << search_name(s);
    EXPECT_NE(held.unreachable.find("nu=0.350"), std::string::npos) << search_name(s) << ": " << held.unreachable;
    EXPECT_NE(held.unreachable.find("lower bound"), std::string::npos) << search_name(s) << ": " << held.unreachable;
    for (const CalibrationStep& st : held.steps) EXPECT_GE(st.point.ks_MN_per_m / st.point.kn_MN_per_m, 0.02 - 1e-12);
  }
}

// The reach in nu follows the specimen's particle count: a coarse gauge reads nu higher (0.30 is
// in reach at 256 particles and refused at 2,052), and the geometry estimates the count.
TEST(ScalingTable, NuReachFollowsTheParticleCount) {
  const ScalingTable& t = scaling_table();
  const double n = NAN;
  const TableGeometry coarse = scene_geometry(coarse_scene(6.0)), fine = scene_geometry(coarse_scene(3.0));
  EXPECT_NEAR(coarse.particles, 256.0, 8.0);  // measured 256
  EXPECT_NEAR(fine.particles, 2052.0, 30.0);  // measured 2,052
  EXPECT_NEAR(nu_offset(StrainMeasure::gauge, 256.0), 0.056, 1e-12);
  EXPECT_NEAR(nu_offset(StrainMeasure::gauge, 1e5), 0.001, 1e-12);
  EXPECT_NEAR(nu_offset(StrainMeasure::platen, 608.0), -0.010, 1e-12);
  const Properties nu30 = {n, 0.30, n, n}, nu33 = {n, 0.33, n, n};
  EXPECT_EQ(table_reach(t, nu30, Moduli::elastic, StrainMeasure::gauge, coarse), "");
  EXPECT_EQ(table_reach(t, nu33, Moduli::elastic, StrainMeasure::gauge, coarse), "");
  const std::string refused = table_reach(t, nu33, Moduli::elastic, StrainMeasure::gauge, fine);
  EXPECT_NE(refused.find("nu=0.330 is out of the contact-bonded model's reach"), std::string::npos) << refused;
  EXPECT_NE(refused.find("on about 20"), std::string::npos) << refused;
  // The start's ks/kn at 256 particles is the table's for the target less the offset (a higher a).
  const ContactPoint from = contact_point(coarse_scene(6.0));
  const ContactPoint a256 = table_start(t, nu30, Moduli::elastic, StrainMeasure::gauge, coarse, from, RatioBounds{});
  const ContactPoint a2052 =
      table_start(t, {n, 0.26, n, n}, Moduli::elastic, StrainMeasure::gauge, fine, from, RatioBounds{});
  EXPECT_GT(a256.ks_MN_per_m / a256.kn_MN_per_m, a2052.ks_MN_per_m / a2052.kn_MN_per_m);
}

// Every exit of `shpb calibrate --target` on the 256-particle specimen, one or two points each:
// 0 within tolerance, 1 not, 2 a bad flag, 3 held by a bound (the platen nu of this packing is at
// most about 0.21: 0.235 is inside the table's reach but not this specimen's).
TEST(CalibrateJobs, EveryExitOfTheTargetSearch) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("shpb-cal-exits-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const json scene = {
      {"type", "static_ucs"},
      {"specimen", {{"preset", "paper"}, {"diameter_mm", 6.35}, {"thickness_mm", 6.35}, {"resolution_scale", 3.0}}},
      {"loading", {{"platen_speed_m_per_s", 0.05}}}};
  std::ofstream(dir / "small.json") << scene.dump();
  auto calibrate = [&](const std::string& flags, std::string& err) {
    const std::string cmd = std::string(SHPB_EXE) + " calibrate " + (dir / "small.json").string() + " " + flags +
                            " > " + (dir / "out.txt").string() + " 2> " + (dir / "err.txt").string();
    const int status = std::system(cmd.c_str());
    std::ifstream in(dir / "err.txt");
    err.assign((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  std::string err;
  EXPECT_EQ(calibrate("--target E_GPa=25 --tolerance E_GPa=0.5 --max-iterations 1", err), 0) << err;
  EXPECT_EQ(calibrate("--target E_GPa=25 --tolerance E_GPa=0.0001 --max-iterations 1", err), 1) << err;
  EXPECT_EQ(calibrate("--target E_GPa=25 --search newton", err), 2) << err;
  EXPECT_NE(err.find("--search"), std::string::npos) << err;
  EXPECT_EQ(calibrate("--seeds 1,2", err), 2) << err;
  EXPECT_NE(err.find("shpb calibrate: --seeds needs --target"), std::string::npos) << err;
  EXPECT_EQ(calibrate("--target nu=0.235 --strain platen --max-iterations 4", err), 3) << err;
  EXPECT_NE(err.find("shpb calibrate: nu=0.235 is out of the contact-bonded model's reach: at ks/kn = 0.020"),
            std::string::npos)
      << err;
  std::filesystem::remove_all(dir);
}

// --seeds: every point runs each seed's packing, and the search meets the targets with the means
// (a fake static test whose E is 2 kn plus a seed-dependent -1, 0, +1 GPa).
TEST(CalibrationSearch, SeedMeansAreWhatTheTargetsMeet) {
  CalibrationOptions o;
  o.targets = {20.0, NAN, NAN, NAN};
  o.seeds = {1, 2, 3};
  std::vector<std::uint64_t> seen;
  o.run_tests = [&](const json& s) {
    const std::uint64_t seed = s.at("specimen").at("seed").get<std::uint64_t>();
    seen.push_back(seed);
    const double kn = s.at("contact").at("kn_MN_per_m").get<double>();
    StaticTests t;
    t.ucs = {{"E_elastic_gauge_GPa", 2.0 * kn + (static_cast<double>(seed) - 2.0)},
             {"nu_elastic_gauge", 0.2},
             {"peak_stress_MPa", 100.0 + static_cast<double>(seed)}};
    t.brazilian = {{"peak_stress_MPa", 10.0}};
    return t;
  };
  json scene = coarse_scene();
  scene["specimen"]["seed"] = 5;  // a scene's own seed does not reach the block either
  const CalibrationResult r = calibrate_to_target(scene, o);
  ASSERT_TRUE(r.converged) << r.steps[r.best].distance;
  ASSERT_EQ(seen.size(), 3 * r.steps.size());
  for (std::size_t i = 0; i < seen.size(); ++i) EXPECT_EQ(seen[i], i % 3 + 1);
  const CalibrationStep& best = r.steps[r.best];
  EXPECT_NEAR(best.measured[kE], 2.0 * best.point.kn_MN_per_m, 1e-9);  // the mean: the seed terms cancel
  EXPECT_NEAR(r.best_tests.at("UCS_MPa").get<double>(), 102.0, 1e-9);
  EXPECT_EQ(r.best_tests.at("seeds"), json({1, 2, 3}));
  EXPECT_FALSE(r.block.at("specimen").contains("seed"));  // the block is for a study over the seeds
}
