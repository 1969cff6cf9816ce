// tests/record_test_util: a simulation's bar gauges written as a lab record would be (volts through
// a half bridge, offsets, noise, +-10 % bending on each gauge of a diametral pair, a decimal comma,
// `;` separators, three header lines, the trigger 150 us before t = 0) and that record's
// description, for the record tests (test_records.cpp) and the fit's record targets (test_fit.cpp).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "solver/io/scene_json.hpp"
#include "solver/records/lab_record.hpp"
#include "solver/run_scene.hpp"
#include "solver/scenes/scene_run.hpp"

namespace shpb::testing::lab {

using nlohmann::json;
using namespace shpb::solver;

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

inline Simulated simulate(const json& scene) {
  std::vector<InputError> errors;
  const Scene s = effective(parse_scene(scene, errors));
  EXPECT_TRUE(errors.empty());
  const Packing packing = scene_genesis(s);
  return Simulated{run_kind(s, scene_world(s, packing))};
}

// The description of the lab file make_record writes (Table 3 bars, Table 5 gauges, 12.7 mm cylinder).
inline json description() {
  return {{"format",
           {{"header_lines", 3},
            {"separator", ";"},
            {"decimal", ","},
            {"columns", {"Zeit", "inc_a", "inc_b", "tr_a", "tr_b"}},
            {"time_column", "Zeit"},
            {"time_unit", "s"}}},
          {"channels",
           {{"unit", "V"},
            {"gain", {{"bridge_factor", 2}, {"gauge_factor", 2.1}, {"excitation_V", 10}, {"amplifier_gain", 100}}}}},
          {"bars",
           {{"modulus_GPa", 200},
            {"density_kg_m3", 8100},
            {"diameter_mm", 12.7},
            {"poisson", 0.29},
            {"incident_length_mm", 1830},
            {"transmission_length_mm", 1218}}},
          {"gauges",
           {{"incident", {{{"distance_mm", 930}, {"columns", {"inc_a", "inc_b"}}}}},
            {"transmission", {{{"distance_mm", 605}, {"columns", {"tr_a", "tr_b"}}}}}}},
          {"specimen",
           {{"type", "compression"},
            {"diameter_mm", 12.7},
            {"length_mm", 12.7},
            {"modulus_GPa", 27.3},
            {"poisson", 0.162}}}};
}

// The simulation's gauges as a lab file: V = eps / g + offset + noise, g = 4 / (n GF V_ex G); each
// gauge of a pair carries +-10 % bending that the pair's mean cancels; trigger at -150 us.
inline std::string make_record(const Simulated& sim, double noise_fraction) {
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

}  // namespace shpb::testing::lab
