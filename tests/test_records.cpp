// Lab records (solver/records): a small simulation's gauges written as a lab file would be (volts
// with a bridge gain, baseline offsets, noise, a decimal comma, a diametral pair of gauges per bar),
// imported and analysed, give the simulation's own strength and rates back within 1 %; a run driven
// by the imported pulse compares with it; bad records name their line and column; the new scene
// checks refuse what they should.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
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

using namespace shpb::solver;
using namespace shpb::solver::records;
using nlohmann::json;

namespace {

// A coarse compression scene (resolution scale 4, 866 particles); the full particle window, so that
// the gauges record the whole pulse as a lab's would.
json coarse_compression() {
  return {{"type", "shpb_compression"}, {"specimen", {{"resolution_scale", 4.0}}}, {"wave", {{"preset", "wave2"}}},
          {"bars", {{"stop_drop", 0.0}}}};
}

struct Simulated {
  RunRecord rec;
  const Dataset* find(const std::string& path) const {
    for (const Dataset& d : rec.datasets)
      if (d.path == path) return &d;
    return nullptr;
  }
  double field(const std::string& name) const {
    for (const ResultField& f : rec.fields)
      if (f.name == name) return std::get<double>(f.value);
    return NAN;
  }
};

Simulated simulate(const json& scene) {
  std::vector<InputError> errors;
  const Scene s = effective(parse_scene(scene, errors));
  EXPECT_TRUE(errors.empty());
  const Packing packing = scene_genesis(s);
  return Simulated{run_kind(s, scene_world(s, packing))};
}

// The description of the lab file make_record writes (Table 3 bars, Table 5 gauges, 12.7 mm cylinder).
json description() {
  return {{"format", {{"header_lines", 3}, {"separator", ";"}, {"decimal", ","},
                      {"columns", {"Zeit", "inc_a", "inc_b", "tr_a", "tr_b"}}, {"time_column", "Zeit"},
                      {"time_unit", "s"}}},
          {"channels", {{"unit", "V"}, {"gain", {{"bridge_factor", 2}, {"gauge_factor", 2.1}, {"excitation_V", 10},
                                                 {"amplifier_gain", 100}}}}},
          {"bars", {{"modulus_GPa", 200}, {"density_kg_m3", 8100}, {"diameter_mm", 12.7}, {"poisson", 0.29},
                    {"incident_length_mm", 1830}, {"transmission_length_mm", 1218}}},
          {"gauges", {{"incident", {{{"distance_mm", 930}, {"columns", {"inc_a", "inc_b"}}}}},
                      {"transmission", {{{"distance_mm", 605}, {"columns", {"tr_a", "tr_b"}}}}}}},
          {"specimen", {{"type", "compression"}, {"diameter_mm", 12.7}, {"length_mm", 12.7}, {"modulus_GPa", 27.3},
                        {"poisson", 0.162}}}};
}

// The simulation's gauges as a lab file: V = eps / g + offset + noise, g = 4 / (n GF V_ex G); each
// gauge of a pair carries +-10 % bending that the pair's mean cancels; trigger at -150 us.
std::string make_record(const Simulated& sim, double noise_fraction) {
  const double g = 4.0 / (2.0 * 2.1 * 10.0 * 100.0);
  const auto& t = sim.find("/gauges/time")->values;
  const auto& inc = sim.find("/gauges/incident_strain")->values;
  const auto& tr = sim.find("/gauges/transmission_strain")->values;
  double peak = 0;
  for (double v : inc) peak = std::max(peak, std::abs(v));
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, noise_fraction * peak / g);
  std::ostringstream o;
  o << "SHPB-Messung; Probe 1\nKanal;A;B;C;D\nZeit;inc_a;inc_b;tr_a;tr_b\n";
  char buf[256];
  // A 10 MHz digitiser: the gauges (sampled uniformly, every sample_every x dt) resampled to
  // 0.1 us whatever step the simulation took, so the record and its noise do not change with it.
  constexpr double kSpacing = 0.1e-6;
  const double spacing = (t.back() - t.front()) / static_cast<double>(t.size() - 1);
  const auto n = static_cast<std::size_t>((t.back() - t.front()) / kSpacing) + 1;
  const Signal e_inc = resample(Signal{t.front(), spacing, inc}, t.front(), kSpacing, n);
  const Signal e_tr = resample(Signal{t.front(), spacing, tr}, t.front(), kSpacing, n);
  for (std::size_t k = 0; k < n; ++k) {
    const double ia = e_inc.values[k] * 1.1 / g + 0.05 + noise(rng), ib = e_inc.values[k] * 0.9 / g - 0.03 + noise(rng);
    const double ta = e_tr.values[k] * 1.1 / g + 0.02 + noise(rng), tb = e_tr.values[k] * 0.9 / g + 0.01 + noise(rng);
    std::snprintf(buf, sizeof buf, "%.10f;%.7f;%.7f;%.7f;%.7f\n", e_inc.time(k) - 150e-6, ia, ib, ta, tb);
    std::string row(buf);
    for (char& c : row)
      if (c == '.') c = ',';
    o << row;
  }
  return o.str();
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
  EXPECT_NEAR(a.loading_rate_Pa_s / 1e9, sim.field("loading_rate_GPa_per_s"), 0.01 * sim.field("loading_rate_GPa_per_s"));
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
  // the 2 % crossing of a 100 us rise lies 2 us later.
  const double c = std::sqrt(200e9 / 8100.0);
  EXPECT_NEAR(r.front_s, 0.900 / c - 150e-6 + 2e-6, 1.0e-6);
  EXPECT_NEAR(r.pulse_duration_s, 220e-6, 6e-6);
  write_import(r, d, dir / "out", "test1.txt");
  for (const char* f : {"incident_wave.csv", "measured_waves.csv", "record.json", "scene.json"})
    EXPECT_TRUE(std::filesystem::exists(dir / "out" / f)) << f;
  const StoredRecord stored = load_stored_record(dir / "out" / "record.json");
  const WaveAnalysis a = analyse_waves(stored.faces, stored.bars, stored.specimen);
  expect_recovers(a, sim);
  EXPECT_NEAR(a.equilibrium.measure, sim.field("equilibrium_error"), 0.02);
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
  const RecordDescription d = parse_description(description(), "descr");
  write_import(import_record(read_record_file(dir / "test1.txt", d), d), d, dir / "out", "test1.txt");
  std::ifstream in(dir / "out" / "scene.json");
  json scene = json::parse(in);
  EXPECT_EQ(scene["wave"]["record"], std::filesystem::absolute(dir / "out" / "record.json").lexically_normal().string());
  scene["specimen"]["resolution_scale"] = 4.0;
  RunOptions options;
  options.out_dir = dir / "run";
  const json result = run_scene(scene, options);
  ASSERT_TRUE(result.contains("record_comparison"));
  const json& cmp = result["record_comparison"];
  EXPECT_EQ(result["particle_window_end"], "tail");
  EXPECT_TRUE(std::filesystem::exists(dir / "run" / "record_comparison.svg"));
  const double ms = cmp["dynamic_strength_MPa"]["measured"], ss = cmp["dynamic_strength_MPa"]["simulated"];
  EXPECT_NEAR(ss, ms, 0.05 * ms);
  EXPECT_LT(cmp["reflected"]["rms_relative"].get<double>(), 0.1);
  EXPECT_LT(cmp["transmitted"]["rms_relative"].get<double>(), 0.15);
  EXPECT_NEAR(cmp["transmitted"]["simulated"]["peak_time_us"].get<double>(),
              cmp["transmitted"]["measured"]["peak_time_us"].get<double>(), 5.0);
  EXPECT_EQ(resolve_scene(scene)["wave"]["record"], scene["wave"]["record"]);
  // The record's content is in the resolved scene, and so in the run's identity: a record changed
  // after submission gives another resolved scene, and a scene resolved before is refused.
  const json pinned = resolve_scene(scene);
  ASSERT_TRUE(pinned["wave"].contains("record_content"));
  EXPECT_TRUE(validate_scene(pinned).empty());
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
  EXPECT_NE(error_of([&] { parse_description(bad, "descr.json"); }).find("descr.json: /bars/modulus_GPa"), std::string::npos);
  bad = description();
  bad["gauges"]["incident"][0]["columns"] = {"inc_x"};
  EXPECT_NE(error_of([&] { parse_description(bad, "descr.json"); }).find("/gauges/incident/0/columns/0"), std::string::npos);
  bad = description();
  bad["gauges"]["transmission"].push_back({{"distance_mm", 300}, {"columns", {"tr_a"}}});
  EXPECT_NE(error_of([&] { parse_description(bad, "descr.json"); }).find("/gauges/transmission: 2 stations: expected one"),
            std::string::npos);
  bad = description();
  bad["format"]["separtor"] = ";";
  EXPECT_NE(error_of([&] { parse_description(bad, "descr.json"); }).find("/format/separtor: unknown key"), std::string::npos);
}

