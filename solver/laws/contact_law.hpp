// The contact law room (docs/design.md, section 5): the types every contact law shares and
// the interface a law implements. One law is one header (linear_bond.hpp is the paper's); the
// name table (law_table.cpp) lists them, one line each, and the scene picks one by name
// (`contact.law`, as LAMMPS picks a pair style). Nothing outside the law's header derives a force,
// an energy, a stiffness or a strength: the contact loop, the energy ledger, the time step and the
// stress read-out all call the chosen law.
//
// Conventions: n is the unit normal from particle i to particle j; delta = r_i + r_j - |x_j - x_i| is
// the overlap; stretch = delta - delta0. The normal force Fn is positive in compression and acts on
// j along +n (on i along -n). The shear force Fs is the force on j (on i it is -Fs); it lies in the
// contact plane. Units SI (m, m/s, N, J).
//
// A law L is a struct of static members (no virtual calls: the contact loop is a template
// instantiated per law, picked from the table once per pass):
//   L::kName, L::kSummary              its name in the table and one line for --help
//   L::Params, L::params(law, options, dt)
//                                      what its kernels read, built once per pass from the common
//                                      parameters (ContactLaw) and its own scene keys (L::keys())
//   L::keys()                          its scene keys beyond the common ones (std::vector<LawKey>)
//   L::kBondState, L::init_bond_state(params, state), L::advance_bond_state(params, state, v_n, v_t)
//                                      doubles of per-bond state (0: none), their value at bonding,
//                                      and their update from an intact bond's relative speeds (each
//                                      step, before its strength test, on either path below)
//   L::state_moves(params)             whether advance_bond_state can change the state with these
//                                      parameters (false, only where it is a no-op: the fast path
//                                      then neither computes the speeds for it nor calls it;
//                                      LinearBond's answer, true, is what a law with state inherits);
//                                      not from params.dt: the shared start's key asks before the
//                                      step is chosen
//   L::evaluate(params, kin, history, state)
//                                      one contact's step: forces, history update, break verdict
//   L::spring_energy(params, stretch, fs, bonded), L::normal_force(params, stretch, bonded)
//                                      the stored energy and the normal force of a contact's state
//   L::stiffness(params)               the spring constants the critical time step sees
//   L::kFastPath                       whether an intact bond below both static strengths is the
//                                      plain spring pair of LinearBond (then the SIMD kernel of
//                                      bond_kernel.hpp computes it and hands back its speeds for
//                                      advance_bond_state); false sends every bond through evaluate
//   L::kRateFastPath, L::rate_speeds(params, state, stride, v_n, t_x, t_y, t_z, speed_n, speed_t)
//                                      whether an intact bond past a static strength whose rate
//                                      strengths surely hold (detail::surely_holds) is that spring
//                                      pair too, and the speeds its strength_test would read
//                                      (|V_nr| and |V_sr| after this step's advance_bond_state;
//                                      state component c at state[c * stride]), branch-free for
//                                      SIMD lanes; a law that redefines
//                                      strength_test redefines rate_speeds with it
// `state` points at the bond's kBondState doubles (null for a non-bond contact).
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "solver/dem/particles.hpp"

namespace shpb::solver {

enum class BreakMode : std::uint8_t { none = 0, tension = 1, shear = 2 };

// The parameters every law of the table reads (Table 2, Eqs. 12-14). A law's own extra parameters
// come from its keys (LawKey) as WorldParams::law_options.
struct ContactLaw {
  double kn = 0.0;              // normal spring stiffness (N/m)
  double ks = 0.0;              // shear spring stiffness (N/m)
  double nb = 0.0;              // static normal (tensile) bond strength (N)
  double sb = 0.0;              // static shear bond strength (N)
  double mu = 0.0;              // Coulomb friction coefficient after breakage
  double beta_n_s_per_m = 0.0;  // rate coefficient of nb (s/m): beta'_n / c_s (JSON beta_n is beta'_n)
  double beta_s_s_per_m = 0.0;  // rate coefficient of sb (s/m): beta'_s / c_s

