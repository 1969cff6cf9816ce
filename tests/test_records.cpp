// Lab records (solver/records): a small simulation's gauges written as a lab file would be (volts
// with a bridge gain, baseline offsets, noise, a decimal comma, a diametral pair of gauges per bar),
// imported and analysed, give the simulation's own strength and rates back within 1 %; a run driven
// by the imported pulse compares with it; bad records name their line and column; the new scene
// checks refuse what they should.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <fstream>
#include <random>
#include <sstream>

#include "api/cli.hpp"
#include "solver/io/scene_json.hpp"
#include "solver/records/lab_record.hpp"
#include "solver/records/record_analysis.hpp"
#include "solver/run_scene.hpp"
#include "solver/scenes/analysis.hpp"
#include "solver/scenes/scene_run.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/record_test_util.hpp"

using namespace shpb::solver;
using namespace shpb::solver::records;
using nlohmann::json;
using namespace shpb::testing::lab;

namespace {

// A coarse compression scene (resolution scale 4, 866 particles); the full particle window, so that
// the gauges record the whole pulse as a lab's would.
json coarse_compression() {
  return {{"type", "shpb_compression"},
          {"specimen", {{"resolution_scale", 4.0}}},
          {"wave", {{"preset", "wave2"}}},
          {"bars", {{"stop_drop", 0.0}}}};
}

std::filesystem::path temp_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("shpb_test_records_" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace

// The whole path on a generated record: import, analyse, compare with the simulation's own numbers.

namespace {

// The analysis of an imported record gives the simulation's own strength, three strain rates and
// loading rate back within 1 %; rate 1 within `rate1_tolerance`. Rate 1 is read at the stress peak,
// whose time the record's noise moves along a flat top: with the Brazilian disk's small transmitted
// signal and noise 2e-4 the recovered rate 1 is off by +1.25 / -1.24 / +1.34 % for simulations at
// dt_safety 0.8 / 0.4 / 0.2 (0.03-0.3 % without noise), the other numbers by at most 0.4 %.
void expect_recovers(const WaveAnalysis& a, const Simulated& sim, double rate1_tolerance = 0.01) {
  EXPECT_NEAR(a.strength_Pa / 1e6, sim.field("dynamic_strength_MPa"), 0.01 * sim.field("dynamic_strength_MPa"));
  for (int k = 0; k < 3; ++k) {
    const double expected = sim.field("strain_rate_" + std::to_string(k + 1) + "_per_s");
    EXPECT_NEAR(a.strain_rate[k], expected, (k == 0 ? rate1_tolerance : 0.01) * std::abs(expected))
        << "strain rate " << k + 1;
  }
  EXPECT_NEAR(a.loading_rate_Pa_s / 1e9, sim.field("loading_rate_GPa_per_s"),
              0.01 * sim.field("loading_rate_GPa_per_s"));
}

}  // namespace

TEST(LabRecord, ImportAndAnalyseRecoverTheSimulationsNumbers) {
  const Simulated sim = simulate(coarse_compression());
  const auto dir = temp_dir("roundtrip");
  {
    std::ofstream(dir / "test1.txt") << make_record(sim, 2e-4);
    std::ofstream(dir / "descr.json") << description().dump();
  }
  // With SHPB_RECORD_EXAMPLE_DIR set, the record, its description and the simulation's numbers are
  // also kept there (docs/lab-records.md works through them).
  if (const char* keep = std::getenv("SHPB_RECORD_EXAMPLE_DIR")) {
    std::filesystem::create_directories(keep);
    std::filesystem::copy_file(dir / "test1.txt", std::filesystem::path(keep) / "test1.txt",
                               std::filesystem::copy_options::overwrite_existing);
    std::ofstream(std::filesystem::path(keep) / "descr.json") << description().dump(2) << "\n";
    json fields;
    for (const char* k : {"dynamic_strength_MPa", "strain_rate_1_per_s", "strain_rate_2_per_s", "strain_rate_3_per_s",
                          "loading_rate_GPa_per_s", "equilibrium_error"})
      fields[k] = sim.field(k);
    std::ofstream(std::filesystem::path(keep) / "simulation.json") << fields.dump(2) << "\n";
    std::ofstream(std::filesystem::path(keep) / "scene.json") << coarse_compression().dump(2) << "\n";
  }
  const RecordDescription d = load_description(dir / "descr.json");
  const ImportedRecord r = import_record(read_record_file(dir / "test1.txt", d), d);
  EXPECT_EQ(r.separation, "time_window");
  // The offsets are gone: the pair means are 0.01 V and 0.015 V, times g.
  const double g = 4.0 / (2.0 * 2.1 * 10.0 * 100.0);
  ASSERT_EQ(r.channels.size(), 4u);
  EXPECT_NEAR(r.channels[0].baseline, 0.05, 1e-4);
  EXPECT_NEAR(r.channels[1].baseline, -0.03, 1e-4);
  EXPECT_NEAR(r.channels[0].baseline_strain, 0.05 * g, 1e-7);
  // Front: the wave2 trapezoid reaches the gauge (1830 - 930) mm / c after t = 0, i.e. -150 us + 181 us;
  // the back-extrapolation of its straight rise gives that time.
  const double c = std::sqrt(200e9 / 8100.0);
  EXPECT_NEAR(r.front_s, 0.900 / c - 150e-6, 1.0e-6);
  EXPECT_NEAR(r.pulse_duration_s, 220e-6, 6e-6);
  write_import(r, d, dir / "out", "test1.txt");
  for (const char* f : {"incident_wave.csv", "measured_waves.csv", "record.json", "scene.json"})
    EXPECT_TRUE(std::filesystem::exists(dir / "out" / f)) << f;
  const StoredRecord stored = load_stored_record(dir / "out" / "record.json");
  const WaveAnalysis a = analyse_waves(stored.faces, stored.bars, stored.specimen, stored.options);
  expect_recovers(a, sim);
  EXPECT_NEAR(a.equilibrium.measure, sim.field("equilibrium_error"), 0.02);
  // The analysis sees the loading pulse only: the 2-wave stress's peak lies in it, at a positive rate.
  AnalysisOptions front = stored.options;
  front.stress = "front";
  const WaveAnalysis af = analyse_waves(stored.faces, stored.bars, stored.specimen, front);
  EXPECT_LE(af.peak_time_s, stored.options.window_end_s);
  EXPECT_NEAR(stored.options.window_end_s, stored.lead_s + r.pulse_duration_s + 10e-6, 1e-9);
  EXPECT_GT(af.strain_rate[0], 0.0);
  EXPECT_NEAR(af.strength_Pa, a.strength_Pa, 0.2 * a.strength_Pa);
  // The imported pulse is the wave2 trapezoid (298 MPa) within the noise.
  const Measured pulse = load_wave_csv((dir / "out" / "incident_wave.csv").string());
  double top = 0;
  for (double v : pulse.stresses_Pa) top = std::max(top, v);
  EXPECT_NEAR(top / 1e6, 298.0, 3.0);
  // The named definitions: 3-wave stress and strain rate give other numbers, close under equilibrium.
  const WaveAnalysis isrm = analyse_waves(stored.faces, stored.bars, stored.specimen, isrm_options());
  EXPECT_EQ(isrm.fields["options"]["stress"], "mean");
  EXPECT_NE(isrm.fields["definitions"]["stress"].get<std::string>().find("3-wave"), std::string::npos);
  EXPECT_NEAR(isrm.strength_Pa, a.strength_Pa, 0.3 * a.strength_Pa);
  EXPECT_GT(a.strain_at_failure, 0.0);
  std::filesystem::remove_all(dir);
}

// A run driven by the imported pulse carries its comparison with the record, and its particle window
// covers the comparison window.
TEST(LabRecord, RecordDrivenRunComparesWithItsRecord) {
  const Simulated sim = simulate(coarse_compression());
  const auto dir = temp_dir("driven");
  std::ofstream(dir / "test1.txt") << make_record(sim, 2e-4);
  // The description states the specimen's density, the scene's resolution scale and the ISRM
  // definitions; the written scene.json runs as written, and the comparison uses the ISRM's.
  json dj = description();
  dj["specimen"]["density_kg_m3"] = 2700;
  dj["specimen"]["resolution_scale"] = 4.0;
  dj["analysis"] = {{"definitions", "isrm"}};
  const RecordDescription d = parse_description(dj, "descr");
  write_import(import_record(read_record_file(dir / "test1.txt", d), d), d, dir / "out", "test1.txt");
  std::ifstream in(dir / "out" / "scene.json");
  json scene = json::parse(in);
  EXPECT_EQ(scene["wave"]["record"],
            std::filesystem::absolute(dir / "out" / "record.json").lexically_normal().string());
  EXPECT_EQ(scene["specimen"]["density_kg_m3"], 2700.0);
  EXPECT_EQ(scene["specimen"]["resolution_scale"], 4.0);
  RunOptions options;
  options.out_dir = dir / "run";
  const json result = run_scene(scene, options);
  ASSERT_TRUE(result.contains("record_comparison"));
  const json& cmp = result["record_comparison"];
  EXPECT_EQ(result["particle_window_end"], "tail");
  EXPECT_TRUE(std::filesystem::exists(dir / "run" / "record_comparison.svg"));
  const double ms = cmp["dynamic_strength_MPa"]["measured"], ss = cmp["dynamic_strength_MPa"]["simulated"];
  EXPECT_NEAR(ss, ms, 0.05 * ms);
  EXPECT_EQ(cmp["options"]["definitions"], "isrm");
  EXPECT_EQ(cmp["options"]["stress"], "mean");
  EXPECT_NE(cmp["definitions"]["stress"].get<std::string>().find("3-wave"), std::string::npos);
  EXPECT_NEAR(cmp["strain_rate_rise_per_s"]["simulated"].get<double>(),
              cmp["strain_rate_rise_per_s"]["measured"].get<double>(),
              0.1 * cmp["strain_rate_rise_per_s"]["measured"].get<double>());
  // The comparison's clock is named: the run's time of its t = 0 is L_i / c.
  EXPECT_NEAR(cmp["run_clock_offset_us"].get<double>(), 1830.0 / std::sqrt(200e9 / 8100.0) * 1e3, 1e-6);
  EXPECT_NEAR(cmp["run_result"]["peak_time_us"].get<double>(),
              result["peak_time_us"].get<double>() - cmp["run_clock_offset_us"].get<double>(), 1e-9);
  // The run's own (1-wave) peak on the comparison's clock lies in the comparison window, near the
  // measured 1-wave peak.
  EXPECT_NEAR(cmp["run_result"]["peak_time_us"].get<double>(), cmp["measured_analysis"]["peak_time_us"].get<double>(),
              15.0);
  EXPECT_EQ(result["particles"], 866);
  EXPECT_LT(cmp["reflected"]["rms_relative"].get<double>(), 0.1);
  EXPECT_LT(cmp["transmitted"]["rms_relative"].get<double>(), 0.15);
  // The fit's objective term: the same difference on the record's samples, over the recorded peak.
  EXPECT_EQ(result["record_transmitted_rms"], cmp["transmitted"]["rms_over_measured_peak"]);
  EXPECT_GT(result["record_transmitted_rms"].get<double>(), 0.0);
  EXPECT_LT(result["record_transmitted_rms"].get<double>(), 0.1);
  EXPECT_NEAR(cmp["transmitted"]["simulated"]["peak_time_us"].get<double>(),
              cmp["transmitted"]["measured"]["peak_time_us"].get<double>(), 5.0);
  EXPECT_EQ(resolve_scene(scene)["wave"]["record"], scene["wave"]["record"]);
  // The record's content is in the resolved scene, and so in the run's identity: a record changed
  // after submission gives another resolved scene, and a scene resolved before is refused.
  const json pinned = resolve_scene(scene);
  ASSERT_TRUE(pinned["wave"].contains("record_content"));
  EXPECT_TRUE(validate_scene(pinned).empty());
  // Planned once (plan_scene): the same resolved scene, a record's wave labelled "custom", and a
  // static reference without the record (a static test has no bars).
  const ScenePlan planned = plan_scene(scene, {}, CostLimits{});
  ASSERT_TRUE(planned.errors.empty());
  EXPECT_EQ(planned.resolved, pinned);
  EXPECT_EQ(planned.labels["wave"], "custom");
  EXPECT_FALSE(planned.static_reference.contains("wave"));
  EXPECT_EQ(planned.static_reference, resolve_scene(static_reference_scene(pinned)));
  std::ofstream(dir / "out" / "measured_waves.csv", std::ios::app) << "\n";  // new bytes, same numbers
  EXPECT_NE(resolve_scene(scene)["wave"]["record_content"], pinned["wave"]["record_content"]);
  const auto changed = validate_scene(pinned);
  ASSERT_EQ(changed.size(), 1u);
  EXPECT_EQ(changed[0].path, "/wave/record_content");
  // A scene that uses other bars than the record's is refused, naming both.
  scene["bars"]["modulus_GPa"] = 210.0;
  bool named = false;
  for (const InputError& e : validate_scene(scene))
    named |= e.path == "/bars/modulus_GPa" && e.message.find("210") != std::string::npos &&
             e.message.find("200") != std::string::npos;
  EXPECT_TRUE(named);
  // The record as a wave source: a missing record, a second source, another kind are errors.
  json other = scene;
  other["bars"]["modulus_GPa"] = 200.0;
  other["wave"] = {{"record", (dir / "nowhere" / "record.json").string()}};
  auto errors = validate_scene(other);
  ASSERT_FALSE(errors.empty());
  EXPECT_EQ(errors[0].path, "/wave/record");
  EXPECT_NE(errors[0].message.find("cannot open"), std::string::npos) << errors[0].message;
  other["wave"] = {{"record", scene["wave"]["record"]}, {"preset", "wave2"}};
  errors = validate_scene(other);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].path, "/wave");
  other["wave"] = scene["wave"];
  other["type"] = "shpb_brazilian";
  errors = validate_scene(other);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].path, "/type");
  std::filesystem::remove_all(dir);
}

