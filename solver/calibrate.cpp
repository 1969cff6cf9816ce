// The static calibration tests and calibrate_to_target (calibrate.hpp; the search itself: calibrate_search.cpp).
#include "solver/calibrate.hpp"

#include "solver/calibrate_start.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "solver/scenes/kind_names.hpp"

namespace shpb::solver {

using nlohmann::json;

namespace {

bool given(double v) { return !std::isnan(v); }

}  // namespace

const char* strain_name(StrainMeasure s) { return s == StrainMeasure::gauge ? "gauge" : "platen"; }

std::string modulus_key(std::size_t k, Moduli m, StrainMeasure s) {
  std::string key = k == kE ? "E" : "nu";
  if (m == Moduli::elastic) key += "_elastic";
  if (m == Moduli::secant50) key += "_secant50";
  if (s == StrainMeasure::gauge) key += "_gauge";
  return k == kE ? key + "_GPa" : key;
}

const char* moduli_name(Moduli m) {
  switch (m) {
    case Moduli::tangent50:
      return "tangent50";
    case Moduli::elastic:
      return "elastic";
    case Moduli::secant50:
      return "secant50";
  }
  return "";
}

StaticTests static_test_scenes(const json& scene) {
  // Both static tests of the same packing; their loading blocks stay the defaults unless given.
  StaticTests t{scene, scene};
  for (json* s : {&t.ucs, &t.brazilian}) {
    s->erase("wave");
    s->erase("bars");
  }
  t.ucs["type"] = kind_names::kStaticUcs;
  t.brazilian["type"] = kind_names::kStaticBrazilian;
  return t;
}

StaticTests run_static_tests(const json& scene, const RunOptions& ucs_options, const RunOptions& brazilian_options) {
  const StaticTests scenes = static_test_scenes(scene);
  return {run_scene(scenes.ucs, ucs_options), run_scene(scenes.brazilian, brazilian_options)};
}

Properties static_properties(const StaticTests& t, Moduli moduli, StrainMeasure strain) {
  const std::string e_key = modulus_key(kE, moduli, strain), nu_key = modulus_key(kNu, moduli, strain);
  if (!t.ucs.contains(e_key) || t.ucs.at(e_key).is_null() || !t.ucs.contains(nu_key) || t.ucs.at(nu_key).is_null())
    throw std::runtime_error(std::string("the ") + moduli_name(moduli) + " " + strain_name(strain) +
                             " moduli were not measured: " + t.ucs.value("elastic_note", std::string("no window")));
  return {t.ucs.at(e_key).get<double>(), t.ucs.at(nu_key).get<double>(), t.ucs.at("peak_stress_MPa").get<double>(),
          t.brazilian.at("peak_stress_MPa").get<double>()};
}

json with_contact(const json& scene, const ContactPoint& p) {
  json s = scene;
  json& c = s["contact"];
  c["kn_MN_per_m"] = p.kn_MN_per_m;
  c["ks_MN_per_m"] = p.ks_MN_per_m;
  c["nb_N"] = p.nb_N;
  c["sb_N"] = p.sb_N;
  if (p.genesis_pressure_GPa > 0.0) s["specimen"]["genesis_pressure_GPa"] = p.genesis_pressure_GPa;
  if (p.genesis_kn_MN_per_m > 0.0) s["specimen"]["genesis_kn_MN_per_m"] = p.genesis_kn_MN_per_m;
  return s;
}

ContactPoint contact_point(const json& scene) {
  const json r = resolve_scene(scene);
  const json& c = r.at("contact");
  return {c.at("kn_MN_per_m").get<double>(),
          c.at("ks_MN_per_m").get<double>(),
          c.at("nb_N").get<double>(),
          c.at("sb_N").get<double>(),
          r.at("specimen").at("genesis_pressure_GPa").get<double>(),
          r.at("specimen").value("genesis_kn_MN_per_m", c.at("kn_MN_per_m").get<double>())};
}

Properties default_tolerances() { return {0.02, 0.01, 0.03, 0.03}; }

json with_block(const json& scene, const json& block) {
  json s = scene;
  for (const char* part : {"specimen", "contact"})
    if (block.contains(part))
      for (const auto& [key, value] : block.at(part).items()) s[part][key] = value;
  return s;
}

TableGeometry scene_geometry(const json& scene) {
  const json resolved = resolve_scene(scene);
  const json& sp = resolved.at("specimen");
  const double scale = sp.at("resolution_scale").get<double>();
  const double r_mean =
      0.5 * (sp.at("radius_min_mm").get<double>() + sp.at("radius_max_mm").get<double>()) * 1e-3 * scale;
  return table_geometry(sp.at("diameter_mm").get<double>() * 1e-3, sp.at("thickness_mm").get<double>() * 1e-3, r_mean,
                        scale);
}

CalibrationResult calibrate_to_target(const json& scene_in, const CalibrationOptions& o) {
  if (o.max_iterations < 1)
    throw std::invalid_argument("calibrate_to_target: max_iterations " + std::to_string(o.max_iterations) +
                                ": expected >= 1");
  const ScalingTable& table = scaling_table();
  json scene = scene_in;
  // The rock's own E and nu for what the scene's analysis reads of them (the rate law's wave speed,
  // the Brazilian strain rate), unless the scene gives them.
  if (!scene.contains("contact") || !scene["contact"].is_object()) scene["contact"] = json::object();
  if (given(o.targets[kE]) && !scene["contact"].contains("rock_modulus_GPa"))
    scene["contact"]["rock_modulus_GPa"] = o.targets[kE];
  if (given(o.targets[kNu]) && !scene["contact"].contains("rock_poisson"))
    scene["contact"]["rock_poisson"] = o.targets[kNu];
  const json resolved = resolve_scene(scene);
  const TableGeometry g = scene_geometry(resolved);
  const std::string reach = table_reach(table, o.targets, o.moduli, o.strain, g);
  if (!reach.empty()) throw CalibrationUnreachable(reach);
  CalibrationSpec spec;
  spec.targets = o.targets;
  spec.tolerances = o.tolerances;
  spec.max_iterations = o.max_iterations;
  spec.search = o.search;
  spec.after_stall = o.after_stall;
  spec.slopes = [&](const ContactPoint& p) { return table_slopes(table, o.moduli, o.strain, p); };
  const ContactPoint start = table_start(table, o.targets, o.moduli, o.strain, g, contact_point(scene), spec.bounds);
  std::vector<std::vector<StaticTests>> measured;  // per point, per packing seed
  const auto run = o.run_tests ? o.run_tests : std::function<StaticTests(const json&)>([](const json& s) {
    return run_static_tests(s, RunOptions{}, RunOptions{});
  });
  const MeasureFn measure = [&](const ContactPoint& p) {
    const json point_scene = with_contact(scene, p);
    measured.emplace_back();
    if (o.seeds.empty()) {
      measured.back().push_back(run(point_scene));
      return static_properties(measured.back().back(), o.moduli, o.strain);
    }
    // The mean over the packings: each seed's packing is its own cascade of bond breaks, and the
    // mean is what a study over those seeds reports.
    Properties mean{0.0, 0.0, 0.0, 0.0};
    for (std::uint64_t seed : o.seeds) {
      json s = point_scene;
      s["specimen"]["seed"] = seed;
      measured.back().push_back(run(s));
      const Properties v = static_properties(measured.back().back(), o.moduli, o.strain);
      for (std::size_t k = 0; k < 4; ++k) mean[k] += v[k] / static_cast<double>(o.seeds.size());
    }
    return mean;
  };
  CalibrationResult r = calibrate_search(start, spec, measure, o.on_step);
  const ContactPoint& best = r.steps[r.best].point;
  const json final_scene = with_contact(scene, best);
  json specimen = final_scene.value("specimen", json::object());
  specimen["genesis_pressure_GPa"] = best.genesis_pressure_GPa;
  specimen["genesis_kn_MN_per_m"] = best.genesis_kn_MN_per_m;
  specimen["resolution_scale"] = g.scale;
  // Met by the means over several packings: the block is for a study over those seeds, so it names
  // none (the scene's own seed would pick one packing the means never stood for).
  if (!o.seeds.empty()) specimen.erase("seed");
  json contact = final_scene.at("contact");
  contact["friction"] = resolved.at("contact").at("friction");
  r.block = {{"specimen", specimen}, {"contact", contact}};
  // The best point's values in every measure (the mean over the seeds where there are several).
  const std::vector<StaticTests>& bt = measured[r.best];
  auto mean_of = [&](bool ucs, const std::string& key) -> json {
    double sum = 0.0;
    for (const StaticTests& t : bt) {
      const json& res = ucs ? t.ucs : t.brazilian;
      if (!res.contains(key) || !res.at(key).is_number()) return json();
      sum += res.at(key).get<double>();
    }
    return sum / static_cast<double>(bt.size());
  };
  json all;
  for (Moduli m : {Moduli::tangent50, Moduli::elastic, Moduli::secant50})
    for (StrainMeasure st : {StrainMeasure::gauge, StrainMeasure::platen})
      for (std::size_t k : {kE, kNu}) {
        const std::string key = modulus_key(k, m, st);
        all[key] = mean_of(true, key);
      }
  all["UCS_MPa"] = mean_of(true, "peak_stress_MPa");
  all["TS_MPa"] = mean_of(false, "peak_stress_MPa");
  all["platen_to_gauge_strain"] = mean_of(true, "platen_to_gauge_strain");
  all["particles"] = bt.front().ucs.value("particles", json());
  if (!o.seeds.empty()) all["seeds"] = o.seeds;
  r.best_tests = all;
  return r;
}

}  // namespace shpb::solver
