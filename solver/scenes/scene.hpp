// A scene is data (docs/design.md): plain structs with defaults, validated by validate(), mapped
// from and to JSON only in scene_json.cpp. Its kind (`"type"`) is an entry of the scene-kind table
// (scene_kind.hpp; the four of the paper are static_ucs, static_brazilian, shpb_brazilian and
// shpb_compression, each a file in scenes/kinds/); the blocks below are those of the two rigs and
// of every scene.
// Units: SI in these structs; the JSON keys carry the paper's units in their names.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "solver/laws/contact_law.hpp"
#include "solver/errors.hpp"
#include "solver/laws/law_table.hpp"
#include "solver/bars/shpb_coupling.hpp"
#include "solver/dem/specimen.hpp"
#include "solver/scenes/scene_kind.hpp"

namespace shpb::solver {

// kn, ks, nb and sb have no defaults of their own: the reader (io/scene_json.cpp) starts them from
// the calibration table below (default_contact at the scene's resolution scale; docs/calibration.md), the
// law from default_law(). The paper's Table 2 (kn 10.4 MN/m, ks 3.82 MN/m, nb 0.9 N, sb 4.1 N) gives E 36 GPa
// and UCS 81 MPa with this genesis, so the table's kn and ks are scaled together by 0.673 (E) and nb,
// sb raised (TS, UCS); mu and the genesis are the paper's.
struct ContactParams {              // Table 2 and Eqs. 12-14
  std::string law_name;             // a name of law_table(); its own keys' values below
  std::vector<double> law_options;  // values of the law's keys (LawStyle::keys), SI
  double kn = 0.0;                  // (N/m)
  double ks = 0.0;                  // (N/m)
  double nb = 0.0;                  // (N)
  double sb = 0.0;                  // (N)
  double friction = 0.5;
  double beta_n_prime = 0.0;  // dimensionless beta'_n (JSON beta_n); law(): beta_n_s_per_m = beta'_n / c_s
  double beta_s_prime = 0.0;
  double rock_modulus = 27.3e9;  // E_s (Pa): c_s = sqrt(E_s / rho_s), strain rates of Eq. 7, 11
  double rock_density = 2700.0;  // rho_s (kg/m^3)
  double rock_poisson = 0.162;   // nu of Eq. 11 (Table 7's method 3 / method 2 = 1 + 3 nu = 1.486)