TEST(LabRecord, BadRecordsNameTheLineAndColumn) {
  const RecordDescription d = parse_description(description(), "descr");
  std::string good = "h1\nh2\nh3\n";
  for (int i = 0; i < 200; ++i) good += std::to_string(i) + ",0e-6;0,1;0,2;0,3;0,4\n";
  EXPECT_EQ(read_record_text(good, d, "rec.txt").time_s.size(), 200u);
  const auto with_line = [&](int row, const std::string& text) {
    std::istringstream in(good);
    std::string out, line;
    for (int n = 1; std::getline(in, line); ++n) out += (n == row ? text : line) + "\n";
    return error_of([&] { read_record_text(out, d, "rec.txt"); });
  };
  std::string e = with_line(10, "6,0e-6;0,1;abc;0,3;0,4");
  EXPECT_NE(e.find("rec.txt:10: column 3 (inc_b): 'abc' is not a finite number"), std::string::npos) << e;
  e = with_line(12, "8,0e-6;0,1;0,2;0,3");
  EXPECT_NE(e.find("rec.txt:12: expected 5 columns separated by ';', found 4"), std::string::npos) << e;
  e = with_line(5, "2.0e-6,0.1,0.2,0.3,0.4");
  EXPECT_NE(e.find("rec.txt:5: expected 5 columns separated by ';', found 1"), std::string::npos) << e;
  EXPECT_NE(e.find("','"), std::string::npos) << e;  // the hint names the separator the line holds
  e = with_line(7, "4,0e-6;0.1;0,2;0,3;0,4");
  EXPECT_NE(e.find("rec.txt:7: column 2 (inc_a): '0.1' has a decimal point"), std::string::npos) << e;
  e = with_line(9, "5,5e-6;0,1;0,2;0,3;0,4");
  EXPECT_NE(e.find("rec.txt:9: column 1 (Zeit): time step"), std::string::npos) << e;
  e = with_line(20, std::string("16,0e-6;0,1;\x01\x02secret-file-contents-that-go-on-and-on;0,3;0,4"));
  EXPECT_NE(e.find("rec.txt:20: column 3 (inc_b): '\\x01\\x02secret-file-contents-t...'"), std::string::npos) << e;
  EXPECT_EQ(e.find("and-on"), std::string::npos) << e;
  // The description's errors name their key.
  json bad = description();
  bad["bars"]["modulus_GPa"] = -5;
  EXPECT_NE(error_of([&] { parse_description(bad, "descr.json"); }).find("descr.json: /bars/modulus_GPa"),
            std::string::npos);
  bad = description();
  bad["gauges"]["incident"][0]["columns"] = {"inc_x"};
  EXPECT_NE(error_of([&] { parse_description(bad, "descr.json"); }).find("/gauges/incident/0/columns/0"),
            std::string::npos);
  bad = description();
  bad["gauges"]["transmission"].push_back({{"distance_mm", 300}, {"columns", {"tr_a"}}});
  EXPECT_NE(
      error_of([&] { parse_description(bad, "descr.json"); }).find("/gauges/transmission: 2 stations: expected one"),
      std::string::npos);
  bad = description();
  bad["format"]["separtor"] = ";";
  EXPECT_NE(error_of([&] { parse_description(bad, "descr.json"); }).find("/format/separtor: unknown key"),
            std::string::npos);
}