  // Bound of the rate exponent: e^40 = 2.4e17, a bond that strong cannot break at any force the
  // model can produce; each bounded evaluation is counted and reported.
  static constexpr double kMaxExponent = 40.0;
};

// One scene key of a law beyond the common ones: `contact.<name>` in the scene, a number in
// [lo, hi] in the unit its name carries, stored in SI (x to_si) in WorldParams::law_options.
struct LawKey {
  std::string name;
  double default_value = 0.0;  // in the key's unit
  double lo = 0.0, hi = 0.0;
  double to_si = 1.0;
  bool integer = false;  // the value must be a whole number (e.g. a filter order)
};

// The values of `keys` at their defaults, SI: what a scene that gives none of them gets, and what a
// law reads for options it was not given. The defaults are said once, in the keys.
inline std::vector<double> default_options(const std::vector<LawKey>& keys) {
  std::vector<double> v;
  for (const LawKey& key : keys) v.push_back(key.default_value * key.to_si);
  return v;
}

// History of one contact, owned by the contact array.
struct ContactHistory {
  Vec3 fs = Vec3::Zero();  // shear force on j (N), in the contact plane of the last step
  double delta0 = 0.0;     // reference overlap stored when the bond was made (m)
  bool bonded = false;
};

struct Contact {
  std::int32_t i = 0;
  std::int32_t j = 0;
  ContactHistory h;
};

struct ContactKinematics {
  Vec3 n;        // unit normal from i to j
  double delta;  // overlap (m)
  Vec3 v_rel;    // velocity of j's contact point minus i's (m/s)
  double dt;     // time step (s)
};

struct ContactResult {
  double fn = 0.0;  // normal force, compression positive (N)
  BreakMode broke = BreakMode::none;
  bool exponent_bounded = false;  // a rate exponent hit kMaxExponent this step
  double released = 0.0;          // spring energy lost by a break this step (J)
  double dissipated = 0.0;        // spring energy lost to Coulomb slip this step (J)
};

// The spring constants the critical time step sees (timestep.hpp): `k` couples translations
// (max of normal and shear), `ks` the lever-arm (rotation) terms.
struct LawStiffness {
  double k = 0.0;
  double ks = 0.0;
};

// A contact carries force: bonded, or closer than its reference reach r_i + r_j - delta0.
inline bool touching(const Particles& p, const Contact& c) {
  if (c.h.bonded) return true;
  const double reach = p.radius[c.i] + p.radius[c.j] - c.h.delta0;
  return (p.x[c.j] - p.x[c.i]).squaredNorm() < reach * reach;
}

// Rotates a stored shear force into the plane normal to n, keeping its magnitude. Removing the
// normal part leaves fs_p = fs - (fs.n) n; the rescale |fs| / |fs_p| = sqrt(|fs|^2 / |fs_p|^2)
// takes one square root where the two norms took two.
inline Vec3 rotate_into_plane(const Vec3& fs, const Vec3& n) {
  const double fs2 = fs.squaredNorm();
  if (fs2 == 0.0) return fs;  // no shear history (a new or open contact): nothing to rotate
  const Vec3 fs_p = fs - fs.dot(n) * n;
  const double proj2 = fs_p.squaredNorm();
  return proj2 > 0.0 ? Vec3(fs_p * std::sqrt(fs2 / proj2)) : fs_p;
}

// Coulomb return mapping of a trial shear force fs (squared norm fs2 > limit^2) onto |fs| = limit;
// returns the energy it dissipates, (F_trial - F_new) . (F_old + F_new) / (2 ks): for steady
// sliding that is limit * slip (the trial overshoot ks |v_t dt|^2 / 2 was never stored). Shared by
// the particle contacts and the walls (walls.cpp).
inline double coulomb_slip(Vec3& fs, const Vec3& fs_old, double limit, double fs2, double ks) {
  const Vec3 capped = fs * (limit / std::sqrt(fs2));
  const double lost = 0.5 * (fs - capped).dot(fs_old + capped) / ks;
  fs = capped;
  return lost;
}

namespace detail {
// A lower bound of exp(x) for 0 <= x <= ContactLaw::kMaxExponent, branch-free for SIMD lanes (the
// library's exp does not vectorise, and its lanes would not be its scalar results): exp(x / 64)^64,
// exp(x / 64) by its Taylor series to degree 12 (truncation under 4e-13 relative at x / 64 <= 0.625;
// squaring six times multiplies the relative error by 64), lowered by kExpMargin. Its distance
// from std::exp is tested (test_world.cpp: within 1e-10 relative over [0, 40]), ten times inside
// the margin.
constexpr double kExpMargin = 1e-9;
[[gnu::always_inline]] inline double exp_lower_bound(double x) {
  const double y = x * (1.0 / 64.0);
  double p = 1.0 / 479001600.0;  // 1 / 12!
  p = p * y + 1.0 / 39916800.0;
  p = p * y + 1.0 / 3628800.0;
  p = p * y + 1.0 / 362880.0;
  p = p * y + 1.0 / 40320.0;
  p = p * y + 1.0 / 5040.0;
  p = p * y + 1.0 / 720.0;
  p = p * y + 1.0 / 120.0;
  p = p * y + 1.0 / 24.0;
  p = p * y + 1.0 / 6.0;
  p = p * y + 0.5;
  p = p * y + 1.0;
  p = p * y + 1.0;
  for (int k = 0; k < 6; ++k) p *= p;
  return p * (1.0 - kExpMargin);
}

// True when an intact bond with normal force fn (compression positive) and trial shear force of
// squared norm fs2 surely survives the rate strength tests of exceeds_rate_strength() (Eqs. 12-13)
// at the speeds speed_n, speed_t: below nb exp(beta_n |speed_n|) and sb exp(beta_s |speed_t|) by the
// margin of exp_lower_bound(), which no rounding of the exact test can cross, so the exact test
// would say "no break". False means "not certain": the full law decides. An exponent within
// kExpMargin of the bound is not certain either. `bounded` gets whether the exact test would clip
// an exponent (for a bond that holds, both of its tests run). Branch-free for SIMD lanes.
[[gnu::always_inline]] inline bool surely_holds(const ContactLaw& law, double fn, double fs2, double speed_n,
                                                double speed_t, bool& bounded) {
  constexpr double lim = ContactLaw::kMaxExponent;
  const double xn = law.beta_n_s_per_m * std::abs(speed_n), xs = law.beta_s_s_per_m * std::abs(speed_t);
  const bool past_n = (fn < 0.0) & (-fn > law.nb), past_s = fs2 > law.sb * law.sb;
  const bool edge =
      (past_n & (std::abs(xn - lim) < kExpMargin * lim)) | (past_s & (std::abs(xs - lim) < kExpMargin * lim));
  const double strength_n = law.nb * exp_lower_bound(std::min(xn, lim));
  const double strength_s = law.sb * exp_lower_bound(std::min(xs, lim));
  bounded = (past_n & (xn > lim)) | (past_s & (xs > lim));
  return (!past_n | (-fn <= strength_n)) & (!past_s | (fs2 <= strength_s * strength_s)) & !edge;
}

// True when |force| exceeds strength * exp(beta |v|), evaluated without forming the exponential
// unless the static strength is already exceeded (exp(.) >= 1 makes the bond safe otherwise).
// Sets `bounded` when the exponent was clipped at kMaxExponent.
inline bool exceeds_rate_strength(double force, double strength, double beta, double speed, bool& bounded) {
  if (force <= strength) return false;
  double exponent = beta * std::abs(speed);
  if (exponent > ContactLaw::kMaxExponent) {
    exponent = ContactLaw::kMaxExponent;
    bounded = true;
  }
  return force > strength * std::exp(exponent);
}
}  // namespace detail

}  // namespace shpb::solver
