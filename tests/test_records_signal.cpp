// The signal tools of the lab records against closed forms: the two-gauge separation recovers known
// overlapping waves, and the Pochhammer-Chree phase velocity matches its long-wavelength limit, the
// Rayleigh correction and Bancroft's values.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>

#include "solver/records/dispersion.hpp"
#include "solver/records/two_gauge.hpp"

using namespace shpb::solver;
using namespace shpb::solver::records;

namespace {

double half_sine(double t, double start, double duration, double amplitude) {
  return t < start || t > start + duration ? 0.0 : amplitude * std::sin(std::numbers::pi * (t - start) / duration);
}

}  // namespace

// Incident: a 600 us half-sine (-1000 microstrain) heading for the specimen; reflected: a
// +400 microstrain 500 us half-sine leaving it from 2 d_A / c after the incident front passed A.
// They overlap at both stations for 400 us. Stations 1.25 m and 0.75 m from the specimen, c = 4983 m/s.
TEST(TwoGauge, RecoversOverlappingIncidentAndReflectedWaves) {
  const double c = 4983.0, da = 1.25, db = 0.75, dt = 0.1e-6;
  const auto incident_at = [&](double t, double d) { return half_sine(t, 50e-6 + (da - d) / c, 600e-6, -1e-3); };
  const auto reflected_at = [&](double t, double d) { return half_sine(t, 50e-6 + (da + d) / c, 500e-6, 0.4e-3); };
  const std::size_t n = 16000;
  Signal a{0.0, dt, std::vector<double>(n)}, b = a;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = a.time(i);
    a.values[i] = incident_at(t, da) + reflected_at(t, da);
    b.values[i] = incident_at(t, db) + reflected_at(t, db);
  }
  for (const bool swap : {false, true}) {
    // Station B nearer the specimen (as built), and the same data with the roles exchanged.
    const TwoGaugeWaves w = swap ? separate_two_gauges(b, a, db, da, c) : separate_two_gauges(a, b, da, db, c);
    const double d = swap ? db : da;
    double worst_i = 0, worst_r = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double t = a.time(i);
      worst_i = std::max(worst_i, std::abs(w.toward_specimen.values[i] - incident_at(t, d)));
      worst_r = std::max(worst_r, std::abs(w.away_from_specimen.values[i] - reflected_at(t, d)));
    }
    // Linear interpolation of the fractional delays: errors of order (dt / T)^2 per step.
    EXPECT_LT(worst_i, 1e-3 * 1e-3) << "swap " << swap;
    EXPECT_LT(worst_r, 1e-3 * 1e-3) << "swap " << swap;
  }
  EXPECT_THROW(separate_two_gauges(a, b, da, da, c), std::invalid_argument);
}

TEST(PochhammerChree, LongWavelengthLimitAndRayleighCorrection) {
  for (const double nu : {0.2, 0.29, 0.34}) {
    EXPECT_DOUBLE_EQ(phase_velocity_ratio(0.0, nu), 1.0);
    for (const double x : {0.01, 0.03, 0.05}) {
      const double exact = phase_velocity_ratio(x, nu);
      const double rayleigh = 1.0 - nu * nu * std::numbers::pi * std::numbers::pi * x * x;
      // Rayleigh's correction is the first term of the expansion: its error is O(x^4).
      EXPECT_NEAR(1.0 - exact, 1.0 - rayleigh, 0.03 * (1.0 - rayleigh) + 1e-9) << "nu " << nu << " a/L " << x;
      EXPECT_NEAR(pochhammer_chree_residual(exact, x, nu) / pochhammer_chree_residual(0.5 * (1 + exact), x, nu), 0.0,
                  1e-6);
    }
  }
}

// The original, undivided frequency equation in complex arithmetic (J0, J1 by their power series),
// evaluated independently of the real form the solver uses.
std::complex<double> bessel_series(int order, std::complex<double> z) {
  std::complex<double> term = order == 0 ? 1.0 : z / 2.0, sum = term;
  for (int m = 1; m < 80; ++m) {
    term *= -(z * z / 4.0) / (double(m) * double(m + order));
    sum += term;
  }
  return sum;
}
double complex_residual(double c_ratio, double x, double nu) {
  const double k = 2 * std::numbers::pi * x;
  const double cl2 = (1 - nu) / ((1 + nu) * (1 - 2 * nu)), ct2 = 1 / (2 * (1 + nu));
  const std::complex<double> al = std::sqrt(std::complex<double>(k * k * (c_ratio * c_ratio / cl2 - 1)));
  const std::complex<double> be = std::sqrt(std::complex<double>(k * k * (c_ratio * c_ratio / ct2 - 1)));
  const auto f = 2.0 * al * (be * be + k * k) * bessel_series(1, al) * bessel_series(1, be) -
                 (be * be - k * k) * (be * be - k * k) * bessel_series(0, al) * bessel_series(1, be) -
                 4.0 * k * k * al * be * bessel_series(1, al) * bessel_series(0, be);
  // Purely real or purely imaginary depending on the branch: the non-zero part carries the sign.
  return std::abs(f.real()) > std::abs(f.imag()) ? f.real() : f.imag();
}