// The scene checks: a specimen wider than the bars, bars whose end reflections return before the
// pulse's peak; a 575 us pulse on 1.25 m gauges is accepted and separated with the applied wave.
TEST(LabRecord, SceneChecksForLabBars) {
  json j = {
      {"type", "shpb_compression"},
      {"specimen", {{"diameter_mm", 41}, {"thickness_mm", 40}, {"resolution_scale", 10}}},
      {"bars",
       {{"modulus_GPa", 110},
        {"density_kg_m3", 4430},
        {"diameter_mm", 40},
        {"incident_length_mm", 2500},
        {"transmission_length_mm", 2000},
        {"incident_gauge_mm", 1250},
        {"transmission_gauge_mm", 1000}}},
      {"wave",
       {{"shape", "trapezoid"}, {"amplitude_MPa", 100}, {"rise_us", 100}, {"plateau_us", 375}, {"fall_us", 100}}}};
  auto errors = validate_scene(j);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].path, "/specimen/diameter_mm");
  EXPECT_NE(errors[0].message.find("41 mm is wider than the bars (/bars/diameter_mm 40 mm)"), std::string::npos);
  j["bars"]["diameter_mm"] = 50;
  EXPECT_TRUE(validate_scene(j).empty());      // 575 us > 2 x 1.25 m / c = 498 us: accepted now
  j["bars"]["transmission_length_mm"] = 1050;  // its end returns the wave 2 x 50 mm / c = 20 us later
  errors = validate_scene(j);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].path, "/bars/transmission_length_mm");
  EXPECT_NE(errors[0].message.find("20.0"), std::string::npos) << errors[0].message;
}

// A pulse longer than 2 L_g / c: the run separates incident and reflected waves with the applied
// wave, so the analysis sees the same reflected wave as with a gauge far enough away.
TEST(LabRecord, LongPulseIsSeparatedWithTheAppliedWave) {
  json j = coarse_compression();
  j["wave"] = {{"shape", "trapezoid"}, {"amplitude_MPa", 200}, {"rise_us", 100}, {"plateau_us", 150}, {"fall_us", 100}};
  j["bars"] = {{"incident_length_mm", 2400}, {"transmission_length_mm", 1218}, {"incident_gauge_mm", 1500}};
  const json far = run_scene(j, RunOptions{});  // 350 us < 2 x 1.5 m / c = 604 us: the time split
  j["bars"]["incident_gauge_mm"] = 800;         // 350 us > 2 x 0.8 m / c = 322 us: overlapping
  const json near = run_scene(j, RunOptions{});
  EXPECT_NEAR(near["dynamic_strength_MPa"].get<double>(), far["dynamic_strength_MPa"].get<double>(), 1e-9);
  EXPECT_NEAR(near["strain_rate_1_per_s"].get<double>(), far["strain_rate_1_per_s"].get<double>(),
              0.02 * far["strain_rate_1_per_s"].get<double>());
}

