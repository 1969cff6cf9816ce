// Calibration of the contact micro-parameters to macroscopic targets (docs/calibration.md):
// the static UCS and Brazilian tests of a scene's packing, and a search
// over kn, ks/kn, nb and sb that uses the model's scalings instead of a blind optimiser. It is a
// Broyden search (the many-dimensional secant) in x = (log kn, log a, log nb, log sb), a = ks/kn,
// for y = (log E, nu, log UCS, log TS), whose first Jacobian is the scalings:
//   - E is proportional to kn at a fixed a (d log E / d log kn = 1; genesis also compacts with kn,
//     hence iterate), a little stiffer with a (0.25);
//   - nu is set by a: the Voigt-type estimate nu = (1 - a) / (4 + a), d nu / d log a = -5a/(4+a)^2;
//   - nb and sb scaled together by lambda scale both static strengths by lambda (quasi-static, force
//     units), and UCS / TS is set by sb / nb: log UCS ~ 0.6 log nb + 0.4 log sb, log TS ~ 0.8 log nb
//     + 0.2 log sb (each pair sums to 1);
// then the secant condition on each step. Only the parameters whose targets are given move: E alone
// moves kn (ks with it), nu alone a, TS or UCS alone nb and sb together, both of them each. E and
// nu are searched first and the strengths after, on the packing kn then gives (a new kn is a new
// packing, and the strengths of a coarse one jump with it); a step changes no parameter by more
// than a factor 2.
//
// Units: the contact point in the scene's keys (MN/m, N: the values at the scene's resolution
// scale, as the scene's `contact` block gives them); the properties in GPa, 1, MPa.
#pragma once

#include <array>
#include <cstddef>
#include <functional>
#include <string>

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

struct ContactPoint {
  double kn_MN_per_m = 0.0, ks_MN_per_m = 0.0, nb_N = 0.0, sb_N = 0.0;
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

// E, nu (the chosen moduli), UCS, TS of two static results. Throws std::runtime_error when the
// chosen moduli were not measured (e.g. the elastic window too short: its note is the message).
Properties static_properties(const StaticTests& tests, Moduli moduli);

// The scene with its contact block's kn, ks, nb, sb replaced by the point's; and the point a scene
// gives (its contact keys, else the defaults).
nlohmann::json with_contact(const nlohmann::json& scene, const ContactPoint& point);
ContactPoint contact_point(const nlohmann::json& scene);

struct CalibrationSpec {
  Properties targets;     // NaN: not a target
  Properties tolerances;  // relative for E, UCS, TS; absolute for nu
  int max_iterations = 8; // points measured at most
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
  std::size_t best = 0;   // the step with the smallest distance (the last one when converged)
};

using MeasureFn = std::function<Properties(const ContactPoint&)>;
// The search from `start`; `on_step` sees every point as it is measured.
CalibrationResult calibrate_search(const ContactPoint& start, const CalibrationSpec& spec, const MeasureFn& measure,
                                   const std::function<void(const CalibrationStep&)>& on_step = {});

}  // namespace shpb::solver