// nu = 0.29: the root at a/Lambda = 0.5 is a sign change of the complex form too; short waves tend
// to the Rayleigh surface speed (0.9245 c_T for nu = 0.29, c_T = c0 / sqrt(2.58)); c/c0 falls
// monotonically along the first mode. (The equation gives c/c0 = 0.689 at a/Lambda = 0.5; the value
// 0.60-0.62 sometimes quoted for it is reached near a/Lambda = 0.75.)
TEST(PochhammerChree, BancroftValues) {
  const double half = phase_velocity_ratio(0.5, 0.29);
  EXPECT_NEAR(half, 0.689, 0.002);
  EXPECT_LT(complex_residual(half - 1e-3, 0.5, 0.29) * complex_residual(half + 1e-3, 0.5, 0.29), 0.0);
  for (const double x : {0.2, 0.75, 1.5}) {
    const double r = phase_velocity_ratio(x, 0.29);
    EXPECT_LT(complex_residual(r - 1e-3, x, 0.29) * complex_residual(r + 1e-3, x, 0.29), 0.0) << x;
  }
  EXPECT_NEAR(phase_velocity_ratio(0.75, 0.29), 0.61, 0.01);
  const double ct = 1.0 / std::sqrt(2.0 * 1.29);
  EXPECT_NEAR(phase_velocity_ratio(3.0, 0.29), 0.9245 * ct, 0.005 * ct);
  double previous = 1.0;
  for (double x = 0.05; x <= 2.0; x += 0.05) {
    const double r = phase_velocity_ratio(x, 0.29);
    EXPECT_LT(r, previous) << x;
    previous = r;
  }
}

// Propagation: without dispersion (a thin bar) it is the time shift d / c0; with it, carrying a
// wave 1 m forward and back returns it; a 50 mm bar delays a 100 kHz burst's phase by d / c(f).
TEST(PochhammerChree, DispersivePropagation) {
  const double c0 = 4983.0, dt = 0.1e-6;
  const std::size_t n = 8000;
  Signal s{0.0, dt, std::vector<double>(n)};
  for (std::size_t i = 0; i < n; ++i) s.values[i] = half_sine(s.time(i), 100e-6, 100e-6, 1e-3);
  const Signal thin = propagate_dispersive(s, 1.0, DispersionModel{c0, 0.3, 1e-5});
  double worst = 0;
  for (std::size_t i = 0; i < n; ++i)
    worst = std::max(worst, std::abs(value_at(thin, s.time(i) + 1.0 / c0) - s.values[i]));
  EXPECT_LT(worst, 1e-3 * 1e-3);
  const DispersionModel bar{c0, 0.3, 0.025};
  const Signal there = propagate_dispersive(s, 1.0, bar), back = propagate_dispersive(there, -1.0, bar);
  worst = 0;
  for (std::size_t i = 0; i < n; ++i) worst = std::max(worst, std::abs(value_at(back, s.time(i)) - s.values[i]));
  EXPECT_LT(worst, 2e-3 * 1e-3);
  // A 100 kHz tone burst: the zero crossings of its carrier move with the phase velocity.
  const double f = 100e3;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = s.time(i);
    const double env = t > 100e-6 && t < 500e-6 ? std::pow(std::sin(std::numbers::pi * (t - 100e-6) / 400e-6), 2) : 0.0;
    s.values[i] = env * std::sin(2 * std::numbers::pi * f * t);
  }
  const Signal burst = propagate_dispersive(s, 1.0, bar);
  // Phase of the carrier at the envelope's centre, against the phase velocity of the model.
  double lambda = c0 / f, cr = 1.0;
  for (int it = 0; it < 50; ++it) {  // c(f): solve Lambda = c(Lambda) / f
    cr = phase_velocity_ratio(0.025 / lambda, 0.3);
    lambda = cr * c0 / f;
  }
  const double delay = 1.0 / (cr * c0);
  double ip = 0, qp = 0;  // in-phase and quadrature of the output against the delayed carrier
  for (std::size_t i = 0; i < burst.size(); ++i) {
    const double t = burst.time(i);
    ip += burst.values[i] * std::sin(2 * std::numbers::pi * f * (t - delay));
    qp += burst.values[i] * std::cos(2 * std::numbers::pi * f * (t - delay));
  }
  EXPECT_NEAR(std::atan2(qp, ip), 0.0, 0.05);  // radians: within 0.8 % of a period
  EXPECT_NEAR(cr, 0.597, 0.005);               // a/Lambda = 0.84: far from c0 at 100 kHz on a 50 mm bar
}