// A synthetic record whose 575 us incident pulse overlaps its reflection at the 1.25 m gauge: with a
// second incident station (0.75 m) the import separates them by the two-gauge method and recovers
// the known reflected wave at the face; with one station it is refused, naming the gauge position
// that would separate them.
TEST(LabRecord, OverlappingPulseTwoGaugeImport) {
  const double E = 110e9, rho = 4430, c = std::sqrt(E / rho), dt = 0.2e-6;
  const auto trapezoid = [](double t, double rise, double plateau, double fall, double amplitude) {
    if (t < 0 || t > rise + plateau + fall) return 0.0;
    if (t < rise) return amplitude * t / rise;
    if (t < rise + plateau) return amplitude;
    return amplitude * (rise + plateau + fall - t) / fall;
  };
  // At the face: incident I(t) = -800e-6 trapezoid from t = 0; reflected R(t) = +500e-6 of a shorter one;
  // transmitted T(t) = -300e-6. A station at distance d sees I(t + d/c) + R(t - d/c).
  const auto I = [&](double t) { return trapezoid(t, 80e-6, 415e-6, 80e-6, -800e-6); };
  const auto R = [&](double t) { return trapezoid(t, 60e-6, 300e-6, 100e-6, 500e-6); };
  const auto T = [&](double t) { return trapezoid(t, 100e-6, 375e-6, 100e-6, -300e-6); };
  const double t_face = 400e-6;  // record time at which the incident front reaches face a
  std::ostringstream o;
  o << "t,i1,i2,tr\n";
  for (int i = 0; i < 12000; ++i) {
    const double t = i * dt, tf = t - t_face;
    const double e1 = I(tf + 1.25 / c) + R(tf - 1.25 / c), e2 = I(tf + 0.75 / c) + R(tf - 0.75 / c);
    const double et = T(tf - 1.0 / c);
    o << t << "," << e1 * 1e6 << "," << e2 * 1e6 << "," << et * 1e6 << "\n";
  }
  json dj = {
      {"format", {{"header_lines", 1}, {"separator", ","}, {"columns", {"t", "i1", "i2", "tr"}}}},
      {"channels", {{"unit", "microstrain"}}},
      {"bars",
       {{"modulus_GPa", 110},
        {"density_kg_m3", 4430},
        {"diameter_mm", 50},
        {"poisson", 0.34},
        {"incident_length_mm", 3000},
        {"transmission_length_mm", 2500}}},
      {"gauges",
       {{"incident", {{{"distance_mm", 1250}, {"columns", {"i1"}}}, {{"distance_mm", 750}, {"columns", {"i2"}}}}},
        {"transmission", {{{"distance_mm", 1000}, {"columns", {"tr"}}}}}}},
      {"specimen", {{"type", "compression"}, {"diameter_mm", 41}, {"length_mm", 40}, {"modulus_GPa", 14}}}};
  const RecordDescription d = parse_description(dj, "descr");
  const ImportedRecord r = import_record(read_record_text(o.str(), d, "synthetic.csv"), d);
  EXPECT_EQ(r.separation, "two_gauge");
  EXPECT_NEAR(r.pulse_duration_s, 575e-6, 5e-6);
  double worst = 0;
  for (double t = -50e-6; t < 800e-6; t += 1e-6) {
    worst = std::max(worst, std::abs(value_at(r.faces.reflected, t + t_face) - R(t)));
    worst = std::max(worst, std::abs(value_at(r.faces.incident, t + t_face) - I(t)));
  }
  EXPECT_LT(worst, 0.01 * 800e-6);  // 1 % of the incident amplitude
  dj["gauges"]["incident"].erase(1);
  const std::string e = error_of([&] {
    const RecordDescription one = parse_description(dj, "descr");
    import_record(read_record_text(o.str(), one, "synthetic.csv"), one);
  });
  // c T / 2 = 4983 m/s x 575 us / 2 = 1.43 m: the transmitted pulse (575 us) tells T.
  EXPECT_NE(e.find("gauge at least 14"), std::string::npos) << e;
  EXPECT_NE(e.find("/gauges/incident/1"), std::string::npos) << e;
}

// The command line: import and analyse print JSON and exit 0; a bad record exits 2 with one line
// "shpb record import: FILE:LINE: column N (NAME): ..."; the analysis options are named in its output.
TEST(LabRecord, CommandLine) {
  const Simulated sim = simulate(coarse_compression());
  const auto dir = temp_dir("cli");
  std::ofstream(dir / "test1.txt") << make_record(sim, 2e-4);
  std::ofstream(dir / "descr.json") << description().dump();
  const auto cli = [](const std::vector<std::string>& args, std::string* err_text = nullptr) {
    std::ostringstream out, err;
    const int code = shpb::api::run_cli(args, out, err, shpb::testing::fake_scene_ops());
    if (err_text) *err_text = err.str();
    return std::pair{code, out.str()};
  };
  // shpb pack makes the packing shpb run makes (the resolution scale applied to radii and kn).
  std::ofstream(dir / "scene.json") << coarse_compression().dump();
  const json packed = json::parse(cli({"pack", (dir / "scene.json").string()}).second);
  const json ran = run_scene(coarse_compression(), RunOptions{});
  EXPECT_EQ(packed["particles"], ran["particles"]);
  EXPECT_EQ(packed["bonds"], ran["bonds"]);
  EXPECT_EQ(packed["particles"].get<int>(), 866);
  // One porosity for one packing: the nominal cylinder's, whichever way the run turns the specimen.
  EXPECT_NEAR(packed["porosity"].get<double>(), ran["packing"]["porosity"].get<double>(), 1e-12);
  EXPECT_GT(packed["porosity"].get<double>(), 0.05);
  EXPECT_LT(packed["porosity"].get<double>(), 0.2);
  const auto [code, text] = cli({"record", "import", (dir / "test1.txt").string(), "--describe",
                                 (dir / "descr.json").string(), "--out", (dir / "out").string()});
  ASSERT_EQ(code, 0);
  EXPECT_EQ(json::parse(text)["separation"], "time_window");
  const auto [code2, text2] =
      cli({"record", "analyse", (dir / "out").string(), "--stress", "mean", "--strain-rate", "three_wave"});
  ASSERT_EQ(code2, 0);
  const json a = json::parse(text2);
  EXPECT_EQ(a["options"]["stress"], "mean");
  EXPECT_NE(a["definitions"]["strain_rate_1"].get<std::string>().find("3-wave"), std::string::npos);
  EXPECT_GT(a["dynamic_strength_MPa"].get<double>(), 0.0);
  // The rise rate's fractions as options, named in the output; a window that is no window exits 2.
  const auto [code4, text4] =
      cli({"record", "analyse", (dir / "out").string(), "--rate-rise-from", "0.3", "--rate-rise-to", "0.9"});
  ASSERT_EQ(code4, 0);
  const json a4 = json::parse(text4);
  EXPECT_EQ(a4["options"]["rate_rise_from"], 0.3);
  EXPECT_NE(a4["definitions"]["strain_rate_rise"].get<std::string>().find(
                "from 30 % of the peak stress (on the rise) to 90 %"),
            std::string::npos);
  EXPECT_GT(a4["strain_rate_rise_per_s"].get<double>(), 0.0);
  std::string bad_window;
  EXPECT_EQ(cli({"record", "analyse", (dir / "out").string(), "--rate-rise-from", "0.9", "--rate-rise-to", "0.5"},
                &bad_window)
                .first,
            2);
  EXPECT_NE(bad_window.find("shpb record analyse: analysis: the rise rate's fractions"), std::string::npos)
      << bad_window;
  EXPECT_EQ(json::parse(text)["bar_poisson_source"], "/bars/poisson");
  // Without /bars/poisson the 0.3 default is stated, in record.json and on stderr.
  json no_nu = description();
  no_nu["bars"].erase("poisson");
  std::ofstream(dir / "descr_nu.json") << no_nu.dump();
  std::string note;
  const auto [code_nu, text_nu] = cli({"record", "import", (dir / "test1.txt").string(), "--describe",
                                       (dir / "descr_nu.json").string(), "--out", (dir / "nu").string()},
                                      &note);
  ASSERT_EQ(code_nu, 0);
  EXPECT_EQ(json::parse(text_nu)["bar_poisson_source"], "default 0.3 (no /bars/poisson)");
  EXPECT_NE(note.find("the bars' Poisson's ratio is the default 0.3"), std::string::npos) << note;
  std::ofstream(dir / "bad.txt") << "h1\nh2\nh3\n0,0;0,1;0,2;0,3;0,4\n1,0e-6;0,1;x;0,3;0,4\n";
  std::string err;
  EXPECT_EQ(cli({"record", "import", (dir / "bad.txt").string(), "--describe", (dir / "descr.json").string(), "--out",
                 (dir / "bad").string()},
                &err)
                .first,
            2);
  EXPECT_EQ(err, "shpb record import: bad.txt:5: column 3 (inc_b): 'x' is not a finite number\n");
  EXPECT_FALSE(std::filesystem::exists(dir / "bad"));  // nothing written
  EXPECT_EQ(cli({"record", "analyse", (dir / "nothing").string()}, &err).first, 2);
  EXPECT_NE(err.find("shpb record analyse: "), std::string::npos);
  // The dispersion correction on 12.7 mm bars and this 100 us rise moves the strength little.
  const auto [code3, text3] =
      cli({"record", "import", (dir / "test1.txt").string(), "--describe", (dir / "descr.json").string(), "--out",
           (dir / "disp").string(), "--dispersion-correction"});
  ASSERT_EQ(code3, 0);
  EXPECT_TRUE(json::parse(text3)["dispersion_correction"].get<bool>());
  const json b = json::parse(cli({"record", "analyse", (dir / "disp").string()}).second);
  const json plain = json::parse(cli({"record", "analyse", (dir / "out").string()}).second);
  EXPECT_NEAR(b["dynamic_strength_MPa"].get<double>(), plain["dynamic_strength_MPa"].get<double>(),
              0.02 * plain["dynamic_strength_MPa"].get<double>());
  std::filesystem::remove_all(dir);
}

