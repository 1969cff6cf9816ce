// The paper's contact bond law (docs/model.md; paper Section 3, Eqs. 12-13): linear normal and
// incremental shear springs, a bond that breaks on a rate-dependent strength, Coulomb friction
// after breakage. The law interface it implements is described in contact_law.hpp.
//
// Springs: Fn = kn (delta - delta0); the shear force is rotated into the current contact plane,
// then Fs -= ks v_t dt, with v_t the tangential velocity of j's contact point relative to i's.
// Strength: while bonded the contact carries tension. It breaks in tension when
// -Fn > nb exp(beta_n |V_nr|) (Eq. 12) or in shear when |Fs| > sb exp(beta_s |V_sr|) (Eq. 13), with
// V_nr, V_sr the instantaneous normal and tangential relative speeds; the exponent is bounded by
// ContactLaw::kMaxExponent. After breakage: compression only, |Fs| <= mu Fn.
// Energies: the spring energy is kn (delta - delta0)^2 / 2 + |Fs|^2 / (2 ks); whatever a break or
// a slip removes from it is returned as released (break) or dissipated (slip) energy.
//
// A variant of the rate law (a different speed in the strength test, a filtered speed carried as
// per-bond state) is a struct deriving from LinearBond that redefines kName, kSummary and the
// members it changes (strength_test, keys, params, kBondState, init_bond_state, advance_bond_state)
// and whose evaluate is spring_bond_step<Variant>; then one line in law_table.cpp registers it.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "solver/laws/contact_law.hpp"

namespace shpb::solver {

// One step of a bonded-spring law L (the body LinearBond and its variants share). Square roots are
// taken only where a magnitude is used: the strength and slip tests compare squared norms
// (|Fs|^2 > sb^2), and |Fs| and |v_t| are formed only past the static strength. Always inlined:
// called once per contact-step, and a call passes the kinematics, the history and the result
// through memory, which costs as many instructions as the law itself.
template <class L>
[[gnu::always_inline]] inline ContactResult spring_bond_step(const typename L::Params& law, const ContactKinematics& k,
                                                             ContactHistory& h, double* state) {
  ContactResult r;
  const Vec3 fs_rot = rotate_into_plane(h.fs, k.n);  // the old force in the new plane
  const double v_n = k.v_rel.dot(k.n);               // separating speed (> 0 opening)
  const Vec3 v_t = k.v_rel - v_n * k.n;
  Vec3 fs = fs_rot - (law.ks * k.dt) * v_t;

  const double stretch = k.delta - h.delta0;
  double fn = L::spring_normal(law, stretch);

  if (h.bonded) {
    if constexpr (L::kBondState > 0) L::advance_bond_state(law, state, v_n, v_t);
    r.broke = L::strength_test(law, fn, fs.squaredNorm(), v_n, v_t, state, r.exponent_bounded);
    if (r.broke == BreakMode::none) {
      h.fs = fs;
      r.fn = fn;
      return r;
    }
    h.bonded = false;
    // The tensile part of the normal spring energy is released with the bond.
    // Verlet's half kicks transfer spring energy by the trapezoid of the old and new force, so a
    // spring that vanishes this step releases fn_old fn_new / (2 kn), not fn_new^2 / (2 kn); the
    // old tensile force follows from the drift: fn_old = fn + kn v_n dt.
    if (fn < 0.0) r.released += 0.5 * fn * std::min(0.0, fn + law.kn * v_n * k.dt) / law.kn;
  }

  // Unbonded: compression only, Coulomb slip. An open contact keeps no shear spring; the energy it
  // held is lost with it.
  if (fn <= 0.0) {
    const double lost = 0.5 * fs.dot(fs_rot) / law.ks;  // trapezoid: F_trial . F_old / (2 ks)
    if (r.broke != BreakMode::none) r.released += lost;
    else r.dissipated += lost;
    h.fs = Vec3::Zero();
    r.fn = 0.0;
    return r;
  }
  const double limit = law.mu * fn;
  if (const double fs2 = fs.squaredNorm(); fs2 > limit * limit) {
    const double lost = coulomb_slip(fs, fs_rot, limit, fs2, law.ks);
    if (r.broke != BreakMode::none) r.released += lost;
    else r.dissipated += lost;
  }
  h.fs = fs;
  r.fn = fn;
  return r;
}

struct LinearBond {
  static constexpr const char* kName = "linear_bond";
  static constexpr const char* kSummary =
      "linear springs, bond strengths nb exp(beta_n |V_nr|), sb exp(beta_s |V_sr|) with the instantaneous "
      "relative speeds (Eqs. 12-13), Coulomb friction after breakage";

