// The contact bond law (DESIGN.md 2.1; paper Section 3, Eqs. 12-13): a small value type and a pure
// function from one contact's kinematics and history to its forces and a break verdict.
//
// Conventions: n is the unit normal from particle i to particle j; delta = r_i + r_j - |x_j - x_i| is
// the overlap; the normal force Fn = kn (delta - delta0) is positive in compression and acts on j
// along +n (on i along -n). The shear force Fs is the force on j (on i it is -Fs); it lies in the
// contact plane and is updated incrementally: rotated into the current plane, then Fs -= ks v_t dt,
// where v_t is the tangential velocity of j's contact point relative to i's.
//
// While bonded the contact carries tension. It breaks in tension when -Fn > nb exp(beta_n |V_nr|)
// (Eq. 12) or in shear when |Fs| > sb exp(beta_s |V_sr|) (Eq. 13), beta = beta'/c_s in s/m. The
// exponent is bounded by kMaxExponent (e^40 = 2.4e17: a bond that strong cannot break at any force
// the model can produce), and each bounded evaluation is reported. The exponential is only evaluated
// when the force already exceeds the static strength, because exp(.) >= 1 makes the bond safe
// otherwise. After breakage the contact is Coulomb frictional, compression only: |Fs| <= mu Fn.
//
// Energies returned by evaluate() let the caller close the energy balance: the spring energy is
// kn (delta - delta0)^2 / 2 + |Fs|^2 / (2 ks); whatever a break or a slip removes from it is returned
// as released (break) or dissipated (slip) energy.
#pragma once

#include <cmath>
#include <cstdint>

#include "solver/particles.hpp"

namespace shpb::solver {

enum class BreakMode : std::uint8_t { none = 0, tension = 1, shear = 2 };

struct ContactLaw {
  double kn = 0.0;      // normal spring stiffness (N/m)
  double ks = 0.0;      // shear spring stiffness (N/m)
  double nb = 0.0;      // static normal (tensile) bond strength (N)
  double sb = 0.0;      // static shear bond strength (N)
  double mu = 0.0;      // Coulomb friction coefficient after breakage
  double beta_n = 0.0;  // rate coefficient of nb (s/m): beta'_n / c_s
  double beta_s = 0.0;  // rate coefficient of sb (s/m)

  static constexpr double kMaxExponent = 40.0;
};

// History of one contact, owned by the contact array.
struct ContactHistory {
  Vec3 fs = Vec3::Zero();  // shear force on j (N), in the contact plane of the last step
  double delta0 = 0.0;     // reference overlap stored when the bond was made (m)
  bool bonded = false;
};

struct ContactKinematics {
  Vec3 n;          // unit normal from i to j
  double delta;    // overlap (m)
  Vec3 v_rel;      // velocity of j's contact point minus i's (m/s)
  double dt;       // time step (s)
};

struct ContactResult {
  double fn = 0.0;               // normal force, compression positive (N)
  BreakMode broke = BreakMode::none;
  bool exponent_bounded = false; // a rate exponent hit kMaxExponent this step
  double released = 0.0;         // spring energy lost by a break this step (J)
  double dissipated = 0.0;       // spring energy lost to Coulomb slip this step (J)
};

namespace detail {
// True when |force| exceeds strength * exp(beta |v|), evaluated without forming the exponential
// unless the static strength is already exceeded. Sets `bounded` when the exponent was clipped.
inline bool exceeds_rate_strength(double force, double strength, double beta, double speed,
                                  bool& bounded) {
  if (force <= strength) return false;
  double exponent = beta * std::abs(speed);
  if (exponent > ContactLaw::kMaxExponent) {
    exponent = ContactLaw::kMaxExponent;
    bounded = true;
  }
  return force > strength * std::exp(exponent);
}
}  // namespace detail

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

// Advances the contact's history by one step and returns its forces; h.fs is the new shear force.
// Square roots are taken only where a magnitude is used: the strength and slip tests compare
// squared norms (|Fs|^2 > sb^2), and |Fs| and |v_t| are formed only past the static strength.
// Always inlined: called once per contact-step, and a call passes the kinematics, the history and
// the result through memory, which costs as many instructions as the law itself.
[[gnu::always_inline]] inline ContactResult evaluate(const ContactLaw& law, const ContactKinematics& k, ContactHistory& h) {
  ContactResult r;
  const Vec3 fs_rot = rotate_into_plane(h.fs, k.n);  // the old force in the new plane
  const double v_n = k.v_rel.dot(k.n);               // separating speed (> 0 opening)
  const Vec3 v_t = k.v_rel - v_n * k.n;
  Vec3 fs = fs_rot - (law.ks * k.dt) * v_t;

  const double stretch = k.delta - h.delta0;
  double fn = law.kn * stretch;

  if (h.bonded) {
    const double fs2 = fs.squaredNorm();
    if (fn < 0.0 && detail::exceeds_rate_strength(-fn, law.nb, law.beta_n, v_n, r.exponent_bounded)) {
      r.broke = BreakMode::tension;
    } else if (fs2 > law.sb * law.sb &&
               detail::exceeds_rate_strength(std::sqrt(fs2), law.sb, law.beta_s, v_t.norm(),
                                             r.exponent_bounded)) {
      r.broke = BreakMode::shear;
    }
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
    if (r.broke != BreakMode::none) r.released += lost; else r.dissipated += lost;
    h.fs = Vec3::Zero();
    r.fn = 0.0;
    return r;
  }
  const double limit = law.mu * fn;
  if (const double fs2 = fs.squaredNorm(); fs2 > limit * limit) {
    // Return mapping: dissipated = (F_trial - F_new) . (F_old + F_new) / (2 ks); for steady sliding
    // that is limit * slip, where the old formula (|F_trial|^2 - limit^2) / (2 ks) also counted the
    // trial overshoot ks |v_t dt|^2 / 2 that was never stored (all of it when mu = 0).
    const Vec3 capped = fs * (limit / std::sqrt(fs2));
    const double lost = 0.5 * (fs - capped).dot(fs_rot + capped) / law.ks;
    fs = capped;
    if (r.broke != BreakMode::none) r.released += lost; else r.dissipated += lost;
  }
  h.fs = fs;
  r.fn = fn;
  return r;
}

}  // namespace shpb::solver