// The same round trip for the Brazilian disk: the paper's three strain rates and the loading rate
// come back within 1 %.
TEST(LabRecord, BrazilianRecordRecoversTheSimulationsNumbers) {
  json scene = coarse_compression();
  scene["type"] = "shpb_brazilian";
  const Simulated sim = simulate(scene);
  json dj = description();
  dj["specimen"]["type"] = "brazilian";
  const RecordDescription d = parse_description(dj, "descr");
  const ImportedRecord r = import_record(read_record_text(make_record(sim, 2e-4), d, "bd.txt"), d);
  const auto dir = temp_dir("brazilian");
  write_import(r, d, dir, "bd.txt");
  const StoredRecord stored = load_stored_record(dir / "record.json");
  const WaveAnalysis a = analyse_waves(stored.faces, stored.bars, stored.specimen, stored.options);
  expect_recovers(a, sim, 0.02);
  EXPECT_EQ(a.fields["definitions"]["strain_rate_3"], "(1 + 3 nu) slope / E_s (Eq. 11)");
  std::filesystem::remove_all(dir);
}

// --- shaped pulses and the checks of a wrong setup ---

namespace {

// A shaped pulse (a pulse shaper's slow toe): a quadratic toe to 15 % of `amplitude` over `toe`
// (a fraction of the rise), then a straight main rise to the peak at `rise`, a plateau and a fall.
double shaped(double t, double amplitude, double rise, double toe_fraction, double plateau, double fall) {
  const double toe = toe_fraction * rise;
  if (t <= 0 || t >= rise + plateau + fall) return 0.0;
  if (t < toe) return amplitude * 0.15 * (t / toe) * (t / toe);
  if (t < rise) return amplitude * (0.15 + 0.85 * (t - toe) / (rise - toe));
  if (t < rise + plateau) return amplitude;
  return amplitude * (rise + plateau + fall - t) / fall;
}

// The face-time zero of the shaped pulse's main rise back-extrapolated to zero.
double shaped_front(double rise, double toe_fraction) {
  const double toe = toe_fraction * rise;
  return toe - 0.15 * (rise - toe) / 0.85;
}

// A titanium bar set as the lab's (50 mm bars, gauges 1.25 m and 1.00 m, 1.25 MHz, ';'-separated
// volts with a decimal comma and a diametral pair per station, +-10 % bending): the station strains
// from the face waves I, R, T (tension > 0; T's free-end reflection included), offsets and noise.
struct TitaniumRig {
  double E = 110e9, rho = 4430, dt = 0.8e-6, t_face = 600e-6, duration = 1600e-6;
  double gi = 1.25, gt = 1.00, Li = 3.0, Lt = 2.5;
  double strain_per_volt = 1e-3;  // 1 V = 1000 microstrain
  double noise = 0.0;             // strain, each gauge
  double c() const { return std::sqrt(E / rho); }
  std::string record(const std::function<double(double)>& I, const std::function<double(double)>& R,
                     const std::function<double(double)>& T, double gain_error = 1.0) const {
    std::mt19937 rng(11);
    std::normal_distribution<double> n01(0.0, 1.0);
    std::ostringstream o;
    o << "Titan SHPB; Versuch 7\nt;I1;I2;T1;T2\n";
    const double back_t = 2.0 * (Lt - gt) / c();
    char buf[256];
    for (double t = 0; t < duration; t += dt) {
      const double tf = t - t_face;
      const double ei = I(tf + gi / c()) + R(tf - gi / c());
      const double et = T(tf - gt / c()) - T(tf - gt / c() - back_t);  // the free end returns it as tension
      const double v[4] = {(1.1 * ei + noise * n01(rng)) / strain_per_volt * gain_error + 0.05,
                           (0.9 * ei + noise * n01(rng)) / strain_per_volt * gain_error - 0.03,
                           (1.1 * et + noise * n01(rng)) / strain_per_volt * gain_error + 0.02,
                           (0.9 * et + noise * n01(rng)) / strain_per_volt * gain_error + 0.01};
      std::snprintf(buf, sizeof buf, "%.4f;%.7f;%.7f;%.7f;%.7f\n", t * 1e6, v[0], v[1], v[2], v[3]);
      std::string row(buf);
      std::replace(row.begin(), row.end(), '.', ',');
      o << row;
    }
    return o.str();
  }
  json description() const {
    return {{"format",
             {{"header_lines", 2},
              {"separator", ";"},
              {"decimal", ","},
              {"columns", {"t", "I1", "I2", "T1", "T2"}},
              {"time_unit", "us"}}},
            {"channels", {{"unit", "V"}, {"gain", {{"strain_per_volt", strain_per_volt}}}}},
            {"bars",
             {{"modulus_GPa", E / 1e9},
              {"density_kg_m3", rho},
              {"diameter_mm", 50},
              {"poisson", 0.34},
              {"incident_length_mm", Li * 1e3},
              {"transmission_length_mm", Lt * 1e3}}},
            {"gauges",
             {{"incident", {{{"distance_mm", gi * 1e3}, {"columns", {"I1", "I2"}}}}},
              {"transmission", {{{"distance_mm", gt * 1e3}, {"columns", {"T1", "T2"}}}}}}},
            {"specimen", {{"type", "compression"}, {"diameter_mm", 41}, {"length_mm", 40}, {"modulus_GPa", 14}}}};
  }
};

ImportedRecord import_text(const std::string& text, const json& description) {
  const RecordDescription d = parse_description(description, "descr.json");
  return import_record(read_record_text(text, d, "rec.txt"), d);
}

}  // namespace

