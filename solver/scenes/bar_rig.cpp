// The split Hopkinson bar rig and the results every SHPB kind shares (bar_rig.hpp).
#include "solver/scenes/bar_rig.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <sstream>

#include "solver/bars/shpb_coupling.hpp"
#include "solver/scenes/shared_start.hpp"
#include "solver/dem/timestep.hpp"
#include "solver/io/result_keys.hpp"
#include "solver/io/run_layout.hpp"

namespace shpb::solver {

namespace {

using StageClock = std::chrono::steady_clock;

// The SHPB step: the world's particles and the split bars as one explicit step. The bars are a stage
// with inputs and outputs (bars/shpb_coupling.hpp); this is where its output enters the world: the
// particle window (World::particles_awake), the work of the incident stress and the faces' slip in
// the ledger, and the bars' energies in the ledger's kinetic and elastic terms.
class ShpbStep {
 public:
  ShpbStep(World& world, SplitBars& bars) : world_(world), bars_(bars) {}

  // World::start with the bars' forces at t and their energies in the ledger's initial energy.
  void start() {
    world_.start();
    world_.particles_awake = bar_forces().particles_awake;  // the ledger starts after: nothing booked
    world_.energy.kinetic += bars_.kinetic_energy();
    world_.energy.elastic += bars_.elastic_energy(world_.particles);
    world_.energy.initial = world_.energy.kinetic + world_.energy.elastic;
  }

  // The bars' drift, the world's first half, the bar stage (bar elements, the incident stress, face
  // contacts) after the particles' own forces, the world's second half, the bars' last kick.
  void step() {
    const double dt = world_.params.dt;
    auto t0 = StageClock::now();
    bars_.kick_drift(dt);
    world_.profile.integrate += since(t0);
    world_.begin_step();
    world_.particle_forces();
    t0 = StageClock::now();
    const BarStageOutput out = bar_forces();
    world_.energy.coupled_input += out.input_work;
    world_.particles_awake = out.particles_awake;
    if (world_.particles_awake) {
      world_.energy.friction += out.face_friction[0];
      world_.energy.friction += out.face_friction[1];
    }
    world_.profile.coupled += since(t0);
    world_.end_step();
    t0 = StageClock::now();
    bars_.kick(dt);
    world_.profile.integrate += since(t0);
  }

  // World::refresh_energy with the bars' energies.
  void refresh_energy() {
    world_.refresh_energy();
    world_.energy.kinetic += bars_.kinetic_energy();
    world_.energy.elastic += bars_.elastic_energy(world_.particles);
  }

