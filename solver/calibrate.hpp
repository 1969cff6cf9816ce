// Calibration of the contact micro-parameters to a rock's static properties (docs/calibration.md):
// the static UCS and Brazilian tests of a scene's packing, and a search over kn, a = ks/kn, nb and
// r = sb/nb that starts from the model's measured scalings.
//
// The scalings (studies/calibration/scalings.csv, solver/calibrate_start.hpp): every point of a
// search runs on one packing (made once at the start's kn, specimen genesis_kn_MN_per_m, at the
// scene's genesis overlap 4 sigma_0 r / kn), so
//   E = kn / r_mean * E_n(a, r),  nu = nu(a, r),  UCS = nb / r_mean^2 * UCS_n(a, r),  TS likewise,
// and the targets are nearly separate problems: a from nu, r from UCS / TS, kn from E and nb from
// the strength level. The search is a bounded Broyden (multi-dimensional secant) iteration in
// x = (log kn, log a, log nb, log r) for y = (log E, nu, strength level, log UCS/TS), whose first
// point is the table's solution and whose first Jacobian is the table's slopes there; only the
// entries the model's structure leaves unknown are learned (Schubert's sparse update). Where those
// steps stall (on a coarse packing the strengths are noisy), NLopt's COBYLA goes on from the best
// point (calibrate_search.cpp; measured against NLopt alone in docs/calibration.md). a and r stay
// inside the table's range (nu < 0.5, positive stiffnesses and strengths; friction is the scene's);
// a target that needs a or r beyond its bound stops the search with a message that says which
// target and by how much.
//
// Units: the contact point in the scene's keys (MN/m, N: the values at the scene's resolution
// scale, as the scene's `contact` block gives them); the properties in GPa, 1, MPa.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "solver/run_scene.hpp"