// Shaped pulses (a toe of 20 % and 40 % of a 150 us rise, 400 us long, 1 % noise) on the titanium
// set: the baseline and noise come from the pre-trigger only, the front is the main rise's
// back-extrapolation wherever the toe lies, the end is the pulse's own fall (about 100 us before the
// reflected toe arrives), the transmitted pulse's end is found before its free-end reflection, and
// the times and margins are reported.
TEST(LabRecordShaped, ToeDoesNotMoveTheFrontOrTheBaseline) {
  TitaniumRig rig;
  rig.noise = 10e-6;  // 1 % of the 1000 microstrain peak
  const double c = rig.c(), rise = 150e-6, plateau = 150e-6, fall = 100e-6;
  for (const double toe : {0.2, 0.4}) {
    const auto I = [&](double t) { return -1000e-6 * shaped(t, 1.0, rise, toe, plateau, fall); };
    const auto R = [&](double t) { return -0.6 * I(t); };
    const auto T = [&](double t) { return 0.4 * I(t); };
    const ImportedRecord r = import_text(rig.record(I, R, T), rig.description());
    const double at_gauge = rig.t_face - rig.gi / c;  // the pulse's t = 0 at the incident gauge
    EXPECT_EQ(r.separation, "time_window") << "toe " << toe;
    EXPECT_NEAR(r.front_s, at_gauge + shaped_front(rise, toe), 1.5e-6) << "toe " << toe;
    // The end: the fall through max(2 % of the peak, 5 noise), 3.5 % here.
    const double level = std::max(0.02, 5 * r.noise_microstrain / 1000.0);
    EXPECT_NEAR(r.end_s, at_gauge + 400e-6 - level * fall, 1.5e-6) << "toe " << toe;
    EXPECT_GT(r.toe_start_s, at_gauge);
    EXPECT_LT(r.toe_start_s, at_gauge + 0.5 * toe * rise) << "toe " << toe;
    EXPECT_NEAR(r.reflected_arrival_s - r.end_s, 2 * rig.gi / c - 400e-6 + (r.toe_start_s - at_gauge) + level * fall,
                1.5e-6);
    EXPECT_GT(r.reflected_arrival_s - r.end_s, 90e-6);
    EXPECT_NEAR(r.pulse_duration_s, 400e-6 - (r.toe_start_s - at_gauge) - level * fall, 1.5e-6);
    // Offsets 0.05 and -0.03 V exactly, the noise of the pair mean 10 / sqrt(2) microstrain within 10 %.
    EXPECT_NEAR(r.channels[0].baseline, 0.05, 0.002);
    EXPECT_NEAR(r.channels[1].baseline, -0.03, 0.002);
    EXPECT_NEAR(r.noise_microstrain, 10.0 / std::sqrt(2.0), 0.1 * 10.0 / std::sqrt(2.0)) << "toe " << toe;
    EXPECT_LT(r.baseline_end_s, at_gauge);
    // The transmitted pulse ends (400 us) before its free end's reflection returns (602 us after).
    const double tr_start = rig.t_face + rig.gt / c;
    const double tr_level = std::max(0.02, 5 * r.noise_microstrain / 400.0);
    EXPECT_NEAR(r.transmitted_end_s, tr_start + 400e-6 - tr_level * fall, 2e-6);
    EXPECT_NEAR(r.transmitted_reflection_s - r.transmitted_start_s, 2 * (rig.Lt - rig.gt) / c, 1e-9);
    // The faces see I and R back, toe included, within the noise.
    double worst = 0;
    for (double t = -50e-6; t < 450e-6; t += 1e-6) {
      worst = std::max(worst, std::abs(value_at(r.faces.incident, t + rig.t_face) - I(t)));
      worst = std::max(worst, std::abs(value_at(r.faces.reflected, t + rig.t_face) - R(t)));
    }
    EXPECT_LT(worst, 50e-6);  // 5 noise standard deviations of the pair mean
  }
}

// The refusal of an overlapping pulse counts the transmitted pulse without the free end's
// reflection (575 us, not the 1,100 us to the record's end) and suggests the gauge position from it.
TEST(LabRecordShaped, OverlapRefusalCountsThePulseOnly) {
  TitaniumRig rig;
  const auto trapezoid = [](double t, double rise, double plateau, double fall, double amplitude) {
    if (t < 0 || t > rise + plateau + fall) return 0.0;
    if (t < rise) return amplitude * t / rise;
    if (t < rise + plateau) return amplitude;
    return amplitude * (rise + plateau + fall - t) / fall;
  };
  rig.duration = 2200e-6;
  const auto I = [&](double t) { return trapezoid(t, 80e-6, 415e-6, 80e-6, -800e-6); };
  const auto R = [&](double t) { return -0.6 * I(t); };
  const auto T = [&](double t) { return 0.4 * I(t); };
  const std::string e = error_of([&] { import_text(rig.record(I, R, T), rig.description()); });
  // c T / 2 = 4983 m/s x 575 us / 2 = 1.43 m.
  EXPECT_NE(e.find("the transmitted pulse lasts 57"), std::string::npos) << e;
  EXPECT_NE(e.find("gauge at least 14"), std::string::npos) << e;
}

// Checks of a wrong setup, each an error naming its key (the CLI exits 2 with it).
TEST(LabRecordShaped, StationsAtOneDistance) {
  TitaniumRig rig;
  json dj = rig.description();
  dj["gauges"]["incident"] = {{{"distance_mm", 1250}, {"columns", {"I1"}}},
                              {{"distance_mm", 1250}, {"columns", {"I2"}}}};
  const std::string e = error_of([&] { parse_description(dj, "descr.json"); });
  EXPECT_NE(
      e.find("descr.json: /gauges/incident/1/distance_mm: 1250 mm: the two incident stations lie at one distance"),
      std::string::npos)
      << e;
  EXPECT_NE(e.find("one station with two columns"), std::string::npos) << e;
}

// A diametral pair declared as two stations at made-up distances: the record shows no delay between
// them, where 500 mm would give 100 us; refused before the separation invents a 1,500 us pulse.
TEST(LabRecordShaped, MadeUpStationSeparation) {
  TitaniumRig rig;
  rig.duration = 2200e-6;
  const auto I = [&](double t) { return -800e-6 * shaped(t, 1.0, 100e-6, 0.3, 375e-6, 100e-6); };
  const auto R = [&](double t) { return -0.6 * I(t); };
  const auto T = [&](double t) { return 0.4 * I(t); };
  json dj = rig.description();
  dj["gauges"]["incident"] = {{{"distance_mm", 1250}, {"columns", {"I1"}}},
                              {{"distance_mm", 750}, {"columns", {"I2"}}}};
  const std::string e = error_of([&] { import_text(rig.record(I, R, T), dj); });
  EXPECT_NE(e.find("/gauges/incident/1/distance_mm: the incident wave reaches station 1 (750 mm) 0 us after station 0 "
                   "(1250 mm) by the record (its half-rise), where the declared distances give 100.34 us: the record "
                   "puts the stations 0 mm apart"),
            std::string::npos)
      << e;  // (1250 - 750) mm / c = 100.34 us
  EXPECT_NE(e.find("one station with"), std::string::npos) << e;
}

