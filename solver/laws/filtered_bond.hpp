// The filtered rate law (docs/model.md): the paper's contact bond (linear_bond.hpp)
// whose strength tests see low-pass filtered relative speeds instead of the instantaneous ones.
//
// Why: taken literally, Eqs. 12-13 use the instantaneous V_nr, V_sr, and then a beta' > 0 strength
// depends on the time step: broken neighbours make intact bonds rattle (contact periods 0.5 us at the
// paper's resolution, 1.4 us at resolution scale 3), |V| passes near zero within a rattle period, and a
// smaller step samples more of those crossings (measured: the wave 2, beta' = 31.8e4 strength halves
// from dt_safety 0.8 to 0.1). The strength a bond feels should follow the loading rate, which is
// steady over microseconds, not the rattle.
//
// The filter: each intact bond carries a filtered normal relative speed and a filtered tangential
// relative velocity (a vector in the global frame), advanced every step, on the fast path and the
// full law alike, by `order` first-order stages of time constant tau / order each:
//     v1 <- a v1 + (1 - a) V,   v2 <- a v2 + (1 - a) v1,   a = exp(-dt order / tau)
// (exact for a V held constant over the step, so the filter itself has no step dependence). The
// strengths are nb exp(beta_n |vbar_n|) and sb exp(beta_s |vbar_t|) with vbar the last stage. Both
// orders delay a ramp by tau; order 2 (the default, critically damped) attenuates a rattle of angular
// frequency w >> order / tau by (w tau / 2)^2 instead of w tau: 320 instead of 36 for tau = 8 us at
// the 1.4 us rattle of scale 3. The filter starts at zero when the bond is made. For a speed that is
// steady over tau the law is the paper's.
//
// Keys (contact block): rate_time_us = tau (default 8 us, docs/model.md "The rate velocity"),
// rate_filter_order = 1 or 2 (default 2). With beta' = 0 (both) the state is not advanced: the
// strengths do not read it, and the run is bit-identical to linear_bond.
//
// State per bond (kBondState doubles): [v1_n, v1_t(3), v2_n, v2_t(3)] in m/s.
#pragma once

#include <cmath>
#include <vector>

#include "solver/laws/linear_bond.hpp"

namespace shpb::solver {

struct FilteredBond : LinearBond {
  static constexpr const char* kName = "filtered_bond";
  static constexpr const char* kSummary =
      "linear_bond with the strengths of Eqs. 12-13 at low-pass filtered relative speeds (time constant "
      "rate_time_us, rate_filter_order stages): converges in the time step";

  struct Params : ContactLaw {
    double a = 0.0;      // decay of one stage over one step, exp(-dt order / tau)
    int order = 0;       // stages (params() sets it)
    bool active = true;  // false with beta' = 0 (both): nothing reads the filtered speeds
  };

  // Their defaults are said here only: the scene reader, `shpb scene defaults` and params() (for
  // options a World was not given) read them from these keys.
  static std::vector<LawKey> keys() {
    return {{"rate_time_us", 8.0, 1e-3, 1e4, 1e-6, false}, {"rate_filter_order", 2.0, 1.0, 2.0, 1.0, true}};
  }

  static Params params(const ContactLaw& law, const std::vector<double>& options, double dt) {
    static const std::vector<double> defaults = default_options(keys());  // SI: tau (s), order
    Params p;
    static_cast<ContactLaw&>(p) = law;
    const double tau = options.size() > 0 ? options[0] : defaults[0];
    p.order = static_cast<int>(options.size() > 1 ? options[1] : defaults[1]);
    p.a = std::exp(-dt * p.order / tau);
    p.active = law.beta_n_s_per_m != 0.0 || law.beta_s_s_per_m != 0.0;
    return p;
  }

  static constexpr std::size_t kBondState = 8;
  static void init_bond_state(const Params&, double* state) {
    for (std::size_t k = 0; k < kBondState; ++k) state[k] = 0.0;
  }

  static bool state_moves(const Params& law) { return law.active; }

  [[gnu::always_inline]] static void advance_bond_state(const Params& law, double* s, double v_n, const Vec3& v_t) {
    if (!law.active) return;
    const double a = law.a, b = 1.0 - law.a;
    s[0] = a * s[0] + b * v_n;
    s[1] = a * s[1] + b * v_t.x();
    s[2] = a * s[2] + b * v_t.y();
    s[3] = a * s[3] + b * v_t.z();
    if (law.order == 2) {
      for (int k = 0; k < 4; ++k) s[4 + k] = a * s[4 + k] + b * s[k];
    }
  }

  // The filtered speeds strength_test reads after this step's advance_bond_state (the same
  // expressions on the state before it, component c at s[c * stride]), for the contact loop's rate
  // certificate. Branch-free: the law's switches become factors (an inactive filter advances with
  // a = 1, b = 0; order 1 takes weight 0 on the second stage), exact for finite values.
  [[gnu::always_inline]] static void rate_speeds(const Params& law, const double* s, std::ptrdiff_t stride, double v_n,
                                                 double t_x, double t_y, double t_z, double& speed_n, double& speed_t) {
    const double a = law.active ? law.a : 1.0, b = law.active ? 1.0 - law.a : 0.0;
    const double second = law.order == 2 ? 1.0 : 0.0, first = 1.0 - second;
    const double n1 = a * s[0] + b * v_n, x1 = a * s[stride] + b * t_x, y1 = a * s[2 * stride] + b * t_y,
                 z1 = a * s[3 * stride] + b * t_z;
    const double n = second * (a * s[4 * stride] + b * n1) + first * n1;
    const double x = second * (a * s[5 * stride] + b * x1) + first * x1;
    const double y = second * (a * s[6 * stride] + b * y1) + first * y1;
    const double z = second * (a * s[7 * stride] + b * z1) + first * z1;
    speed_n = n;
    speed_t = std::sqrt((x * x + y * y) + z * z);
  }

  // Eqs. 12-13 at the filtered speeds (the last stage of the filter).
  [[gnu::always_inline]] static BreakMode strength_test(const Params& law, double fn, double fs2, double /*v_n*/,
                                                        const Vec3& /*v_t*/, const double* state, bool& bounded) {
    const double* f = law.order == 2 ? state + 4 : state;
    if (fn < 0.0 && detail::exceeds_rate_strength(-fn, law.nb, law.beta_n_s_per_m, f[0], bounded))
      return BreakMode::tension;
    if (fs2 > law.sb * law.sb && detail::exceeds_rate_strength(std::sqrt(fs2), law.sb, law.beta_s_s_per_m,
                                                               std::hypot(f[1], f[2], f[3]), bounded))
      return BreakMode::shear;
    return BreakMode::none;
  }

  [[gnu::always_inline]] static ContactResult evaluate(const Params& law, const ContactKinematics& k, ContactHistory& h,
                                                       double* state) {
    return spring_bond_step<FilteredBond>(law, k, h, state);
  }
};

}  // namespace shpb::solver