 private:
  static double since(StageClock::time_point t0) {
    return std::chrono::duration<double>(StageClock::now() - t0).count();
  }
  BarStageOutput bar_forces() {
    const World& w = world_;
    return bars_.compute_forces(BarStageInput{w.time, w.params.dt, w.params.rotation, w.broken_tension + w.broken_shear,
                                              w.neighbour_builds, w.params.skin},
                                world_.particles);
  }
  World& world_;
  SplitBars& bars_;
};

std::string num(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

std::vector<double> times(const Signal& s) {
  std::vector<double> t(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) t[i] = s.time(i);
  return t;
}

void add_signal(RunRecord& rec, const std::string& group, const Signal& s, const std::string& name,
                const std::string& units) {
  add_dataset(rec, group + "/" + run_layout::kTime, times(s), "s");
  add_dataset(rec, group + "/" + name, s.values, units);
}

}  // namespace

IncidentGaugeParts subtract_known_incident(const Signal& gauge, const Wave& wave, double delay_s, double modulus_Pa) {
  IncidentGaugeParts parts{gauge, gauge};
  for (std::size_t i = 0; i < gauge.size(); ++i) {
    parts.incident.values[i] = -stress_at(wave, gauge.time(i) - delay_s) / modulus_Pa;  // compression -> eps < 0
    parts.reflected.values[i] = gauge.values[i] - parts.incident.values[i];
  }
  return parts;
}

double wave_peak_time(const Wave& wave) {
  const double T = duration(wave);
  double best = 0.0, when = 0.0;
  for (int i = 0; i <= 4000; ++i) {
    const double t = T * i / 4000.0;
    if (std::abs(stress_at(wave, t)) > best) {
      best = std::abs(stress_at(wave, t));
      when = t;
    }
  }
  return when;
}

void validate_bar_geometry(const Scene& s, std::vector<InputError>& errors) {
  const SplitBarsDef& b = s.shpb.bars;
  const double c = std::sqrt(b.incident.modulus_Pa / b.incident.density_kg_m3);
  // The specimen must sit on the bar faces: a cylinder's diameter, a disk's loaded line (its thickness).
  const bool along_x = s.kind->axis_along_x;
  const double width = along_x ? s.specimen.diameter : s.specimen.thickness;
  if (width > b.incident.diameter_m * (1.0 + 1e-12))
    errors.push_back({along_x ? "/specimen/diameter_mm" : "/specimen/thickness_mm",
                      std::string("specimen ") + (along_x ? "diameter " : "thickness ") + num(width * 1e3) +
                          " mm is wider than the bars (/bars/diameter_mm " + num(b.incident.diameter_m * 1e3) +
                          " mm): expected at most the bar diameter"});
  // End reflections: the loaded end of the incident bar returns the reflected wave to the gauge
  // 2 (L - L_g) / c after the reflected front passed it; the free end of the transmission bar returns
  // the transmitted wave 2 (L_t - L_tg) / c after its front. Arriving before the pulse's peak, they
  // fall inside the loading phase every analysis uses: refused.
  const double peak = wave_peak_time(b.wave);
  const double back_i = 2.0 * (b.incident.length_m - b.incident_gauge_m) / c;
  const double back_t = 2.0 * (b.transmission.length_m - b.transmission_gauge_m) / c;
  if (b.incident_gauge_m < b.incident.length_m && back_i < peak)
    errors.push_back({"/bars/incident_length_mm",
                      "the reflection from the incident bar's loaded end reaches the incident gauge " +
                          num(back_i * 1e6) + " us after the reflected front, before the pulse's peak (" +
                          num(peak * 1e6) + " us): expected a bar longer than " +
                          num((b.incident_gauge_m + c * peak / 2.0) * 1e3) + " mm"});
  if (b.transmission_gauge_m < b.transmission.length_m && back_t < peak)
    errors.push_back({"/bars/transmission_length_mm",
                      "the reflection from the transmission bar's free end reaches the transmission gauge " +
                          num(back_t * 1e6) + " us after the transmitted front, before the pulse's peak (" +
                          num(peak * 1e6) + " us): expected a bar longer than " +
                          num((b.transmission_gauge_m + c * peak / 2.0) * 1e3) + " mm"});
}

BarRun run_bars(const Scene& s, World& world, RunRecord& rec, const RunContext& context) {
  const auto t0 = RunClock::now();
  rec.scene = s;
  BarRun run;
  const Particles& p = world.particles;
  double lo = 1e300, hi = -1e300;
  for (std::size_t i = 0; i < p.size(); ++i) {
    lo = std::min(lo, p.x[i].x() - p.wall_radius[i]);
    hi = std::max(hi, p.x[i].x() + p.wall_radius[i]);
  }
  SplitBarsDef def = s.shpb.bars;
  // A record-driven run is compared with its record over the whole pulse: the particle window must
  // not end before that comparison window does, so the load-drop rule is off.
  if (s.shpb.wave_name.rfind("record:", 0) == 0) def.stop_drop = 0.0;
  def.face_kn = s.contact.kn;
  def.face_ks = s.contact.ks;
  SplitBars bars(def, lo, hi);
  ShpbStep shpb(world, bars);
  shpb.start();
  rec.dt = choose_time_step(world, s.solver.dt_safety, s.solver.dt, CoupledLimit{bars.critical_dt(), "bar_cfl"});
  world.params.dt = rec.dt.chosen_s;
  // Gauges sampled every ~0.05 us: far finer than any feature of the waves.
  bars.set_sampling(std::max(1, static_cast<int>(std::lround(0.05e-6 / world.params.dt))));
  const SplitBars& b = bars;
  const double c = std::sqrt(def.incident.modulus_Pa / def.incident.density_kg_m3);
  run.bar_wave_speed = c;
  // The bars run on until the last wave to leave the faces has reached its gauge; the window may
  // end early (the load-drop rule), which brings the end forward.
  const double gauge_travel = std::max(def.incident_gauge_m, def.transmission_gauge_m) / c + 10e-6;
  double next_snapshot = b.arrival_time();
  // The shared start (shared_start.hpp): a run with snapshots or without the fast path's count of
  // bonds at a static strength takes no part.
  std::optional<SharedStart> recorder;
  if (!context.start_folder.empty() && !context.start_key.empty() && !s.output.snapshots &&
      world.counts_past_static()) {
    bool restored = SharedStart::restore(context.start_folder, context.start_key, world, bars);
    if (!restored && !context.start_key_moving.empty() &&
        SharedStart::restore(context.start_folder, context.start_key_moving, world, bars)) {
      world.params.law_style->init_bond_states(world);  // the state that stood still since each bond was made
      restored = true;
    }
    if (restored) {
      run.shared_start_s = world.time;
      run.shared_start_steps = world.steps;
    } else {
      recorder.emplace(context.start_folder, context.start_key);
    }
  }
  bool was_awake = world.particles_awake;
  bool energy_taken = false;
  while (world.time < b.window_end() + gauge_travel) {
    if (recorder) recorder->before_step(world, bars);
    shpb.step();
    if (recorder) recorder->after_step(world);
    if (was_awake && !world.particles_awake && !energy_taken) {
      shpb.refresh_energy();  // the ledger closes over the particle window
      rec.energy_error = world.energy.relative_error();
      energy_taken = true;
    }
    was_awake = world.particles_awake;
    if (s.output.snapshots && world.particles_awake && world.time >= next_snapshot) {
      take_snapshot(rec, world);
      next_snapshot += s.output.snapshot_every;
    }
  }
  if (!energy_taken) {
    shpb.refresh_energy();
    rec.energy_error = world.energy.relative_error();
  }

  run.particle_window_s = b.window_end() - (b.arrival_time() - def.wake_lead_s);
  run.window_ended_by_failure = b.failed_early();
  run.window_end_s = b.window_end();
  run.incident_peak_time_s = b.arrival_time() + wave_peak_time(def.wave);

  // Analysis (docs/model.md): split the incident gauge, shift to the faces, forces, equilibrium.
  run.gauges = b.gauges();
  const double gdt = run.gauges.dt_s;
  const double g0 = run.gauges.t0_s;
  const Signal inc{g0, gdt, run.gauges.incident}, tr{g0, gdt, run.gauges.transmission};
  // The incident pulse has passed the gauge by L/c - L_g/c + T, the reflected front arrives at
  // L/c + L_g/c; for T < 2 L_g / c the midpoint L/c + T/2 separates them. A longer pulse overlaps its
  // reflection at the gauge: the model knows the incident wave it applied, so the reflected wave is
  // the gauge minus that wave carried to the gauge (exact for the 1D bar up to its FE dispersion).
  const double T = duration(def.wave);
  const IncidentGaugeParts parts =
      T < max_separable_duration(def.incident_gauge_m, c)
          ? split_incident_gauge(inc, b.arrival_time() + 0.5 * T)
          : subtract_known_incident(inc, def.wave, (def.incident.length_m - def.incident_gauge_m) / c,
                                    def.incident.modulus_Pa);
  const GaugeLayout layout{def.incident_gauge_m, def.transmission_gauge_m, c, c};
  run.face_strains = shift_to_faces(parts.incident, parts.reflected, tr, layout);
  const BarSection section{def.incident.modulus_Pa, b.incident().first_end_area()};
  run.face_forces = face_forces(run.face_strains, section, section);
  run.equilibrium =
      dynamic_equilibrium(run.face_forces.force_a_N, run.face_forces.force_b_N, s.shpb.equilibrium_tolerance);
  finish_record(rec, world, t0);
  return run;
}

void validate_bar_scene(const Scene& s, std::vector<InputError>& errors) {
  const SplitBarsDef& b = s.shpb.bars;
  if (b.incident_gauge_m >= b.incident.length_m)
    errors.push_back({"/bars/incident_gauge_mm", "gauge at " + num(b.incident_gauge_m * 1e3) +
                                                     " mm lies outside the incident bar (length " +
                                                     num(b.incident.length_m * 1e3) + " mm)"});
  if (b.transmission_gauge_m >= b.transmission.length_m)
    errors.push_back({"/bars/transmission_gauge_mm", "gauge at " + num(b.transmission_gauge_m * 1e3) +
                                                         " mm lies outside the transmission bar (length " +
                                                         num(b.transmission.length_m * 1e3) + " mm)"});
  // A pulse longer than 2 L_g / c overlaps its reflection at the gauge; the run separates them with
  // the applied wave (run_bars), so it is not refused.
  validate_bar_geometry(s, errors);
  if (b.element_length_m > 0.1 * b.incident_gauge_m)
    errors.push_back({"/bars/element_length_mm", "element length " + num(b.element_length_m * 1e3) +
                                                     " mm: expected <= a tenth of the gauge distance"});
}

StrengthBound strength_bound(double stress_peak_time_s, double incident_peak_time_s, double window_end_s) {
  StrengthBound b;
  const auto us = [](double t) { return num(std::round(t * 1e7) / 10.0); };
  if (stress_peak_time_s >= window_end_s - 1e-6) {
    b.lower_bound = true;
    b.reason = "the stress peaks at " + us(stress_peak_time_s) + " us, at the end of the particle window (" +
               us(window_end_s) + " us): the specimen had not failed when the particles stopped";
  } else if (stress_peak_time_s >= incident_peak_time_s) {
    b.lower_bound = true;
    b.reason = "the stress peaks at " + us(stress_peak_time_s) +
               " us, after the incident pulse stopped rising at face a (" + us(incident_peak_time_s) +
               " us): the specimen had not failed while the load rose, so the pulse set the peak";
  }
  return b;
}

void add_bar_results(RunRecord& rec, const BarRun& run, const DynamicResult& d) {
  rec.strength = d.strength;
  add_field(rec, result_keys::kDynamicStrength, d.strength / 1e6);
  add_field(rec, result_keys::kStrainRate1, d.strain_rate[0]);
  add_field(rec, result_keys::kStrainRate2, d.strain_rate[1]);
  add_field(rec, result_keys::kStrainRate3, d.strain_rate[2]);
  add_field(rec, result_keys::kLoadingRate, d.loading_rate / 1e9);
  add_field(rec, result_keys::kEquilibriumError, run.equilibrium.measure);
  add_field(rec, result_keys::kEquilibriumOk, run.equilibrium.pass);
  add_field(rec, "particle_window_us", run.particle_window_s * 1e6);
  add_field(rec, "particle_window_end", std::string(run.window_ended_by_failure ? "load_drop" : "tail"));
  if (run.shared_start_steps >= 0) {
    add_field(rec, "shared_start_us", run.shared_start_s * 1e6);
    add_field(rec, "shared_start_steps", run.shared_start_steps);
  }
  const double stress_peak = peak_time(*d.stress);
  add_field(rec, "incident_peak_time_us", run.incident_peak_time_s * 1e6);
  add_field(rec, "strength_peak_time_us", stress_peak * 1e6);
  // A window ended by the load-drop rule ended because the specimen failed: only a tail end can cut a peak.
  const double cut = run.window_ended_by_failure ? INFINITY : run.window_end_s;
  const StrengthBound bound = strength_bound(stress_peak, run.incident_peak_time_s, cut);
  add_field(rec, result_keys::kDifIsLowerBound, bound.lower_bound);
  if (bound.lower_bound) add_field(rec, result_keys::kDifBoundReason, bound.reason);
  // End reflections inside the pulse (after its peak, else the scene was refused): named, not hidden.
  const SplitBarsDef& b = rec.scene.shpb.bars;
  const double c = std::sqrt(b.incident.modulus_Pa / b.incident.density_kg_m3), T = duration(b.wave);
  const double back_t = 2.0 * (b.transmission.length_m - b.transmission_gauge_m) / c;
  const double back_i = 2.0 * (b.incident.length_m - b.incident_gauge_m) / c;
  std::string warning;
  if (back_i < T)
    warning += "the incident bar's end reflection reaches its gauge " + num(back_i * 1e6) +
               " us after the reflected front, inside the " + num(T * 1e6) + " us pulse; ";
  if (back_t < T)
    warning += "the transmission bar's end reflection reaches its gauge " + num(back_t * 1e6) +
               " us after the transmitted front, inside the " + num(T * 1e6) + " us pulse; ";
  if (!warning.empty()) add_field(rec, "end_reflection_warning", warning.substr(0, warning.size() - 2));

  const GaugeRecord& g = run.gauges;
  std::vector<double> gt(g.incident.size());
  for (std::size_t i = 0; i < gt.size(); ++i) gt[i] = g.t0_s + static_cast<double>(i) * g.dt_s;
  namespace L = run_layout;
  add_dataset(rec, L::kGaugesTime, gt, "s");
  add_dataset(rec, L::kGaugesIncidentStrain, g.incident, "1 (tension > 0)");
  add_dataset(rec, L::kGaugesTransmissionStrain, g.transmission, "1 (tension > 0)");
  add_dataset(rec, L::kGaugesFaceAForce, g.face_a_N, "N (compression > 0, read at the face)");
  add_dataset(rec, L::kGaugesFaceBForce, g.face_b_N, "N (compression > 0, read at the face)");
  add_signal(rec, L::kWavesIncident, run.face_strains.incident, L::kStrain, "1 (tension > 0)");
  add_signal(rec, L::kWavesReflected, run.face_strains.reflected, L::kStrain, "1 (tension > 0)");
  add_signal(rec, L::kWavesTransmitted, run.face_strains.transmitted, L::kStrain, "1 (tension > 0)");
  add_signal(rec, L::kFaceA, run.face_forces.force_a_N, L::kForce, "N (compression > 0)");
  add_signal(rec, L::kFaceB, run.face_forces.force_b_N, L::kForce, "N (compression > 0)");
  add_signal(rec, L::kSpecimen, *d.stress, L::kStress, "Pa");
}

}  // namespace shpb::solver