// A gain 100x too large: 9.6 % strain in a titanium bar, refused naming the gain; with a stated
// yield the limit is yield / E.
TEST(LabRecordShaped, BarStrainAboveTheLimit) {
  TitaniumRig rig;
  const auto I = [&](double t) { return -960e-6 * shaped(t, 1.0, 150e-6, 0.3, 150e-6, 100e-6); };
  const auto R = [&](double t) { return -0.6 * I(t); };
  const auto T = [&](double t) { return 0.4 * I(t); };
  json dj = rig.description();
  dj["channels"]["gain"]["strain_per_volt"] = 0.1;  // the record was written at 1e-3 per volt
  std::string e = error_of([&] { import_text(rig.record(I, R, T), dj); });
  EXPECT_NE(e.find("the incident bar's strain reaches 9.6 % (96000 microstrain)"), std::string::npos) << e;
  EXPECT_NE(e.find("/channels/gain"), std::string::npos) << e;
  // Single-sample spikes of 20 % strain (glitches) after the pulses and on the incident plateau are
  // not pulses, peaks or ends: the same import as without them.
  dj = rig.description();
  const ImportedRecord clean = import_text(rig.record(I, R, T), dj);
  std::string spiked = rig.record(I, R, T);
  for (const char* at : {"\n1500,0000;", "\n560,0000;"}) {  // after the pulses; on the incident plateau
    const auto row = spiked.find(at);
    ASSERT_NE(row, std::string::npos) << at;
    spiked.replace(spiked.find(';', row + 1) + 1, 9, "200,00000");
  }
  const ImportedRecord glitched = import_text(spiked, dj);
  EXPECT_NEAR(glitched.front_s, clean.front_s, 1e-9);
  EXPECT_NEAR(glitched.end_s, clean.end_s, 1e-9);
  EXPECT_NEAR(glitched.pulse_duration_s, clean.pulse_duration_s, 1e-9);
  dj["bars"]["yield_MPa"] = 50;  // 50 MPa / 110 GPa = 0.045 %: the 960 microstrain pulse is above it
  e = error_of([&] { import_text(rig.record(I, R, T), dj); });
  EXPECT_NE(e.find("above 0.0454545 % (/bars/yield_MPa 50 MPa"), std::string::npos) << e;
  dj = rig.description();
  dj["analysis"]["max_bar_strain"] = 0.02;
  dj["channels"]["gain"]["strain_per_volt"] = 0.01;  // 0.96 % < 2 %: accepted
  EXPECT_EQ(error_of([&] { import_text(rig.record(I, R, T), dj); }), "");
}

// Channels that read compression as positive, declared as tension-positive: the incident pulse of a
// compression test comes out tensile; refused naming /channels/compression_positive.
TEST(LabRecordShaped, TensileIncidentPulse) {
  TitaniumRig rig;
  const auto I = [&](double t) { return 800e-6 * shaped(t, 1.0, 150e-6, 0.3, 150e-6, 100e-6); };  // compression > 0
  const auto R = [&](double t) { return -0.6 * I(t); };
  const auto T = [&](double t) { return 0.4 * I(t); };
  json dj = rig.description();
  const std::string e = error_of([&] { import_text(rig.record(I, R, T), dj); });
  EXPECT_NE(e.find("the incident pulse is tensile"), std::string::npos) << e;
  EXPECT_NE(e.find("compression test"), std::string::npos) << e;
  EXPECT_NE(e.find("/channels/compression_positive true"), std::string::npos) << e;
  dj["channels"]["compression_positive"] = true;
  EXPECT_EQ(error_of([&] { import_text(rig.record(I, R, T), dj); }), "");
}

// The rise strain rate (the mean strain rate from 50 % of the peak stress to the peak) against its
// closed form: eps_R = a t gives the 1-wave rate 2 c a t / L_s, whose mean over [t_50, t_p] is
// 2 c a (t_50 + t_p) / 2 / L_s; the stress rises linearly to its peak at t_p, so t_50 = t_p / 2.
TEST(LabRecordShaped, RiseStrainRateClosedForm) {
  BarsSpec bars;
  bars.modulus_Pa = 110e9;
  bars.density_kg_m3 = 4430;
  bars.diameter_m = 0.05;
  SpecimenSpecRecord sp;
  sp.diameter_m = 0.041;
  sp.length_m = 0.040;
  sp.modulus_Pa = 14e9;
  const double dt = 0.8e-6, tp = 200e-6, a = 1.0;  // eps_R = a t (1/s)
  Signal inc{0, dt, {}}, refl{0, dt, {}}, trans{0, dt, {}};
  for (double t = 0; t < 600e-6; t += dt) {
    const double ramp = t < tp ? t / tp : std::max(0.0, 1.0 - (t - tp) / 100e-6);
    trans.values.push_back(-400e-6 * ramp);
    refl.values.push_back(t < tp ? a * t * 1e-3 : 0.0);
    inc.values.push_back(-400e-6 * ramp - refl.values.back());
  }
  const double c = bars.wave_speed();
  const auto expected = [&](double from, double to) { return 2 * c * a * 1e-3 * 0.5 * (from + to) * tp / sp.length_m; };
  AnalysisOptions o;
  const WaveAnalysis w = analyse_waves(FaceStrains{inc, refl, trans}, bars, sp, o);
  EXPECT_NEAR(w.rise_strain_rate, expected(0.5, 1.0), 0.002 * expected(0.5, 1.0));
  EXPECT_NEAR(w.rise_window_s.first, 0.5 * tp, dt);
  EXPECT_EQ(w.fields["definitions"]["strain_rate_rise"],
            "1-wave: 2 c eps_R / L_s, mean from 50 % of the peak stress (on the rise) to the peak");
  o.rise_from = 0.3;
  o.rise_to = 0.9;
  const WaveAnalysis w2 = analyse_waves(FaceStrains{inc, refl, trans}, bars, sp, o);
  EXPECT_NEAR(w2.rise_strain_rate, expected(0.3, 0.9), 0.002 * expected(0.3, 0.9));
  EXPECT_NE(w2.fields["definitions"]["strain_rate_rise"].get<std::string>().find(
                "from 30 % of the peak stress (on the rise) to 90 %"),
            std::string::npos);
  o.rise_from = 0.9;
  o.rise_to = 0.5;
  EXPECT_NE(error_of([&] {
              analyse_waves(FaceStrains{inc, refl, trans}, bars, sp, o);
            }).find("expected 0 < from < to <= 1"),
            std::string::npos);
}