  double wave_speed() const;      // c_s (m/s)
  ContactLaw law() const;         // the common parameters, beta = beta' / c_s
  const LawStyle& style() const;  // the named law (validated by the reader)
};

// The contact defaults by resolution scale (docs/calibration.md). One set of
// micro-parameters does not give one rock at every particle size: at the paper's radii the packing
// has coordination 10.7 against 10.0 at resolution scale 3 (fewer particles at the free surface),
// so E is 18 % higher. Each entry was searched at its scale (`shpb calibrate --target`, Table 4's
// E, nu, UCS, TS); values in the units of resolution scale 1 (effective() scales them). Between two
// entries every parameter is interpolated geometrically in log s; outside, the nearest entry holds.
struct CalibratedContact {
  double resolution_scale;
  double kn, ks, nb, sb;  // (N/m, N/m, N, N) at resolution scale 1
};
const std::vector<CalibratedContact>& calibrated_contacts();
CalibratedContact default_contact(double resolution_scale);

struct StaticLoading {
  // Speed of each platen towards the specimen (m/s). Halving 0.0125 m/s changes the strength by
  // 1.3 % (Brazilian) and halving 0.025 m/s by 1.3 % (UCS); see docs/calibration.md.
  double platen_speed = 0.0125;
  double damping = 0.7;      // local damping of the quasi-static test
  double stop_drop = 0.6;    // LoadDrop fraction: stop once broken and below this fraction of the peak
  double max_strain = 0.05;  // ... or at this platen strain, whichever comes first
  int record_every = 20;     // steps between curve samples
};

// The incident wave of a scene that names none (a preset of bars/wave.hpp).
inline constexpr const char* kDefaultWavePreset = "wave2";

// Table 3 bars, Table 5 gauges, the preset kDefaultWavePreset, face friction 0.2 (a greased bar end).
SplitBarsDef default_bars();

struct ShpbSetup {
  SplitBarsDef bars = default_bars();
  std::string wave_name = kDefaultWavePreset;  // preset name, "half_sine", "trapezoid" or "csv"
  // A measured wave ("csv"): its rows as written (time_us, stress_MPa), from "samples" or read from
  // "file" (then its name, kept as a label; the samples are what the run and its hash see).
  std::vector<std::array<double, 2>> wave_samples;
  std::string wave_file;
  std::string wave_record_content;  // a record-driven wave: the content hash of the record's files
  double damping = 0.0;             // local damping of the dynamic run
  double equilibrium_tolerance = 0.15;
};

// The default step, safety x critical, by rig. Static tests are converged at 0.8. SHPB runs at the
// paper's resolution are not: at 0.8 the wave 1 and wave 2 rows at beta' 31.8e4 (filtered law,
// seven seeds) read 2.5 % low and 3.2 % high against dt_safety 0.1, at 0.4 within 1 % (docs/results.md,
// "The time step at the paper's resolution"), so the bars rig defaults to 0.4.
inline constexpr double kStaticDtSafety = 0.8;
inline constexpr double kDynamicDtSafety = 0.4;
inline double default_dt_safety(const SceneKind& kind) {
  return kind.rig == TestRig::bars ? kDynamicDtSafety : kStaticDtSafety;
}

struct SolverParams {
  double dt_safety = 0.0;      // dt = safety * critical step (the reader starts from default_dt_safety)
  double dt = 0.0;             // requested step (s); 0 = automatic; refused above critical
  double skin_ratio = 0.2;     // Verlet skin / r_max
  double domain_radius = 0.1;  // particles farther from the specimen centre are frozen, counted lost (m)
};

struct OutputParams {
  bool snapshots = false;         // particle snapshots (+ XDMF) in run.h5
  double snapshot_every = 20e-6;  // (s)
};

struct Scene {
  const SceneKind* kind = &default_scene_kind();  // never null
  std::vector<double> kind_options;               // values of the kind's own keys (SceneKind::keys), SI
  SpecimenSpec specimen;
  // Coarsening factor s of the particle model: radii x s with kn, ks x s, nb, sb x s^2 and
  // beta' x 1/s, which keeps the macroscopic response of the model (E ~ kn/r, strength ~ nb/r^2,
  // and the rate term beta V_nr with V_nr ~ strain rate x 2r) at the s = 1 values; see docs/model.md.
  double resolution_scale = 1.0;
  ContactParams contact;
  StaticLoading loading;
  ShpbSetup shpb;
  SolverParams solver;
  OutputParams output;
};

// The scene the solver runs: resolution_scale applied to radii and micro-parameters (then 1).
Scene effective(const Scene& scene);

// The stiffness genesis compacts with (docs/model.md): the contact law's kn, so that a packing is
// made with the springs it is run with. The one place the packing (scene_run.hpp scene_genesis) and
// its cache key (run_scene.cpp) take it from. specimen.genesis_kn_MN_per_m, where given, keeps one
// packing while kn changes (the calibration's points: the same spheres, overlaps and bonds, with
// contact forces in proportion to kn, as a genesis at a pressure in proportion to kn would make).
inline double genesis_kn(const Scene& effective_scene) {
  return effective_scene.specimen.genesis_kn > 0.0 ? effective_scene.specimen.genesis_kn : effective_scene.contact.kn;
}

// Every problem of the scene's values (field paths as JSON pointers).
std::vector<InputError> validate(const Scene& scene);

// What a run will cost, estimated from the scene alone before any work (docs/scenes.md, input
// limits): particles from the specimen volume and the radii, bar elements from the bar lengths, steps
// from the simulated time and the step (requested, else an estimate of safety x critical), memory
// from per-item sizes measured on this solver. Estimates, not bounds: within a factor of about 2.
struct CostEstimate {
  double particles = 0.0;
  double bar_elements = 0.0;
  double steps = 0.0;
  double memory_bytes = 0.0;
  double simulated_s = 0.0;               // the time the run simulates (at most)
  double dt_s = 0.0;                      // the step the estimate assumes
  bool dt_requested = false;              // solver.dt_s given
  const char* memory_path = "/specimen";  // the block that needs most of the memory
};
CostEstimate estimate_cost(const Scene& scene);

// The most a run may cost; `shpb run --limits` and the study commands raise them.
struct CostLimits {
  double particles = 500000;      // 9x the paper's 55,403
  double bar_elements = 1000000;  // the paper's bars: 3,048 of 1 mm
  double steps = 20000000;        // about 40x a paper-resolution SHPB run at dt_safety 0.1
  double memory_bytes = 8.0 * 1024 * 1024 * 1024;
};
// Names and setters of the limits ("particles", "bar_elements", "steps", "memory_bytes").
std::vector<std::string> cost_limit_names();
bool set_cost_limit(CostLimits& limits, const std::string& name, double value);

// One error per estimate over its limit, naming both and the flag that raises it.
std::vector<InputError> check_cost(const CostEstimate& estimate, const CostLimits& limits);

}  // namespace shpb::solver