namespace shpb::solver {

// Index of a macroscopic property; their names are the result keys of `shpb calibrate`.
enum Property : std::size_t { kE = 0, kNu = 1, kUcs = 2, kTs = 3 };
constexpr std::array<const char*, 4> kPropertyNames = {"E_GPa", "nu", "UCS_MPa", "TS_MPa"};
using Properties = std::array<double, 4>;  // NaN: not given / not measured

// Which E and nu a target calibrates: the tangent at 40-60 % of the peak (the paper's "slope at
// 50 % of peak", result E_GPa / nu), the elastic window before the first break (E_elastic_GPa /
// nu_elastic), or the ISRM secant at 50 % of the peak (E_secant50_GPa / nu_secant50).
enum class Moduli { tangent50, elastic, secant50 };
const char* moduli_name(Moduli m);
// Which strain: the mid-height gauge (an affine fit of the displacements of the particles in the
// middle third of the height, what a lab's gauges measure; result keys *_gauge) or the platen
// displacement over the height (includes the platen contacts and end zones).
enum class StrainMeasure { gauge, platen };
const char* strain_name(StrainMeasure s);
// The UCS result key of E (k = kE) or nu (kNu) in a measure, e.g. "E_elastic_gauge_GPa".
std::string modulus_key(std::size_t k, Moduli m, StrainMeasure s);

struct ContactPoint {
  double kn_MN_per_m = 0.0, ks_MN_per_m = 0.0, nb_N = 0.0, sb_N = 0.0;
  // The packing: genesis at this pressure with this spring (specimen keys genesis_pressure_GPa,
  // genesis_kn_MN_per_m); 0: the scene's. The search keeps both at the start's: every point runs
  // on one packing, so E follows kn exactly and the strengths nb, free of packing noise.
  double genesis_pressure_GPa = 0.0, genesis_kn_MN_per_m = 0.0;
};

// The static UCS and Brazilian tests of the scene's packing (any scene type: its specimen, contact
// and loading blocks are used; wave and bars dropped). Returns the two result.json objects.
struct StaticTests {
  nlohmann::json ucs, brazilian;
};
// The UCS and Brazilian scenes of one scene's packing (its wave and bars dropped), in that order.
StaticTests static_test_scenes(const nlohmann::json& scene);
StaticTests run_static_tests(const nlohmann::json& scene, const RunOptions& ucs_options,
                             const RunOptions& brazilian_options);

// E, nu (the chosen moduli and strain), UCS, TS of two static results. Throws std::runtime_error
// when the chosen moduli were not measured (e.g. the elastic window too short: its note says why).
Properties static_properties(const StaticTests& tests, Moduli moduli, StrainMeasure strain = StrainMeasure::gauge);

// The scene with its contact block's kn, ks, nb, sb (and, when the point gives one, the specimen's
// genesis_pressure_GPa) replaced by the point's; and the point a scene gives (its keys, else the
// defaults, genesis pressure included).
nlohmann::json with_contact(const nlohmann::json& scene, const ContactPoint& point);
ContactPoint contact_point(const nlohmann::json& scene);

// Bounds of the dimensionless ratios (the range of the scalings table).
struct RatioBounds {
  double a_lo = 0.02, a_hi = 1.0;  // ks / kn
  double r_lo = 0.5, r_hi = 25.0;  // sb / nb
};

// d y / d x at a point for the search's first Jacobian, y = (log E, nu, log UCS, log TS),
// x = (log kn, log a, log nb, log r); row-major 4 x 4.
using Slopes = std::array<double, 16>;

// How the search moves: the structured secant steps (below), or one of NLopt's bounded
// derivative-free methods (LN_COBYLA, LN_BOBYQA, LN_SBPLX) on the residuals scaled by their
// tolerances. docs/calibration.md has the measured points of each.
enum class Search { secant, cobyla, bobyqa, sbplx };
const char* search_name(Search s);

struct CalibrationSpec {
  Properties targets;       // NaN: not a target
  Properties tolerances;    // relative for E, UCS, TS; absolute for nu
  int max_iterations = 10;  // points measured at most
  Search search = Search::secant;
  // With search == secant: the NLopt method that goes on from the best point once the secant steps
  // stall (no step left, or no better point in stall_points points); secant: none, the best stands.
  Search after_stall = Search::cobyla;
  int stall_points = 3;
  double nlopt_step = 4.0;  // NLopt's first step in each variable: this many tolerances on the table's slopes
  RatioBounds bounds;
  // The first Jacobian at a point; empty: the analytic scalings (E ~ kn, the Voigt-type nu of a,
  // strengths ~ nb, UCS/TS ~ r^0.3).
  std::function<Slopes(const ContactPoint&)> slopes;
};
Properties default_tolerances();  // E 2 %, nu 0.01, UCS 3 %, TS 3 %

struct CalibrationStep {
  ContactPoint point;
  Properties measured;
  Properties errors;      // relative (E, UCS, TS) or absolute (nu) error against the target; NaN untargeted
  double distance = 0.0;  // largest |error| / tolerance over the targets (<= 1: within tolerance)
};
struct CalibrationResult {
  std::vector<CalibrationStep> steps;
  bool converged = false;
  std::size_t best = 0;       // the step with the smallest distance (the last one when converged)
  std::string unreachable;    // non-empty: the target the bonded model cannot reach, and by how much
  nlohmann::json block;       // calibrate_to_target: {"specimen": {...}, "contact": {...}} of the best point
  nlohmann::json best_tests;  // calibrate_to_target: the best point's measured values in every measure
};

using MeasureFn = std::function<Properties(const ContactPoint&)>;
// The search from `start` (kn, nb scaled freely; a and r inside spec.bounds); `on_step` sees every
// point as it is measured. Every point keeps start's genesis keys (one packing).
CalibrationResult calibrate_search(const ContactPoint& start, const CalibrationSpec& spec, const MeasureFn& measure,
                                   const std::function<void(const CalibrationStep&)>& on_step = {});

// The whole calibration of a scene: targets checked against the scalings table at the specimen's
// particle count (out of reach: CalibrationUnreachable before any run), the start from the table,
// one packing (per seed) made at the start's kn with the genesis pressure that keeps the scene's
// genesis overlap 4 sigma_0 r / kn, rock_modulus_GPa / rock_poisson set to the E / nu targets
// where the scene gives none, then calibrate_search. `run_tests` runs the static tests of a scene
// (empty: run_static_tests in this process).
struct CalibrationOptions {
  Properties targets;
  Properties tolerances = default_tolerances();
  Moduli moduli = Moduli::elastic;
  StrainMeasure strain = StrainMeasure::gauge;
  int max_iterations = 10;
  Search search = Search::secant, after_stall = Search::cobyla;
  // The packings the objective averages over (specimen.seed of each; every property the mean over
  // them); empty: the scene's one packing.
  std::vector<std::uint64_t> seeds;
  std::function<StaticTests(const nlohmann::json& scene)> run_tests;
  std::function<void(const CalibrationStep&)> on_step;
};
struct CalibrationUnreachable : std::runtime_error {
  using std::runtime_error::runtime_error;
};
CalibrationResult calibrate_to_target(const nlohmann::json& scene, const CalibrationOptions& options);

// The scene a calibration result describes: `scene` with the block's specimen and contact keys.
nlohmann::json with_block(const nlohmann::json& scene, const nlohmann::json& block);

}  // namespace shpb::solver