// The description through the bounded reader: a FIFO, /dev/zero and a number beyond a double are
// input errors (exit 2) that name the file or the key, at once.
TEST(LabRecordShaped, DescriptionReadsAreBounded) {
  const auto dir = temp_dir("bounded");
  const auto cli = [](const std::vector<std::string>& args, std::string* err_text = nullptr) {
    std::ostringstream out, err;
    const int code = shpb::api::run_cli(args, out, err, shpb::testing::fake_scene_ops());
    if (err_text) *err_text = err.str();
    return std::pair{code, out.str()};
  };
  TitaniumRig rig;
  std::ofstream(dir / "rec.txt") << "header\n";
  std::string dj = rig.description().dump();
  const auto at = dj.find("\"modulus_GPa\":110");
  ASSERT_NE(at, std::string::npos);
  dj.replace(at, 17, "\"modulus_GPa\":1e999");
  std::ofstream(dir / "overflow.json") << dj;
  std::string err;
  EXPECT_EQ(cli({"record", "import", (dir / "rec.txt").string(), "--describe", (dir / "overflow.json").string(),
                 "--out", (dir / "out").string()},
                &err)
                .first,
            2);
  EXPECT_EQ(err,
            "shpb record import: overflow.json: /bars/modulus_GPa: a number beyond the range of a double "
            "(expected a finite number)\n");
  ASSERT_EQ(::mkfifo((dir / "fifo").c_str(), 0600), 0);
  EXPECT_EQ(cli({"record", "import", (dir / "rec.txt").string(), "--describe", (dir / "fifo").string(), "--out",
                 (dir / "out").string()},
                &err)
                .first,
            2);
  EXPECT_NE(err.find("not a regular file"), std::string::npos) << err;
  EXPECT_EQ(cli({"record", "import", "/dev/zero", "--describe", (dir / "overflow.json").string(), "--out",
                 (dir / "out").string()},
                &err)
                .first,
            2);
  std::ofstream(dir / "descr.json") << rig.description().dump();
  EXPECT_EQ(cli({"record", "import", "/dev/zero", "--describe", (dir / "descr.json").string(), "--out",
                 (dir / "out").string()},
                &err)
                .first,
            2);
  EXPECT_NE(err.find("/dev/zero: not a regular file"), std::string::npos) << err;
  EXPECT_EQ(cli({"record", "import", (dir / "fifo").string(), "--describe", (dir / "descr.json").string(), "--out",
                 (dir / "out").string()},
                &err)
                .first,
            2);
  EXPECT_NE(err.find("not a regular file"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));
  // --out naming a file is an input error too.
  std::ofstream(dir / "a_file") << "x";
  {
    TitaniumRig ti;
    const auto I = [&](double t) { return -800e-6 * shaped(t, 1.0, 150e-6, 0.3, 150e-6, 100e-6); };
    std::ofstream(dir / "ti.txt") << ti.record(
        I, [&](double t) { return -0.6 * I(t); }, [&](double t) { return 0.4 * I(t); });
  }
  EXPECT_EQ(cli({"record", "import", (dir / "ti.txt").string(), "--describe", (dir / "descr.json").string(), "--out",
                 (dir / "a_file").string()},
                &err)
                .first,
            2);
  EXPECT_NE(err.find("shpb record import: --out '"), std::string::npos) << err;
  // shpb --version prints the solver's version.
  const auto [code, text] = cli({"--version"});
  EXPECT_EQ(code, 0);
  EXPECT_EQ(text, std::string("shpb ") + kSolverVersion + "\n");
  std::filesystem::remove_all(dir);
}

// A simulation driven by a shaped pulse (a toe over 30 % of a 100 us rise), its gauges written as a
// lab file (volts, offsets, noise, decimal comma, a diametral pair), imported and analysed: the
// simulation's own strength, rates and loading rate within 1 %, the front at the main rise's
// back-extrapolation.
TEST(LabRecordShaped, ShapedPulseRecoversTheSimulationsNumbers) {
  json scene = coarse_compression();
  json samples = json::array();
  for (int t = 0; t <= 221; ++t) samples.push_back({t, 298.0 * shaped(t * 1e-6, 1.0, 100e-6, 0.3, 60e-6, 60e-6)});
  scene["wave"] = {{"shape", "csv"}, {"samples", samples}};
  const Simulated sim = simulate(scene);
  const RecordDescription d = parse_description(description(), "descr");
  const std::string text = make_record(sim, 2e-4);
  // With SHPB_RECORD_EXAMPLE_DIR set, the record, its description and the simulation's numbers are
  // kept there as shaped.txt, descr.json, shaped_simulation.json (docs/lab-records.md works through them).
  if (const char* keep = std::getenv("SHPB_RECORD_EXAMPLE_DIR")) {
    const std::filesystem::path k(keep);
    std::filesystem::create_directories(k);
    std::ofstream(k / "shaped.txt") << text;
    std::ofstream(k / "descr.json") << description().dump(2) << "\n";
    json fields;
    for (const char* f : {"dynamic_strength_MPa", "strain_rate_1_per_s", "strain_rate_2_per_s", "strain_rate_3_per_s",
                          "loading_rate_GPa_per_s", "equilibrium_error"})
      fields[f] = sim.field(f);
    std::ofstream(k / "shaped_simulation.json") << fields.dump(2) << "\n";
  }
  const ImportedRecord r = import_record(read_record_text(text, d, "shaped.txt"), d);
  EXPECT_EQ(r.separation, "time_window");
  const double c = std::sqrt(200e9 / 8100.0);
  EXPECT_NEAR(r.front_s, 0.900 / c - 150e-6 + shaped_front(100e-6, 0.3), 1.5e-6);
  EXPECT_LT(r.toe_start_s, r.front_s - 5e-6);
  const auto dir = temp_dir("shaped");
  const json summary = write_import(r, d, dir, "shaped.txt");
  EXPECT_GT(summary["detection"]["margin_to_reflected_us"].get<double>(), 100.0);
  const StoredRecord stored = load_stored_record(dir / "record.json");
  const WaveAnalysis a = analyse_waves(stored.faces, stored.bars, stored.specimen, stored.options);
  expect_recovers(a, sim);
  std::filesystem::remove_all(dir);
}

// The import's scene.json runs as written: the lab's 41 x 40 mm specimen would need 1.84e6 particles
// at the paper's resolution (the run limit is 5e5), so the scene takes the least resolution scale
// within the limit (1.58) and says so; a stated scale and density are written as given.
TEST(LabRecordShaped, ImportedSceneRunsAsWritten) {
  TitaniumRig rig;
  const auto I = [&](double t) { return -800e-6 * shaped(t, 1.0, 150e-6, 0.3, 150e-6, 100e-6); };
  const auto R = [&](double t) { return -0.6 * I(t); };
  const auto T = [&](double t) { return 0.4 * I(t); };
  const auto dir = temp_dir("as_written");
  const std::string text = rig.record(I, R, T);
  json dj = rig.description();
  const RecordDescription d = parse_description(dj, "descr.json");
  const ImportedRecord r = import_record(read_record_text(text, d, "rec.txt"), d);
  EXPECT_NEAR(r.scene_resolution_scale, 1.58, 1e-12);
  bool said = false;
  for (const std::string& w : r.warnings) said |= w.find("its /specimen/resolution_scale is 1.58") != std::string::npos;
  EXPECT_TRUE(said);
  write_import(r, d, dir, "rec.txt");
  const json scene = json::parse(std::ifstream(dir / "scene.json"));
  EXPECT_TRUE(validate_scene(scene).empty());
  std::vector<InputError> errors;
  const Scene parsed = parse_scene(scene, errors);
  EXPECT_TRUE(errors.empty());
  const CostEstimate cost = estimate_cost(parsed);
  EXPECT_TRUE(check_cost(cost, CostLimits{}).empty());
  EXPECT_NEAR(cost.particles, r.scene_particles, 1e-6 * r.scene_particles);
  dj["specimen"]["resolution_scale"] = 3.0;
  dj["specimen"]["density_kg_m3"] = 2650;
  const RecordDescription d3 = parse_description(dj, "descr.json");
  write_import(import_record(read_record_text(text, d3, "rec.txt"), d3), d3, dir, "rec.txt");
  const json scene3 = json::parse(std::ifstream(dir / "scene.json"));
  EXPECT_EQ(scene3["specimen"]["resolution_scale"], 3.0);
  EXPECT_EQ(scene3["specimen"]["density_kg_m3"], 2650.0);
  EXPECT_TRUE(validate_scene(scene3).empty());
  std::filesystem::remove_all(dir);
}
