// Scene defaults and cross-field validation (field ranges are checked by the JSON reader).
#include "solver/scenes/scene.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace shpb::solver {

SplitBarsDef default_bars() {
  SplitBarsDef b;
  b.wave = preset_wave(kDefaultWavePreset);
  b.face_mu = 0.2;
  return b;
}

const std::vector<CalibratedContact>& calibrated_contacts() {
  static const std::vector<CalibratedContact> table = {
      // The paper's resolution: point 8 of the search at s = 1 (docs/calibration.md).
      {1.0, 5.946e6, 1.4875e6, 1.340, 3.575},
      {3.0, 7.0e6, 2.57e6, 0.95, 5.5},  // the scale-3 search (docs/calibration.md)
  };
  return table;
}

CalibratedContact default_contact(double resolution_scale) {
  const std::vector<CalibratedContact>& t = calibrated_contacts();
  if (resolution_scale <= t.front().resolution_scale) return t.front();
  if (resolution_scale >= t.back().resolution_scale) return t.back();
  std::size_t i = 1;
  while (t[i].resolution_scale < resolution_scale) ++i;
  const CalibratedContact& a = t[i - 1];
  const CalibratedContact& b = t[i];
  if (resolution_scale == b.resolution_scale) return b;
  const double w = std::log(resolution_scale / a.resolution_scale) / std::log(b.resolution_scale / a.resolution_scale);
  auto mix = [w](double x, double y) { return x * std::pow(y / x, w); };
  return {resolution_scale, mix(a.kn, b.kn), mix(a.ks, b.ks), mix(a.nb, b.nb), mix(a.sb, b.sb)};
}

double ContactParams::wave_speed() const { return std::sqrt(rock_modulus / rock_density); }

ContactLaw ContactParams::law() const {
  const double cs = wave_speed();
  return ContactLaw{kn, ks, nb, sb, friction, beta_n_prime / cs, beta_s_prime / cs};
}

const LawStyle& ContactParams::style() const {
  const LawStyle* s = find_law(law_name);
  return s ? *s : default_law();
}

Scene effective(const Scene& scene) {
  Scene s = scene;
  const double k = scene.resolution_scale;
  s.specimen.radius_min *= k;
  s.specimen.radius_max *= k;
  s.contact.kn *= k;
  s.specimen.genesis_kn *= k;
  s.contact.ks *= k;
  s.contact.nb *= k * k;
  s.contact.sb *= k * k;
  s.contact.beta_n_prime /= k;
  s.contact.beta_s_prime /= k;
  s.resolution_scale = 1.0;
  return s;
}

std::vector<InputError> validate(const Scene& scene) {
  const Scene s = effective(scene);
  std::vector<InputError> errors;
  auto num = [](double v) {
    std::ostringstream o;
    o << v;
    return o.str();
  };
  const SpecimenSpec& p = s.specimen;
  // Radii are quoted as written (before resolution_scale), with the scaled value where it matters.
  const SpecimenSpec& written = scene.specimen;
  const std::string scaled = scene.resolution_scale == 1.0 ? std::string()
                                                           : " (x resolution_scale " + num(scene.resolution_scale) +
                                                                 " = " + num(p.radius_max * 1e3) + " mm)";
  if (p.radius_min > p.radius_max)
    errors.push_back({"/specimen/radius_min_mm", "radius_min_mm " + num(written.radius_min * 1e3) +
                                                     " exceeds radius_max_mm " + num(written.radius_max * 1e3)});
  const double small_side = std::min(p.diameter, p.thickness);
  if (p.radius_max > 0.25 * small_side)
    errors.push_back(
        {"/specimen/radius_max_mm", "radius_max_mm " + num(written.radius_max * 1e3) + scaled +
                                        " too large: expected <= a quarter of the smaller specimen side (" +
                                        num(0.25 * small_side * 1e3) + " mm)"});
  // A rough particle count (solid fraction 1) keeps a typo in a radius from asking for 1e9 spheres.
  const double mean_r = 0.5 * (p.radius_min + p.radius_max);
  const double count = 0.25 * std::numbers::pi * p.diameter * p.diameter * p.thickness /
                       (4.0 / 3.0 * std::numbers::pi * mean_r * mean_r * mean_r);
  if (mean_r > 0 && count > 3e6)
    errors.push_back({"/specimen/radius_min_mm",
                      "about " + num(count) + " particles: expected at most 3e6 (radii too small for the specimen)"});
  // Genesis overlap measure 4 sigma_0 r / kn: the overlap, in radii, that the genesis pressure
  // presses into a contact. Beyond 2 the spheres would sink into each other by more than their
  // radii: no packing means anything there (the paper's values give 0.46).
  const double overlap = 4.0 * p.genesis_pressure * mean_r / genesis_kn(s);
  if (overlap > 2.0)
    errors.push_back(
        {"/specimen/genesis_pressure_GPa",
         "genesis pressure " + num(p.genesis_pressure / 1e9) + " GPa with kn " + num(s.contact.kn / 1e6) +
             " MN/m presses the spheres " + num(overlap) +
             " radii into each other (4 sigma_0 r / kn): expected <= 2; lower the genesis pressure with kn"});
  if (s.kind->validate) s.kind->validate(s, errors);
  return errors;
}