  using Params = ContactLaw;
  static std::vector<LawKey> keys() { return {}; }
  static Params params(const ContactLaw& law, const std::vector<double>& /*options*/, double /*dt*/) { return law; }

  static constexpr std::size_t kBondState = 0;
  static void init_bond_state(const Params&, double* /*state*/) {}
  static void advance_bond_state(const Params&, double* /*state*/, double /*v_n*/, const Vec3& /*v_t*/) {}
  // A law that adds state advances it every step unless it says otherwise (FilteredBond at beta' = 0).
  static bool state_moves(const Params&) { return true; }

  // Normal spring, compression positive; the SIMD kernel (bond_kernel.cpp) calls it too.
  [[gnu::always_inline]] static double spring_normal(const Params& law, double stretch) { return law.kn * stretch; }

  // The break verdict of an intact bond with normal force fn and trial shear force of squared
  // norm fs2 (Eqs. 12-13).
  [[gnu::always_inline]] static BreakMode strength_test(const Params& law, double fn, double fs2, double v_n,
                                                        const Vec3& v_t, const double* /*state*/, bool& bounded) {
    if (fn < 0.0 && detail::exceeds_rate_strength(-fn, law.nb, law.beta_n_s_per_m, v_n, bounded))
      return BreakMode::tension;
    if (fs2 > law.sb * law.sb &&
        detail::exceeds_rate_strength(std::sqrt(fs2), law.sb, law.beta_s_s_per_m, v_t.norm(), bounded))
      return BreakMode::shear;
    return BreakMode::none;
  }

  [[gnu::always_inline]] static ContactResult evaluate(const Params& law, const ContactKinematics& k, ContactHistory& h,
                                                       double* state) {
    return spring_bond_step<LinearBond>(law, k, h, state);
  }

  static double spring_energy(const Params& law, double stretch, const Vec3& fs, bool bonded) {
    double e = law.ks > 0.0 ? 0.5 * fs.squaredNorm() / law.ks : 0.0;
    if (bonded || stretch > 0.0) e += 0.5 * law.kn * stretch * stretch;
    return e;
  }

  static double normal_force(const Params& law, double stretch, bool bonded) {
    double fn = spring_normal(law, stretch);
    if (!bonded && fn < 0.0) fn = 0.0;
    return fn;
  }

  static LawStiffness stiffness(const Params& law) { return {std::max(law.kn, law.ks), law.ks}; }

  // Below both static strengths a bond cannot break whatever the rate term (exp(.) >= 1), so an
  // intact bond there is the plain spring pair the SIMD kernel computes.
  static constexpr bool kFastPath = true;
  // Past a static strength the contact loop asks detail::surely_holds at the speeds this law's
  // strength_test reads: the instantaneous |V_nr| and |V_sr|.
  static constexpr bool kRateFastPath = true;
  [[gnu::always_inline]] static void rate_speeds(const Params&, const double* /*state*/, std::ptrdiff_t /*stride*/,
                                                 double v_n, double t_x, double t_y, double t_z, double& speed_n,
                                                 double& speed_t) {
    speed_n = v_n;
    speed_t = std::sqrt((t_x * t_x + t_y * t_y) + t_z * t_z);
  }
  // The kernel's verdict, branch-free: neither static strength is exceeded.
  [[gnu::always_inline]] static bool below_static_strength(double fn, double fs2, double nb, double sb2) {
    return !((fn < 0.0) & (-fn > nb)) & !(fs2 > sb2);
  }
};

}  // namespace shpb::solver
