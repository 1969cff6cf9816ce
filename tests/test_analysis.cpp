// test_analysis.cpp: the SHPB analysis on synthetic signals whose answers are known in closed form.
#include "solver/scenes/analysis.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>
#include <stdexcept>

namespace shpb::solver {
namespace {

Signal sample(const std::function<double(double)>& f, double t0, double dt, std::size_t n) {
  Signal s{t0, dt, std::vector<double>(n)};
  for (std::size_t i = 0; i < n; ++i) s.values[i] = f(s.time(i));
  return s;
}

// Transmitted load: zero, a ramp of slope k from t_a to the peak at t_p, a linear fall to zero at
// t_e. With dt = 0.25 us the 2 % start (20.8 us) falls between samples; 30 % / 70 % are 32 / 48 us.
constexpr double kTa = 20e-6, kTp = 60e-6, kTe = 100e-6, kK = 1e9 /* N/s */, kDt = 0.25e-6;
double ramp_load(double t) {
  if (t <= kTa) return 0.0;
  if (t <= kTp) return kK * (t - kTa);
  if (t <= kTe) return kK * (kTp - kTa) * (kTe - t) / (kTe - kTp);
  return 0.0;
}
Signal ramp_signal() { return sample(ramp_load, 0.0, kDt, 601); }  // 0 .. 150 us

TEST(Signal, InterpolatesLinearlyAndIsZeroOutside) {
  const Signal s{1e-6, 1e-6, {0.0, 10.0, 30.0}};
  EXPECT_NEAR(value_at(s, 1.5e-6), 5.0, 1e-12);
  EXPECT_NEAR(value_at(s, 2.75e-6), 25.0, 1e-12);
  EXPECT_NEAR(value_at(s, 3e-6), 30.0, 1e-12);
  EXPECT_EQ(value_at(s, 0.5e-6), 0.0);
  EXPECT_EQ(value_at(s, 3.5e-6), 0.0);
}

TEST(Signal, PeakAndRiseStartAreTheKnownOnes) {
  const Signal s = ramp_signal();
  EXPECT_EQ(peak_index(s), 240u);
  EXPECT_NEAR(peak_time(s), kTp, 1e-15);
  EXPECT_NEAR(peak_value(s), kK * (kTp - kTa), 1e-6);
  // The crossing is interpolated on the ramp, so it is exact, not just to a sample.
  EXPECT_NEAR(rise_start_time(s, 0.02), kTa + 0.02 * (kTp - kTa), 1e-15);
}

TEST(Signal, ShiftMovesEveryFeatureByTheDelay) {
  const Signal s = ramp_signal();
  for (const double delay : {187.15e-6, -120.74e-6, 0.1e-6}) {
    const Signal d = shift(s, delay);
    EXPECT_NEAR(peak_time(d), peak_time(s) + delay, 1e-15);
    EXPECT_NEAR(rise_start_time(d, 0.02), rise_start_time(s, 0.02) + delay, 1e-15);
    EXPECT_NEAR(value_at(d, 33.3e-6 + delay), value_at(s, 33.3e-6), 1e-6);
  }
}

TEST(Signal, AddOnTheUnionGrid) {
  const Signal a{0.0, 1e-6, {1.0, 1.0, 1.0}};       // 0..2 us
  const Signal b{1.5e-6, 0.5e-6, {2.0, 2.0, 2.0}};  // 1.5..2.5 us
  const Signal c = add(a, b);
  EXPECT_DOUBLE_EQ(c.dt_s, 0.5e-6);
  EXPECT_DOUBLE_EQ(c.t0_s, 0.0);
  ASSERT_EQ(c.size(), 6u);
  EXPECT_NEAR(c.values[0], 1.0, 1e-12);
  EXPECT_NEAR(c.values[3], 3.0, 1e-12);  // 1.5 us
  EXPECT_NEAR(c.values[5], 2.0, 1e-12);  // 2.5 us: only b
}

TEST(Analysis, SplitIncidentGauge) {
  const Signal g = sample([](double t) { return std::sin(1e5 * t); }, 0.0, 1e-6, 400);
  const double t_split = 200.5e-6;
  const IncidentGaugeParts parts = split_incident_gauge(g, t_split);
  for (std::size_t i = 0; i < g.size(); ++i) {
    const bool before = g.time(i) < t_split;
    EXPECT_EQ(parts.incident.values[i], before ? g.values[i] : 0.0);
    EXPECT_EQ(parts.reflected.values[i], before ? 0.0 : g.values[i]);
  }
}

TEST(Analysis, ShiftToFacesUsesTable5Distances) {
  const Signal s{0.0, 1e-6, {0.0, 1.0, 0.0}};
  const FaceStrains f = shift_to_faces(s, s, s, GaugeLayout{});
  EXPECT_NEAR(f.incident.t0_s, 0.930 / 4970.0, 1e-15);
  EXPECT_NEAR(f.reflected.t0_s, -0.930 / 4970.0, 1e-15);
  EXPECT_NEAR(f.transmitted.t0_s, -0.605 / 4970.0, 1e-15);
  EXPECT_NEAR(f.incident.t0_s, 187.15e-6, 0.05e-6);  // Table 5, as printed
}

TEST(Analysis, FaceForcesAreCompressionPositive) {
  // Incident -1e-4 (compression), reflected +0.4e-4 (tension), transmitted -0.6e-4.
  const FaceStrains strains{Signal{0.0, 1e-6, {-1e-4, -1e-4}}, Signal{0.0, 1e-6, {0.4e-4, 0.4e-4}},
                            Signal{0.0, 1e-6, {-0.6e-4, -0.6e-4}}};
  const BarSection bar{};
  const FaceForces f = face_forces(strains, bar, bar);
  const double expected = 200e9 * bar.area_m2 * 0.6e-4;  // 1520 N
  EXPECT_NEAR(f.force_a_N.values[1], expected, 1e-9 * expected);
  EXPECT_NEAR(f.force_b_N.values[1], expected, 1e-9 * expected);
  EXPECT_NEAR(bar.area_m2, std::numbers::pi * 12.7e-3 * 12.7e-3 / 4.0, 1e-18);
}

TEST(Analysis, EquilibriumOfIdenticalForcesIsZero) {
  const Signal fb = ramp_signal();
  const Equilibrium eq = dynamic_equilibrium(fb, fb);
  EXPECT_EQ(eq.measure, 0.0);
  EXPECT_TRUE(eq.pass);
  EXPECT_NEAR(eq.window_start_s, kTa + 0.02 * (kTp - kTa), 1e-15);
  EXPECT_NEAR(eq.window_end_s, kTp, 1e-15);
}

TEST(Analysis, EquilibriumOfAKnownMismatch) {
  const Signal fb = ramp_signal();
  // F_a = 1.1 F_b: the largest gap over the loading phase is 0.1 F_b at the peak.
  const Equilibrium eq = dynamic_equilibrium(scaled(fb, 1.1), fb, 0.15);
  EXPECT_NEAR(eq.measure, 0.1, 1e-12);
  EXPECT_TRUE(eq.pass);
  EXPECT_FALSE(dynamic_equilibrium(scaled(fb, 1.1), fb, 0.05).pass);
  // A mismatch after the peak (unloading) is outside the loading phase and does not count.
  Signal fa = fb;
  fa.values[300] += 1e4;  // 75 us
  EXPECT_EQ(dynamic_equilibrium(fa, fb).measure, 0.0);
  // A constant offset of 4 N against a 40 kN peak: 1e-4.
  Signal fc = fb;
  for (double& v : fc.values) v += 4.0;
  EXPECT_NEAR(dynamic_equilibrium(fc, fb).measure, 4.0 / (kK * (kTp - kTa)), 1e-12);
}

TEST(Analysis, BrazilianStressIsTwoPOverPiDt) {
  const BrazilianSpecimen sp{};
  const Signal load = ramp_signal();
  const BrazilianResult r = analyse_brazilian(load, sp);
  const double factor = 2.0 / (std::numbers::pi * sp.diameter_m * sp.thickness_m);
  for (std::size_t i = 0; i < load.size(); i += 37) {
    EXPECT_NEAR(r.tensile_stress_Pa.values[i], factor * load.values[i], 1e-9 * factor * 4e4);
  }
  EXPECT_NEAR(r.tensile_strength_Pa, factor * kK * (kTp - kTa), 1e-9 * r.tensile_strength_Pa);
  EXPECT_NEAR(r.peak_time_s, kTp, 1e-15);
}

TEST(Analysis, BrazilianStrainRatesOfTheThreeMethods) {
  BrazilianSpecimen sp{};
  sp.modulus_Pa = 27.3e9;
  sp.poisson = 0.162;
  const BrazilianResult r = analyse_brazilian(ramp_signal(), sp);
  const double factor = 2.0 / (std::numbers::pi * sp.diameter_m * sp.thickness_m);
  const double slope = factor * kK;  // d sigma_t / dt on the ramp
  const double sigma_max = factor * kK * (kTp - kTa);
  // tau' runs from the 2 % start to the peak: 0.98 (t_p - t_a).
  EXPECT_NEAR(r.start_time_s, kTa + 0.02 * (kTp - kTa), 1e-15);
  EXPECT_NEAR(r.tau_prime_s, 0.98 * (kTp - kTa), 1e-15);
  const double rate1 = sigma_max / (0.98 * (kTp - kTa)) / sp.modulus_Pa;
  EXPECT_NEAR(r.strain_rate_1_per_s, rate1, 1e-9 * rate1);
  EXPECT_NEAR(r.loading_rate_Pa_s, slope, 1e-9 * slope);
  EXPECT_NEAR(r.strain_rate_2_per_s, slope / sp.modulus_Pa, 1e-9 * slope / sp.modulus_Pa);
  const double rate3 = (1.0 + 3.0 * sp.poisson) * slope / sp.modulus_Pa;
  EXPECT_NEAR(r.strain_rate_3_per_s, rate3, 1e-9 * rate3);
  EXPECT_NEAR(r.strain_rate_3_per_s / r.strain_rate_2_per_s, 1.486, 1e-12);  // Table 7's ratio
  EXPECT_NEAR(r.fit_start_s, 32e-6, 1e-15);
  EXPECT_NEAR(r.fit_end_s, 48e-6, 1e-15);
  EXPECT_GE(r.fit_samples, 64u);
  EXPECT_LE(r.fit_samples, 65u);
}

TEST(Analysis, BrazilianFitIsLeastSquaresOnANoisyRamp) {
  // A ramp plus an alternating +-e wiggle: the least-squares slope of the window is the ramp's
  // slope up to O(e / window), far below the 1 % tolerance used here.
  Signal load = ramp_signal();
  for (std::size_t i = 0; i < load.size(); ++i) load.values[i] += (i % 2 ? 50.0 : -50.0);
  const BrazilianResult r = analyse_brazilian(load, BrazilianSpecimen{});
  const double slope = 2.0 * kK / (std::numbers::pi * 12.7e-3 * 12.7e-3);
  EXPECT_NEAR(r.loading_rate_Pa_s, slope, 0.01 * slope);
}

TEST(Analysis, BrazilianRejectsAnUnloadedSpecimen) {
  EXPECT_THROW((void)analyse_brazilian(Signal{0.0, 1e-6, {0.0, 0.0, 0.0}}, BrazilianSpecimen{}), std::invalid_argument);
  EXPECT_THROW((void)analyse_brazilian(Signal{0.0, 0.0, {1.0}}, BrazilianSpecimen{}), std::invalid_argument);
}

TEST(Analysis, CompressionStressAndOneWaveStrainRate) {
  const CompressionSpecimen sp{};
  const double c = 4970.0, a = 10.0;  // eps_R(t) = a t (tension-positive), 1/s
  const Signal eps_r = sample([&](double t) { return a * t; }, 0.0, kDt, 601);
  const CompressionResult r = analyse_compression(ramp_signal(), eps_r, c, sp);
  const double area = std::numbers::pi * sp.diameter_m * sp.diameter_m / 4.0;
  const double ucs = kK * (kTp - kTa) / area;
  EXPECT_NEAR(r.strength_Pa, ucs, 1e-9 * ucs);
  EXPECT_NEAR(r.peak_time_s, kTp, 1e-15);
  const double rate_peak = 2.0 * c * a * kTp / sp.length_m;
  EXPECT_NEAR(r.strain_rate_at_peak_1_per_s, rate_peak, 1e-9 * rate_peak);
  // Loading phase samples: 21.0 .. 60.0 us (the 2 % start 20.8 us lies between samples), mean t
  // 40.5 us.
  const double rate_mean = 2.0 * c * a * 40.5e-6 / sp.length_m;
  EXPECT_NEAR(r.mean_strain_rate_1_per_s, rate_mean, 1e-9 * rate_mean);
}

TEST(Analysis, DynamicIncreaseFactor) {
  EXPECT_NEAR(dynamic_increase_factor(33.5e6, 10.7e6), 33.5 / 10.7, 1e-15);
  EXPECT_THROW((void)dynamic_increase_factor(1e6, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace shpb::solver