// The scene checks: a specimen wider than the bars, bars whose end reflections return before the
// pulse's peak; a 575 us pulse on 1.25 m gauges is accepted and separated with the applied wave.
TEST(LabRecord, SceneChecksForLabBars) {
  json j = {{"type", "shpb_compression"}, {"specimen", {{"diameter_mm", 41}, {"thickness_mm", 40}, {"resolution_scale", 10}}},
            {"bars", {{"modulus_GPa", 110}, {"density_kg_m3", 4430}, {"diameter_mm", 40}, {"incident_length_mm", 2500},
                      {"transmission_length_mm", 2000}, {"incident_gauge_mm", 1250}, {"transmission_gauge_mm", 1000}}},
            {"wave", {{"shape", "trapezoid"}, {"amplitude_MPa", 100}, {"rise_us", 100}, {"plateau_us", 375}, {"fall_us", 100}}}};
  auto errors = validate_scene(j);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].path, "/specimen/diameter_mm");
  EXPECT_NE(errors[0].message.find("41 mm is wider than the bars (/bars/diameter_mm 40 mm)"), std::string::npos);
  j["bars"]["diameter_mm"] = 50;
  EXPECT_TRUE(validate_scene(j).empty());  // 575 us > 2 x 1.25 m / c = 498 us: accepted now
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
  j["bars"]["incident_gauge_mm"] = 800;          // 350 us > 2 x 0.8 m / c = 322 us: overlapping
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
  json dj = {{"format", {{"header_lines", 1}, {"separator", ","}, {"columns", {"t", "i1", "i2", "tr"}}}},
             {"channels", {{"unit", "microstrain"}}},
             {"bars", {{"modulus_GPa", 110}, {"density_kg_m3", 4430}, {"diameter_mm", 50}, {"poisson", 0.34},
                       {"incident_length_mm", 3000}, {"transmission_length_mm", 2500}}},
             {"gauges", {{"incident", {{{"distance_mm", 1250}, {"columns", {"i1"}}}, {{"distance_mm", 750}, {"columns", {"i2"}}}}},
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
  const auto [code, text] = cli({"record", "import", (dir / "test1.txt").string(), "--describe",
                                 (dir / "descr.json").string(), "--out", (dir / "out").string()});
  ASSERT_EQ(code, 0);
  EXPECT_EQ(json::parse(text)["separation"], "time_window");
  const auto [code2, text2] = cli({"record", "analyse", (dir / "out").string(), "--stress", "mean", "--strain-rate", "three_wave"});
  ASSERT_EQ(code2, 0);
  const json a = json::parse(text2);
  EXPECT_EQ(a["options"]["stress"], "mean");
  EXPECT_NE(a["definitions"]["strain_rate_1"].get<std::string>().find("3-wave"), std::string::npos);
  EXPECT_GT(a["dynamic_strength_MPa"].get<double>(), 0.0);
  std::ofstream(dir / "bad.txt") << "h1\nh2\nh3\n0,0;0,1;0,2;0,3;0,4\n1,0e-6;0,1;x;0,3;0,4\n";
  std::string err;
  EXPECT_EQ(cli({"record", "import", (dir / "bad.txt").string(), "--describe", (dir / "descr.json").string(), "--out",
                 (dir / "bad").string()}, &err).first, 2);
  EXPECT_EQ(err, "shpb record import: bad.txt:5: column 3 (inc_b): 'x' is not a finite number\n");
  EXPECT_FALSE(std::filesystem::exists(dir / "bad"));  // nothing written
  EXPECT_EQ(cli({"record", "analyse", (dir / "nothing").string()}, &err).first, 2);
  EXPECT_NE(err.find("shpb record analyse: "), std::string::npos);
  // The dispersion correction on 12.7 mm bars and this 100 us rise moves the strength little.
  const auto [code3, text3] = cli({"record", "import", (dir / "test1.txt").string(), "--describe", (dir / "descr.json").string(),
                                   "--out", (dir / "disp").string(), "--dispersion-correction"});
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
  const WaveAnalysis a = analyse_waves(stored.faces, stored.bars, stored.specimen);
  expect_recovers(a, sim, 0.02);
  EXPECT_EQ(a.fields["definitions"]["strain_rate_3"], "(1 + 3 nu) slope / E_s (Eq. 11)");
  std::filesystem::remove_all(dir);
}
