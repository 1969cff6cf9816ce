// test_bar.cpp: physics checks of the 1D FE bar against the closed-form 1D wave solution.
//
// Loading convention in every test: a compressive stress history sigma(t) > 0 is applied at node 0
// as add_node_force(0, +sigma * A), which pushes node 0 in +x and launches a compressive pulse in +x.
// The bar reports stress positive in tension, so the pulse reads as negative stress at a gauge.
#include "solver/bars/bar.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <vector>

namespace shpb::solver {
namespace {

constexpr double kRho = 8100.0;
constexpr double kE = 200e9;
constexpr double kD = 12.7e-3;
const double kC = std::sqrt(kE / kRho);  // 4969 m/s
const double kA = std::numbers::pi * kD * kD / 4.0;

BarSegment steel(double length_m) { return BarSegment{kRho, kE, kD, length_m}; }

std::function<double(double)> half_sine(double amplitude_Pa, double duration_s) {
  return [=](double t) {
    return (t >= 0.0 && t <= duration_s) ? amplitude_Pa * std::sin(std::numbers::pi * t / duration_s) : 0.0;
  };
}

struct Record {
  std::vector<double> t;
  std::vector<std::vector<double>> stress;  // stress[g][step] at gauge g, Pa (tension > 0)
  double work_J = 0.0;                      // work of the applied end force
};

// Drives the bar by the contract of bar.hpp and samples stress_at at the gauges every step.
Record simulate(Bar& bar, const std::function<double(double)>& sigma, double t_end, const std::vector<double>& gauges,
                double dt_factor = 0.5) {
  const double dt = dt_factor * bar.critical_dt();
  const double area = bar.first_end_area();
  Record rec;
  rec.stress.resize(gauges.size());
  auto sample = [&](double t) {
    rec.t.push_back(t);
    for (std::size_t g = 0; g < gauges.size(); ++g) rec.stress[g].push_back(bar.stress_at(gauges[g]));
  };
  double t = 0.0;
  bar.compute_forces();
  double force_prev = sigma(0.0) * area;
  bar.add_node_force(0, force_prev);
  sample(t);
  while (t < t_end) {
    bar.half_kick(dt);
    const double u0_before = bar.displacement(0);
    bar.drift(dt);
    t += dt;
    bar.compute_forces();
    const double force = sigma(t) * area;
    bar.add_node_force(0, force);
    bar.half_kick(dt);
    // Trapezoidal work of the end force over the step.
    rec.work_J += 0.5 * (force_prev + force) * (bar.displacement(0) - u0_before);
    force_prev = force;
    sample(t);
  }
  return rec;
}

// Index of the sample with the largest |value| among samples with t in [t_lo, t_hi].
std::size_t extreme_index(const Record& rec, std::size_t g, double t_lo, double t_hi) {
  std::size_t best = 0;
  double best_abs = -1.0;
  for (std::size_t i = 0; i < rec.t.size(); ++i) {
    if (rec.t[i] < t_lo || rec.t[i] > t_hi) continue;
    if (std::abs(rec.stress[g][i]) > best_abs) {
      best_abs = std::abs(rec.stress[g][i]);
      best = i;
    }
  }
  return best;
}

TEST(Bar, GeometryMassAndCriticalStep) {
  BarDef def;
  def.segments = {steel(1.0), BarSegment{kRho, kE, 2.0 * kD, 0.5}};
  def.element_length_m = 3e-3;  // 1.0 / 3e-3 = 333.3 -> 334 elements; 0.5 / 3e-3 -> 167
  const Bar bar(def);
  EXPECT_EQ(bar.element_count(), 334u + 167u);
  EXPECT_EQ(bar.node_count(), bar.element_count() + 1);
  EXPECT_DOUBLE_EQ(bar.node_position(0), 0.0);
  EXPECT_DOUBLE_EQ(bar.node_position(334), 1.0);
  EXPECT_DOUBLE_EQ(bar.length(), 1.5);
  for (std::size_t e = 0; e < bar.element_count(); ++e) EXPECT_LE(bar.element_length(e), 3e-3);
  double mass = 0.0;
  for (std::size_t i = 0; i < bar.node_count(); ++i) mass += bar.mass(i);
  const double expected = kRho * kA * 1.0 + kRho * 4.0 * kA * 0.5;
  EXPECT_NEAR(mass, expected, 1e-12 * expected);
  EXPECT_NEAR(bar.critical_dt(), (0.5 / 167.0) / kC, 1e-15);
  EXPECT_NEAR(bar.last_end_area(), 4.0 * kA, 1e-15);
  EXPECT_EQ(bar.element_at(1.0), 334u);  // on a node: the element on the +x side
  EXPECT_EQ(bar.element_at(1.5), bar.element_count() - 1);
}

TEST(Bar, PulseArrivesAtWaveSpeedWithItsAmplitude) {
  Bar bar(single_segment_bar(steel(1.830), 1e-3));
  const double amplitude = 100e6, duration = 50e-6, x = 0.9;
  const Record rec = simulate(bar, half_sine(amplitude, duration), 260e-6, {x});
  // Front: first sample whose compressive stress exceeds 1 % of the peak (the half-sine reaches
  // 1 % after T asin(0.01)/pi = 0.16 us, well inside the 1 % tolerance of x/c = 181 us).
  double t_front = -1.0;
  for (std::size_t i = 0; i < rec.t.size(); ++i) {
    if (-rec.stress[0][i] > 0.01 * amplitude) {
      t_front = rec.t[i];
      break;
    }
  }
  EXPECT_NEAR(t_front, x / kC, 0.01 * x / kC);
  const std::size_t ip = extreme_index(rec, 0, 0.0, 1.0);
  EXPECT_NEAR(rec.t[ip], x / kC + duration / 2.0, 0.01 * (x / kC + duration / 2.0));
  EXPECT_LT(rec.stress[0][ip], 0.0);  // compression
  EXPECT_NEAR(-rec.stress[0][ip], amplitude, 0.01 * amplitude);
}

TEST(Bar, FreeEndReflectsCompressionAsTension) {
  const double length = 1.830, x = 1.5, amplitude = 100e6, duration = 50e-6;
  Bar bar(single_segment_bar(steel(length), 1e-3));
  const double t_reflected = (length + (length - x)) / kC;  // front back at the gauge: 434 us
  const Record rec = simulate(bar, half_sine(amplitude, duration), t_reflected + duration + 20e-6, {x});
  const std::size_t ii = extreme_index(rec, 0, 0.0, t_reflected - 10e-6);
  const std::size_t ir = extreme_index(rec, 0, t_reflected - 10e-6, 1.0);
  EXPECT_NEAR(rec.stress[0][ii], -amplitude, 0.02 * amplitude);
  EXPECT_NEAR(rec.stress[0][ir], +amplitude, 0.02 * amplitude);  // stress-free end: R = -1
  EXPECT_NEAR(rec.t[ir], t_reflected + duration / 2.0, 0.01 * t_reflected);
}

// Junction of segment 1 (Z1) and segment 2 (Z2), Z = A rho c. Continuity of force and velocity at
// the junction gives, for force waves, R = (Z2 - Z1) / (Z1 + Z2) and T = 2 Z2 / (Z1 + Z2); the
// transmitted stress is T A1 / A2 times the incident stress.
void check_junction(const BarSegment& second) {
  BarDef def;
  def.segments = {steel(1.0), second};
  def.element_length_m = 1e-3;
  Bar bar(def);
  const double a1 = kA;
  const double a2 = std::numbers::pi * second.diameter_m * second.diameter_m / 4.0;
  const double c2 = std::sqrt(second.modulus_Pa / second.density_kg_m3);
  const double z1 = a1 * kRho * kC, z2 = a2 * second.density_kg_m3 * c2;
  const double r_expected = (z2 - z1) / (z1 + z2), t_expected = 2.0 * z2 / (z1 + z2);
  const double g1 = 0.5, g2 = 1.5, duration = 50e-6;
  const Record rec = simulate(bar, half_sine(100e6, duration), 470e-6, {g1, g2});
  const double t_back = 1.5 / kC;                // reflected front back at g1
  const double t_through = 1.0 / kC + 0.5 / c2;  // transmitted front at g2
  ASSERT_LT(t_through + duration, 470e-6);
  ASSERT_GT(1.0 / kC + 1.5 / c2, 470e-6);  // far-end echo not yet back at g2
  const double f_incident = a1 * rec.stress[0][extreme_index(rec, 0, 0.0, t_back - 20e-6)];
  const double f_reflected = a1 * rec.stress[0][extreme_index(rec, 0, t_back - 20e-6, 1.0)];
  const double f_transmitted = a2 * rec.stress[1][extreme_index(rec, 1, 0.0, 1.0)];
  EXPECT_NEAR(f_reflected / f_incident, r_expected, 0.02 * std::abs(r_expected));
  EXPECT_NEAR(f_transmitted / f_incident, t_expected, 0.02 * t_expected);
  const double stress_ratio = (f_transmitted / a2) / (f_incident / a1);
  EXPECT_NEAR(stress_ratio, t_expected * a1 / a2, 0.02 * t_expected * a1 / a2);
}

TEST(Bar, JunctionSofterSecondSegment) {
  check_junction(BarSegment{kRho, kE / 4.0, kD, 1.0});  // c2 = c1/2, Z2 = Z1/2: R = -1/3, T = 2/3
}

TEST(Bar, JunctionWiderSecondSegment) {
  check_junction(BarSegment{kRho, kE, 2.0 * kD, 1.0});  // Z2 = 4 Z1: R = 3/5, T = 8/5
}

TEST(Bar, EnergyEqualsWorkOfTheEndForce) {
  Bar bar(single_segment_bar(steel(1.830), 1e-3));
  const double amplitude = 100e6, duration = 50e-6;
  const Record rec = simulate(bar, half_sine(amplitude, duration), 100e-6, {0.5});
  const double energy = bar.kinetic_energy() + bar.strain_energy();
  EXPECT_NEAR(energy, rec.work_J, 0.01 * rec.work_J);
  // Closed form: a pulse entering a bar carries power sigma v A with v = sigma / (rho c), so
  // W = A / (rho c) * integral sigma^2 dt = A sigma0^2 T / (2 rho c) for a half-sine.
  const double w_exact = kA * amplitude * amplitude * duration / (2.0 * kRho * kC);
  EXPECT_NEAR(rec.work_J, w_exact, 0.01 * w_exact);
  // In a travelling wave kinetic and strain energy are equal.
  EXPECT_NEAR(bar.kinetic_energy(), bar.strain_energy(), 0.02 * energy);
}

TEST(Bar, GaugePeakConvergesAsTheMeshIsRefined) {
  // A short pulse (10 us, 50 mm long) so that coarse meshes show dispersion.
  const double amplitude = 100e6, duration = 10e-6, x = 0.5;
  std::vector<double> errors;
  for (const double h : {4e-3, 2e-3, 1e-3}) {
    Bar bar(single_segment_bar(steel(1.0), h));
    const Record rec = simulate(bar, half_sine(amplitude, duration), x / kC + 2.0 * duration, {x});
    const std::size_t ip = extreme_index(rec, 0, 0.0, 1.0);
    errors.push_back(std::abs(-rec.stress[0][ip] - amplitude) / amplitude);
  }
  EXPECT_LT(errors[1], errors[0]);
  EXPECT_LT(errors[2], errors[1]);
  EXPECT_LT(errors[2], 0.01);
}

}  // namespace
}  // namespace shpb::solver
