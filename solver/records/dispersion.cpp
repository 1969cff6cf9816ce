// Pochhammer-Chree phase velocity and dispersive propagation (dispersion.hpp).
#include "solver/records/dispersion.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <stdexcept>

#include <unsupported/Eigen/FFT>

namespace shpb::solver::records {

namespace {

// J0(x a), x J1(x a) and J1(x a)/x for x^2 = s2 of either sign (a the radius).
struct Bessels {
  double j0, xj1, j1_over_x;
};
Bessels bessels(double s2, double a) {
  if (s2 > 0.0) {
    const double x = std::sqrt(s2);
    const double j1 = std::cyl_bessel_j(1.0, x * a);
    return {std::cyl_bessel_j(0.0, x * a), x * j1, j1 / x};
  }
  if (s2 < 0.0) {
    const double x = std::sqrt(-s2);
    const double i1 = std::cyl_bessel_i(1.0, x * a);
    return {std::cyl_bessel_i(0.0, x * a), -x * i1, i1 / x};
  }
  return {1.0, 0.0, 0.5 * a};
}

}  // namespace

double pochhammer_chree_residual(double c_ratio, double a_over_lambda, double nu) {
  // Work with c0 = 1, a = 1: k = 2 pi a / Lambda.
  const double k = 2.0 * std::numbers::pi * a_over_lambda;
  const double cl2 = (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu));
  const double ct2 = 1.0 / (2.0 * (1.0 + nu));
  const double c2 = c_ratio * c_ratio;
  const double alpha2 = k * k * (c2 / cl2 - 1.0);
  const double beta2 = k * k * (c2 / ct2 - 1.0);
  const Bessels A = bessels(alpha2, 1.0), B = bessels(beta2, 1.0);
  const double k2 = k * k;
  const double value = 2.0 * (beta2 + k2) * A.xj1 * B.j1_over_x - (beta2 - k2) * (beta2 - k2) * A.j0 * B.j1_over_x -
                       4.0 * k2 * A.xj1 * B.j0;
  return value;
}

double phase_velocity_ratio(double a_over_lambda, double nu) {
  if (!(a_over_lambda >= 0.0) || !std::isfinite(a_over_lambda) || !(nu >= 0.0 && nu < 0.5))
    throw std::invalid_argument("phase_velocity_ratio: expected a/Lambda >= 0 and 0 <= nu < 0.5");
  if (a_over_lambda < 1e-6) return 1.0;
  // The first mode is the slowest longitudinal mode (higher modes come down toward c_T from above as
  // the wavelength shortens, below c0): scan up from under the Rayleigh speed (> 0.87 c_T for every
  // nu) for the first sign change, then bisect. The residual's scale varies by orders of magnitude
  // with k (the modified Bessel functions grow like e^{k}), but its sign is all this uses.
  const double step = 1e-3;
  const double start = 0.8 / std::sqrt(2.0 * (1.0 + nu));
  double lo = start, f_lo = pochhammer_chree_residual(lo, a_over_lambda, nu);
  for (double hi = start + step; hi <= 1.0 + step; hi += step) {
    const double f_hi = pochhammer_chree_residual(hi, a_over_lambda, nu);
    if ((f_lo < 0.0) != (f_hi < 0.0)) {
      double l = lo, h = hi, fl = f_lo;
      for (int it = 0; it < 200 && h - l > 1e-13; ++it) {
        const double m = 0.5 * (l + h);
        const double fm = pochhammer_chree_residual(m, a_over_lambda, nu);
        if ((fm < 0.0) == (fl < 0.0)) {
          l = m;
          fl = fm;
        } else {
          h = m;
        }
      }
      return 0.5 * (l + h);
    }
    lo = hi;
    f_lo = f_hi;
  }
  throw std::runtime_error("phase_velocity_ratio: no root of the Pochhammer-Chree equation below c0");
}

Signal propagate_dispersive(const Signal& s, double distance_m, const DispersionModel& m) {
  if (!(m.c0 > 0.0) || !(m.radius > 0.0))
    throw std::invalid_argument("propagate_dispersive: c0 and radius must be > 0");
  const double base_delay = distance_m / m.c0;
  const std::size_t n = s.size();
  if (n < 2) return shift(s, base_delay);
  // Phase velocity table over a/Lambda in [0, 3]; omega = 2 pi c / Lambda increases along it.
  constexpr int kTable = 240;
  std::vector<double> omega(kTable + 1), ratio(kTable + 1);
  for (int i = 0; i <= kTable; ++i) {
    const double x = 3.0 * i / kTable;
    ratio[i] = i == 0 ? 1.0 : phase_velocity_ratio(x, m.poisson);
    omega[i] = 2.0 * std::numbers::pi * ratio[i] * m.c0 * x / m.radius;
  }
  const auto ratio_at = [&](double w) {
    if (w >= omega.back()) return ratio.back();
    const auto it = std::upper_bound(omega.begin(), omega.end(), w);
    const auto i = static_cast<std::size_t>(it - omega.begin());
    const double f = (w - omega[i - 1]) / (omega[i] - omega[i - 1]);
    return ratio[i - 1] + f * (ratio[i] - ratio[i - 1]);
  };
  // Residual delay beyond d/c0 at the slowest speed: pad so it cannot wrap around.
  const double extra = std::abs(distance_m) / (m.c0 * ratio.back()) - std::abs(base_delay);
  std::size_t size = 1;
  while (size < n + static_cast<std::size_t>(extra / s.dt_s) + n / 4 + 16) size *= 2;
  std::vector<double> x(size, 0.0);
  // Pad with the signal's ends held (a step would ring); the first and last values are near zero for a
  // pulse anyway. Zero padding beyond the record on the right.
  std::copy(s.values.begin(), s.values.end(), x.begin());
  Eigen::FFT<double> fft;
  std::vector<std::complex<double>> spectrum;
  fft.fwd(spectrum, x);
  for (std::size_t k = 0; k < spectrum.size(); ++k) {
    const double kk = k <= size / 2 ? double(k) : double(k) - double(size);
    const double w = 2.0 * std::numbers::pi * kk / (double(size) * s.dt_s);
    const double residual = distance_m / (m.c0 * ratio_at(std::abs(w))) - base_delay;
    spectrum[k] *= std::polar(1.0, -w * residual);
  }
  std::vector<double> y;
  fft.inv(y, spectrum);
  Signal out{s.t0_s + base_delay, s.dt_s, std::vector<double>(y.begin(), y.begin() + static_cast<long>(n))};
  // A negative distance advances the high frequencies past t0: they wrapped to the padded end.
  if (distance_m < 0.0) {
    const auto back = static_cast<std::size_t>(extra / s.dt_s) + 2;
    std::vector<double> wrapped(y.end() - static_cast<long>(std::min(back, size - n)), y.end());
    std::vector<double> v = wrapped;
    v.insert(v.end(), out.values.begin(), out.values.end());
    out.values = v;
    out.t0_s -= double(wrapped.size()) * s.dt_s;
  }
  return out;
}

}  // namespace shpb::solver::records
