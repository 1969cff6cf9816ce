// analysis.hpp: the analysis of one SHPB run from its gauge signals (docs/model.md, paper Section 2
// Eqs. 1-11 and Section 5, Tables 5 and 7).
//
// Owns: uniformly sampled signals and the operations on them (interpolation, peaks, shifting,
// splitting the incident-bar gauge), the specimen face forces and the dynamic-equilibrium measure,
// the Brazilian tensile stress with the paper's three strain-rate methods, the compression stress
// with the 1-wave strain rate, and the DIF. Pure numerics: no I/O.
//
// Units: SI (s, m, N, Pa, 1/s; loading rates in Pa/s, i.e. 1e-9 x the paper's GPa/s).
//
// Sign conventions:
//  - Input strains are the bar's (bar.hpp): positive in tension. A compressive incident wave gives
//    eps_I < 0; the reflected wave from a specimen softer than the bar is tensile, eps_R > 0; the
//    transmitted wave is compressive, eps_T < 0. Strains are superposed as measured, so
//    eps_I + eps_R is the true strain of the incident bar at face a.
//  - Output loads are positive in compression (the paper's convention for loading):
//        F_a = -E A (eps_I + eps_R),  F_b = -E A eps_T        (Eq. 3 and Eq. 5a/5b with signs)
//    so a loaded specimen has F_a, F_b > 0, and the Brazilian centre stress sigma_t > 0 is tensile.
//  - The compression strain rate is positive in compression (see analyse_compression).
//
// Invariants: a Signal has dt_s > 0 and at least one value where an operation needs one (checked,
// std::invalid_argument otherwise); value_at is zero outside [t0, end_time].
#pragma once

#include <cstddef>
#include <numbers>
#include <vector>

namespace shpb::solver {

// values[i] is the signal at t0_s + i * dt_s.
struct Signal {
  double t0_s = 0.0;
  double dt_s = 0.0;
  std::vector<double> values;