namespace {

// Sizes measured on this solver (docs/performance.md, Memory: peak RSS per particle 3.7 kB at 6k particles,
// 1.6 kB at 49k; the genesis of the packing included), rounded up.
constexpr double kBytesPerParticle = 4000.0;
constexpr double kBytesPerBarElement = 96.0;  // 12 doubles per node (bar.hpp)
constexpr double kBytesPerSnapshotParticle = 64.0;
constexpr double kGaugeSampleS = 0.05e-6;  // bar_rig.cpp samples the gauges every ~0.05 us
constexpr double kBytesPerGaugeSample = 5 * 8.0;
constexpr double kBytesPerCurveSample = 7 * 8.0;
// Spheres per specimen volume over the mean drawn sphere volume: genesis shrinks the drawn radii to
// reach its pressure, so the count is that of a solid fraction of about 1 (measured: 55,403 for the
// paper's specimen against 33,600 at a solid fraction of 0.6; 2,052 and 256 at scales 3 and 6).
constexpr double kPackingFactor = 1.0;
// The critical step of a bonded packing over sqrt(m_min / kn): 0.38 measured at resolution scale 6
// (critical 1.69e-7 s, the Gershgorin bound of timestep.hpp over about 10 contacts a sphere).
constexpr double kParticleStepFactor = 0.38;

std::string si(double v) {
  std::ostringstream o;
  o.precision(3);
  o << v;
  return o.str();
}

}  // namespace

CostEstimate estimate_cost(const Scene& scene) {
  const Scene s = effective(scene);
  const SpecimenSpec& p = s.specimen;
  CostEstimate c;
  const double r0 = p.radius_min, r1 = p.radius_max;
  // Mean sphere volume for radii uniform on [r0, r1]: 4/3 pi E[r^3], E[r^3] = (r1^4 - r0^4) / 4 (r1 - r0).
  const double mean_r3 = r1 > r0 ? (r1 * r1 * r1 * r1 - r0 * r0 * r0 * r0) / (4.0 * (r1 - r0)) : r0 * r0 * r0;
  const double volume = 0.25 * std::numbers::pi * p.diameter * p.diameter * p.thickness;
  c.particles = mean_r3 > 0 ? kPackingFactor * volume / (4.0 / 3.0 * std::numbers::pi * mean_r3) : 0.0;
  const double m_min = p.density * 4.0 / 3.0 * std::numbers::pi * r0 * r0 * r0;
  const double particle_dt = s.contact.kn > 0 ? kParticleStepFactor * std::sqrt(m_min / s.contact.kn) : 0.0;
  double dt = particle_dt;
  double records = 0.0;
  if (s.kind->rig == TestRig::bars) {
    const SplitBarsDef& b = s.shpb.bars;
    const double h = b.element_length_m;
    c.bar_elements = h > 0 ? (b.incident.length_m + b.transmission.length_m) / h : 0.0;
    const double cb = std::sqrt(b.incident.modulus_Pa / b.incident.density_kg_m3);
    dt = std::min(dt, h / cb);
    // bar_rig.cpp: until the window (arrival, the wave, a tail) has ended and the last wave has
    // reached its gauge.
    c.simulated_s = b.incident.length_m / cb + duration(b.wave) + b.tail_s +
                    std::max(b.incident_gauge_m, b.transmission_gauge_m) / cb + 10e-6;
    records = c.simulated_s / kGaugeSampleS * kBytesPerGaugeSample;
  } else {
    // platen_rig.cpp: both platens close at platen_speed until max_strain (the longest case).
    const double gap = std::max(p.diameter, p.thickness);
    c.simulated_s = s.loading.max_strain * gap / (2.0 * s.loading.platen_speed);
  }
  c.dt_requested = s.solver.dt > 0;
  c.dt_s = s.solver.dt > 0 ? s.solver.dt : s.solver.dt_safety * dt;
  c.steps = c.dt_s > 0 ? c.simulated_s / c.dt_s : 0.0;
  if (s.kind->rig == TestRig::platens) records = c.steps / s.loading.record_every * kBytesPerCurveSample;
  const double snapshots = s.output.snapshots && s.output.snapshot_every > 0
                               ? c.simulated_s / s.output.snapshot_every * c.particles * kBytesPerSnapshotParticle
                               : 0.0;
  const double parts[] = {c.particles * kBytesPerParticle, c.bar_elements * kBytesPerBarElement, records, snapshots};
  const char* paths[] = {"/specimen", "/bars/element_length_mm", "/solver", "/output/snapshot_every_us"};
  c.memory_bytes = parts[0] + parts[1] + parts[2] + parts[3];
  c.memory_path = paths[std::max_element(std::begin(parts), std::end(parts)) - std::begin(parts)];
  return c;
}

std::vector<std::string> cost_limit_names() { return {"particles", "bar_elements", "steps", "memory_bytes"}; }

bool set_cost_limit(CostLimits& limits, const std::string& name, double value) {
  if (name == "particles") limits.particles = value;
  else if (name == "bar_elements") limits.bar_elements = value;
  else if (name == "steps") limits.steps = value;
  else if (name == "memory_bytes") limits.memory_bytes = value;
  else return false;
  return true;
}

std::vector<InputError> check_cost(const CostEstimate& e, const CostLimits& l) {
  std::vector<InputError> errors;
  const auto check = [&](const char* path, const char* name, double estimate, double limit, const std::string& why) {
    if (!(estimate <= limit))
      errors.push_back({path, std::string("the run would need about ") + si(estimate) + " " + name + why +
                                  ": the limit is " + si(limit) + " (raise it with --limits " + name + "=N)"});
  };
  check("/specimen", "particles", e.particles, l.particles, " (specimen volume / mean sphere volume)");
  check("/bars/element_length_mm", "bar_elements", e.bar_elements, l.bar_elements, " (bar lengths / element length)");
  check(e.dt_requested ? "/solver/dt_s" : "/solver", "steps", e.steps, l.steps,
        " (" + si(e.simulated_s) + " s simulated at a step of " + si(e.dt_s) + " s)");
  check(e.memory_path, "memory_bytes", e.memory_bytes, l.memory_bytes, " (mostly for the values at this path)");
  return errors;
}

}  // namespace shpb::solver
