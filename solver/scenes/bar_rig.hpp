// The split Hopkinson bar rig (docs/model.md): the effective scene's bars (block "bars") and
// wave (block "wave") around the specimen, whose faces touch its extreme particle surfaces along x
// with the contact law's kn and ks. The run steps until the last wave to leave the faces has reached
// its gauge; the particle window may end early by the load-drop rule (bars.stop_drop). Then the
// analysis every SHPB kind shares: the incident gauge split, the waves shifted to the faces, the
// face forces and the dynamic equilibrium. The kinds (kinds/shpb_*.cpp) analyse the specimen.
//
// Units: SI; bar strains tension > 0, loads compression > 0 (analysis.hpp).
#pragma once

#include <string>
#include <vector>

#include "solver/scenes/analysis.hpp"
#include "solver/scenes/scene_run.hpp"

namespace shpb::solver {

struct BarRun {
  double bar_wave_speed = 0.0;  // c of the incident bar (m/s)
  GaugeRecord gauges;
  FaceStrains face_strains;
  FaceForces face_forces;
  Equilibrium equilibrium;
  double particle_window_s = 0.0;        // time the particles were stepped (s)
  bool window_ended_by_failure = false;  // the load-drop rule ended the window, not its tail
  double incident_peak_time_s = 0.0;     // the incident pulse stops rising at face a (simulation clock)
  double window_end_s = 0.0;             // the particles stop being stepped (simulation clock)
  // Where the run began from a shared start (shared_start.hpp): its clock and step count then
  // (-1: it ran from the beginning).
  double shared_start_s = -1.0;
  std::int64_t shared_start_steps = -1;
};

// Whether a run's strength is only a lower bound of the specimen's: its stress peak comes when the
// incident pulse has stopped rising at face a (the specimen had not failed while the load rose, so the
// pulse set the peak) or within 1 us of the end of the particle window (its tail end: a window ended by
// the load-drop rule ended because the specimen failed, and is passed as +inf). `reason` says which, with
// the times; empty when the strength is the specimen's.
struct StrengthBound {
  bool lower_bound = false;
  std::string reason;
};
StrengthBound strength_bound(double stress_peak_time_s, double incident_peak_time_s, double window_end_s);

// Runs the scene on `world` (its bonded world, axis along the bars): the record's common part
// (energy over the particle window, snapshots when asked) and the shared analysis.
// With context.start_folder and start_key set, it begins from the shared start of its key where
// one is stored, and otherwise stores one for the runs after it (shared_start.hpp).
BarRun run_bars(const Scene& scene, World& world, RunRecord& rec, const RunContext& context = {});

// The checks every SHPB kind makes (SceneKind::validate): gauges inside their bars, elements fine
// enough, and validate_bar_geometry.
void validate_bar_scene(const Scene& scene, std::vector<InputError>& errors);
// A specimen no wider than the bars (a cylinder's diameter, a disk's thickness), and bars long
// enough that their end reflections reach the gauges after the pulse's peak (errors name the
// arrival time); later, inside the pulse, the run reports end_reflection_warning.
void validate_bar_geometry(const Scene& scene, std::vector<InputError>& errors);
// The incident gauge of a pulse that overlaps its reflection: the incident part is the applied
// wave carried delay_s to the gauge (strain -stress / E), the reflected part the gauge minus it.
IncidentGaugeParts subtract_known_incident(const Signal& gauge, const Wave& wave, double delay_s, double modulus_Pa);
// Time (s) of the largest |stress| of a wave.
double wave_peak_time(const Wave& wave);

// The specimen's numbers by the kind's analysis, reported by add_bar_results.
struct DynamicResult {
  const Signal* stress = nullptr;           // sigma_t(t) or sigma(t): /specimen/stress
  double strength = 0.0;                    // (Pa) its peak: the DIF numerator
  double strain_rate[3] = {0.0, 0.0, 0.0};  // the three methods (1/s)
  double loading_rate = 0.0;                // (Pa/s)
};
// The fields and datasets every SHPB kind reports: dynamic_strength_MPa, strain_rate_{1,2,3}_per_s,
// loading_rate_GPa_per_s, equilibrium_error, equilibrium_ok, particle_window_us,
// particle_window_end, incident_peak_time_us, strength_peak_time_us, dif_is_lower_bound (with
// dif_bound_reason when true, strength_bound); /gauges/*, /waves/{incident,reflected,transmitted}, /faces/{a,b}, /specimen.
void add_bar_results(RunRecord& rec, const BarRun& run, const DynamicResult& result);

}  // namespace shpb::solver
