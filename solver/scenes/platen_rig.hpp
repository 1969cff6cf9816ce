// The static platen rig (docs/calibration.md): two rigid frictionless platens, normal to the loading
// axis, touching the specimen's extreme particle surfaces and closing at loading.platen_speed each,
// with local damping loading.damping. The curve is sampled every loading.record_every steps; the
// test ends when the specimen has failed (LoadDrop with loading.stop_drop) or the platen strain
// exceeds loading.max_strain. The static kinds (kinds/static_*.cpp) choose the axis, whether a
// mid-height ring measures the lateral strain, and the stress of the platen force.
//
// Units: SI; compression positive (force, stress, strain); lateral strain positive in expansion.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "solver/scenes/scene_run.hpp"

namespace shpb::solver {

struct StaticCurve {
  std::vector<double> time, displacement, force, stress, strain, lateral_strain;  // SI, compression > 0
  std::vector<double> broken_bonds;  // bonds broken so far at each sample (a count)
  // The mid-height gauge (with the lateral ring only): the axial and lateral strain of an affine fit
  // u = F X + c of the displacements of the particles whose centres lie in the middle third of the
  // specimen's height (least squares over those particles): axial -F_zz, lateral (F_xx + F_yy) / 2.
  // What a lab's strain gauges on the specimen's middle measure, free of the platen contacts and the
  // end zones that the platen strain includes.
  std::vector<double> gauge_strain, gauge_lateral_strain;
  std::size_t gauge_particles = 0;
};
// The same curve with the gauge's strains in place of the platen's (strain, lateral_strain): the
// moduli functions below then give the gauge's E and nu.
StaticCurve gauge_curve(const StaticCurve& curve);

// The loading program of the platens (the static kinds' own keys, platen_program_keys()): both
// platens close at fast_factor x loading.platen_speed while the specimen is elastic and drop to
// loading.platen_speed for good once more than fast_until_broken (a fraction of the bonds) have
// broken, before the damage that sets the peak grows. fast_factor 1 is the constant speed. In the
// fast phase the curve is sampled every round(loading.record_every / fast_factor) steps (at least
// 1), so its samples lie about as densely in displacement as at the constant speed.
struct PlatenProgram {
  double fast_factor = 1.0;
  double fast_until_broken = 0.0;  // fraction of the bonds (0: the first break ends the fast phase)
  const char* name() const { return fast_factor > 1.0 ? "fast_elastic" : "constant"; }
};
// The keys "fast_factor" and "fast_until_broken_percent" of the "loading" block, with their
// defaults (the proof of the default: docs/calibration.md, "Static platen speed").
const std::vector<LawKey>& platen_program_keys();
PlatenProgram platen_program(const Scene& scene);  // from scene.kind_options (keys above)

struct PlatenSetup {
  int axis = 2;               // loading axis: 0 = x, 2 = z (the cylinder axis)
  bool lateral_ring = false;  // lateral strain from the outer particles of a mid-height band (axis z)
  double (*stress)(const Scene& scene, double force) = nullptr;  // the test's stress (Pa) of the force (N)
  PlatenProgram program;
};

// Runs the test on `world` (the effective scene's bonded world): the record's common part and the
// curve; `switch_time` (if given) gets the time the fast phase ended (-1 when it never did).
StaticCurve run_platens(const Scene& scene, World& world, const PlatenSetup& setup, RunRecord& rec,
                        double* switch_time = nullptr);

// Tangent E and nu at 50 % of the peak (the paper's "slope at 50 % of peak"): least-squares slopes
// over the pre-peak samples whose stress lies in 40-60 % of the peak (0 when fewer than 2).
struct TangentModuli {
  double peak_stress = 0.0;  // (Pa)
  double modulus = 0.0;      // (Pa)
  double poisson = 0.0;
};
TangentModuli tangent_moduli(const StaticCurve& curve, bool with_poisson);

// Elastic E and nu: least-squares slopes (centred, exact for a line) of stress and lateral strain
// against axial strain over the samples before the first bond break whose stress is at least
// `seating` times the peak (the platens' first contact and the start-up transient lie below). With
// fewer than `min_samples` there it is not measured (ok false, `note` says why).
struct ElasticModuli {
  bool ok = false;
  double modulus = 0.0, poisson = 0.0;
  std::size_t first = 0, last = 0;          // the window's samples
  double stress_lo = 0.0, stress_hi = 0.0;  // (Pa) the window's stresses
  std::string note;
};
ElasticModuli elastic_moduli(const StaticCurve& curve, bool with_poisson, double seating = 0.05,
                             std::size_t min_samples = 5);

// Secant E and nu at 50 % of the peak (the ISRM definition): stress over axial strain and lateral
// over axial strain at the first crossing of half the peak, interpolated between the two samples
// around it.
struct SecantModuli {
  double modulus = 0.0, poisson = 0.0;
  double strain = 0.0;  // axial strain at the crossing
};
SecantModuli secant50_moduli(const StaticCurve& curve, bool with_poisson);

// The fields and datasets every static kind reports: peak_stress_MPa, peak_force_kN, E_GPa, nu
// (0 without a lateral ring; tangent at 40-60 % of the peak), E_elastic_GPa (null when the window
// is too short, elastic_note says why), elastic_window_MPa, elastic_window_samples,
// E_secant50_GPa, with the lateral ring nu_elastic and nu_secant50; and
// /curve/{time, displacement, force, stress, strain, lateral_strain, broken_bonds}. With the lateral
// ring also the gauge's moduli of the same windows (E_gauge_GPa, nu_gauge, E_elastic_gauge_GPa,
// nu_elastic_gauge, E_secant50_gauge_GPa, nu_secant50_gauge), gauge_particles, the ratio of the
// platen strain to the gauge strain at half the peak (platen_to_gauge_strain) and
// /curve/{gauge_strain, gauge_lateral_strain}.
void add_platen_results(RunRecord& rec, const StaticCurve& curve, bool with_poisson);

// Runs a static kind: the curve, the platen results and the program's fields (loading_program,
// loading_fast_factor, loading_switch_time_s: null when the fast phase lasted to the end).
RunRecord run_static_kind(const Scene& scene, World& world, PlatenSetup setup, bool with_poisson);

}  // namespace shpb::solver