  std::size_t size() const { return values.size(); }
  double time(std::size_t i) const { return t0_s + static_cast<double>(i) * dt_s; }
  double end_time() const { return values.empty() ? t0_s : time(values.size() - 1); }
};

// --- signal helpers ---
double value_at(const Signal& s, double t);  // linear interpolation; 0 outside [t0, end_time]
std::size_t peak_index(const Signal& s);     // index of the largest value (first of ties)
double peak_value(const Signal& s);
double peak_time(const Signal& s);
// Start of the rise to the peak: the last upward crossing of fraction * peak before the peak
// sample, linearly interpolated between the two samples around it (t0 if the signal never lies
// below that level before its peak). Searching back from the peak ignores earlier noise.
double rise_start_time(const Signal& s, double fraction);
Signal scaled(const Signal& s, double factor);
// The same samples delayed by delay_s (t0 += delay): a delay moves every feature by exactly delay_s.
Signal shift(const Signal& s, double delay_s);
// Linear interpolation of s onto the grid t0 + i dt, i < n (zero outside s's support).
Signal resample(const Signal& s, double t0_s, double dt_s, std::size_t n);
// a + b on the union of their supports with the finer of the two steps.
Signal add(const Signal& a, const Signal& b);

// --- gauge separation and time shifting (Table 5) ---
struct IncidentGaugeParts {
  Signal incident;   // the gauge samples with t < t_split, zero from t_split on
  Signal reflected;  // the gauge samples with t >= t_split, zero before
};
// The incident-bar gauge sees the incident wave, then the reflected one; t_split (chosen by the
// caller, e.g. between the end of the incident and the return of the reflected front) separates them.
IncidentGaugeParts split_incident_gauge(const Signal& gauge, double t_split_s);

struct GaugeLayout {
  double incident_gauge_to_face_m = 0.930;      // Table 5
  double transmission_gauge_to_face_m = 0.605;  // Table 5
  double incident_bar_wave_speed_m_s = 4970.0;  // Table 3
  double transmission_bar_wave_speed_m_s = 4970.0;
};
struct FaceStrains {
  Signal incident;     // delayed by +L_i / c: the incident wave reaches face a after the gauge
  Signal reflected;    // advanced by -L_i / c: it left face a before reaching the gauge
  Signal transmitted;  // advanced by -L_t / c: it left face b before reaching the gauge
};
// Delays +L_i/c_i, -L_i/c_i, -L_t/c_t. Table 5 prints +-187.15 us and -120.74 us; 930 mm and 605 mm
// give 187.12 and 121.73 us at c = 4970 m/s (187.16 and 121.76 us at sqrt(E/rho) = 4969 m/s), so the
// printed 120.74 looks like a misprint of 121.74. Distances and speeds are the inputs here.
FaceStrains shift_to_faces(const Signal& incident_part, const Signal& reflected_part, const Signal& transmitted_gauge,
                           const GaugeLayout& layout);

// --- face forces and dynamic equilibrium ---
struct BarSection {
  double modulus_Pa = 200e9;                                    // Table 3
  double area_m2 = std::numbers::pi * 12.7e-3 * 12.7e-3 / 4.0;  // Table 3 diameter
};
struct FaceForces {
  Signal force_a_N;  // incident-bar face, compression > 0, on the union grid of eps_I and eps_R
  Signal force_b_N;  // transmission-bar face, compression > 0, on eps_T's grid
};
FaceForces face_forces(const FaceStrains& strains, const BarSection& incident_bar, const BarSection& transmission_bar);

struct Equilibrium {
  double measure = 0.0;  // max |F_a - F_b| over the loading phase / max F_b
  bool pass = false;     // measure <= tolerance
  double tolerance = 0.15;
  double window_start_s = 0.0;  // start of F_b's rise (start_fraction of its peak)
  double window_end_s = 0.0;    // F_b's peak
};
// Loading phase = the samples of F_b with t in [rise_start_time(F_b, start_fraction), peak time];
// F_a is interpolated at those times.
Equilibrium dynamic_equilibrium(const Signal& force_a_N, const Signal& force_b_N, double tolerance = 0.15,
                                double start_fraction = 0.02);

// --- Brazilian test (Eqs. 4-11) ---
struct BrazilianSpecimen {
  double diameter_m = 12.7e-3;   // D
  double thickness_m = 12.7e-3;  // t
  double modulus_Pa = 27.3e9;    // E_s (paper Section 5)
  double poisson = 0.162;        // nu; Table 7's method 3 / method 2 = 1.486 = 1 + 3 * 0.162
};
struct BrazilianOptions {
  double start_fraction = 0.02;     // start of the transmitted wave at 2 % of its peak (tau', Eq. 6)
  double fit_low_fraction = 0.30;   // linear part of sigma_t(t): from 30 % ...
  double fit_high_fraction = 0.70;  // ... to 70 % of the peak on the rising branch
};
struct BrazilianResult {
  Signal tensile_stress_Pa;        // sigma_t(t) = 2 P(t) / (pi D t), Eq. 4
  double tensile_strength_Pa = 0;  // peak of sigma_t
  double peak_time_s = 0;
  double start_time_s = 0;  // start of the transmitted wave (start_fraction of its peak)
  double tau_prime_s = 0;   // peak_time - start_time (Eq. 6)
  double fit_start_s = 0;   // window of the linear fit (method 2)
  double fit_end_s = 0;
  std::size_t fit_samples = 0;
  double loading_rate_Pa_s = 0;    // fitted slope of sigma_t(t)
  double strain_rate_1_per_s = 0;  // method 1: sigma_max / tau' / E_s (Eqs. 6-7)
  double strain_rate_2_per_s = 0;  // method 2: slope / E_s
  double strain_rate_3_per_s = 0;  // method 3: (1 + 3 nu) slope / E_s (Eq. 11)
};
// load_N is P(t) = F_b = -E A eps_T (Eq. 5b), compression > 0. Throws std::invalid_argument if the
// load has no positive peak or the fit window holds fewer than 2 samples.
BrazilianResult analyse_brazilian(const Signal& load_N, const BrazilianSpecimen& specimen,
                                  const BrazilianOptions& options = {});

// --- uniaxial compression ---
struct CompressionSpecimen {
  double diameter_m = 12.7e-3;
  double length_m = 12.7e-3;  // L_s
};
struct CompressionResult {
  Signal stress_Pa;            // sigma(t) = F_b / A_s, compression > 0
  Signal strain_rate_1_per_s;  // 1-wave rate 2 c eps_R(t) / L_s, compression > 0
  double strength_Pa = 0;      // dynamic UCS: peak of sigma
  double peak_time_s = 0;
  double start_time_s = 0;  // start of the loading phase (start_fraction of the peak)
  double strain_rate_at_peak_1_per_s = 0;
  double mean_strain_rate_1_per_s = 0;  // mean over [start_time, peak_time]
};
// The specimen's compressive strain rate is (v_a - v_b) / L_s. With tension-positive strains a wave
// in +x has v = -c eps and one in -x has v = +c eps, so v_a = c (eps_R - eps_I), v_b = -c eps_T, and
// under equilibrium (eps_T = eps_I + eps_R, Eq. 3) the rate is 2 c eps_R / L_s: the textbook
// -2 c eps_R / L_s written for compression-positive bar strains.
CompressionResult analyse_compression(const Signal& load_N, const Signal& reflected_face_strain,
                                      double bar_wave_speed_m_s, const CompressionSpecimen& specimen,
                                      double start_fraction = 0.02);

// DIF = dynamic strength / static strength (static Brazilian TS or UCS of the same packing).
double dynamic_increase_factor(double dynamic_strength_Pa, double static_strength_Pa);

}  // namespace shpb::solver
