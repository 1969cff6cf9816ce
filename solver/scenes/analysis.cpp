// analysis.cpp: signal operations and the SHPB analysis (see analysis.hpp for conventions).
#include "solver/scenes/analysis.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace shpb::solver {

namespace {

void check(const Signal& s, const char* name) {
  if (!(s.dt_s > 0.0) || !std::isfinite(s.dt_s) || !std::isfinite(s.t0_s)) {
    throw std::invalid_argument(std::string("analysis: ") + name + ": dt_s must be finite and > 0, t0_s finite");
  }
  if (s.values.empty()) throw std::invalid_argument(std::string("analysis: ") + name + " is empty");
}

void require_positive(double x, const char* name) {
  if (!std::isfinite(x) || x <= 0.0) {
    throw std::invalid_argument(std::string("analysis: ") + name + " must be finite and > 0");
  }
}

// Number of samples of a grid from t0 with step dt that covers [t0, t_end] (rounding tolerant).
std::size_t samples_to_cover(double t0, double dt, double t_end) {
  const double span = (t_end - t0) / dt;
  return static_cast<std::size_t>(std::max(0.0, std::ceil(span - 1e-9))) + 1;
}

// Least-squares slope of the samples i in [first, last] (times centred to keep it exact).
double fitted_slope(const Signal& s, std::size_t first, std::size_t last) {
  const auto n = static_cast<double>(last - first + 1);
  double t_mean = 0.0, y_mean = 0.0;
  for (std::size_t i = first; i <= last; ++i) {
    t_mean += s.time(i);
    y_mean += s.values[i];
  }
  t_mean /= n;
  y_mean /= n;
  double sty = 0.0, stt = 0.0;
  for (std::size_t i = first; i <= last; ++i) {
    const double dt = s.time(i) - t_mean;
    sty += dt * (s.values[i] - y_mean);
    stt += dt * dt;
  }
  return sty / stt;
}

}  // namespace

double value_at(const Signal& s, double t) {
  if (s.values.empty() || !(s.dt_s > 0.0)) return 0.0;
  const double x = (t - s.t0_s) / s.dt_s;
  const double last = static_cast<double>(s.values.size() - 1);
  // Half a part in 1e9 of a step of slack so that t = end_time() survives rounding.
  if (x < -1e-9 || x > last + 1e-9) return 0.0;
  const double xc = std::clamp(x, 0.0, last);
  // On a sample (up to rounding of (t - t0) / dt) return it exactly, so that signals on the same grid
  // compare sample by sample without interpolation noise.
  const double nearest = std::round(xc);
  if (std::abs(xc - nearest) < 1e-9) return s.values[static_cast<std::size_t>(nearest)];
  const auto i = static_cast<std::size_t>(std::floor(xc));
  if (i + 1 >= s.values.size()) return s.values.back();
  const double w = xc - static_cast<double>(i);
  return s.values[i] + w * (s.values[i + 1] - s.values[i]);
}

std::size_t peak_index(const Signal& s) {
  check(s, "signal");
  return static_cast<std::size_t>(std::max_element(s.values.begin(), s.values.end()) - s.values.begin());
}

double peak_value(const Signal& s) { return s.values[peak_index(s)]; }

double peak_time(const Signal& s) { return s.time(peak_index(s)); }

double rise_start_time(const Signal& s, double fraction) {
  const std::size_t p = peak_index(s);
  const double level = fraction * s.values[p];
  for (std::size_t i = p; i-- > 0;) {
    if (s.values[i] <= level) {
      // values[i] <= level < values[i + 1]: interpolate the crossing.
      const double rise = s.values[i + 1] - s.values[i];
      const double w = rise > 0.0 ? (level - s.values[i]) / rise : 0.0;
      return s.time(i) + w * s.dt_s;
    }
  }
  return s.t0_s;
}

Signal scaled(const Signal& s, double factor) {
  Signal out = s;
  for (double& v : out.values) v *= factor;
  return out;
}

Signal shift(const Signal& s, double delay_s) {
  Signal out = s;
  out.t0_s += delay_s;
  return out;
}

Signal resample(const Signal& s, double t0_s, double dt_s, std::size_t n) {
  Signal out{t0_s, dt_s, std::vector<double>(n, 0.0)};
  for (std::size_t i = 0; i < n; ++i) out.values[i] = value_at(s, out.time(i));
  return out;
}

Signal add(const Signal& a, const Signal& b) {
  check(a, "add: a");
  check(b, "add: b");
  const double t0 = std::min(a.t0_s, b.t0_s);
  const double dt = std::min(a.dt_s, b.dt_s);
  const std::size_t n = samples_to_cover(t0, dt, std::max(a.end_time(), b.end_time()));
  Signal out = resample(a, t0, dt, n);
  for (std::size_t i = 0; i < n; ++i) out.values[i] += value_at(b, out.time(i));
  return out;
}

IncidentGaugeParts split_incident_gauge(const Signal& gauge, double t_split_s) {
  check(gauge, "incident gauge");
  IncidentGaugeParts parts{gauge, gauge};
  for (std::size_t i = 0; i < gauge.size(); ++i) {
    (gauge.time(i) < t_split_s ? parts.reflected : parts.incident).values[i] = 0.0;
  }
  return parts;
}

FaceStrains shift_to_faces(const Signal& incident_part, const Signal& reflected_part, const Signal& transmitted_gauge,
                           const GaugeLayout& layout) {
  require_positive(layout.incident_bar_wave_speed_m_s, "incident_bar_wave_speed_m_s");
  require_positive(layout.transmission_bar_wave_speed_m_s, "transmission_bar_wave_speed_m_s");
  const double di = layout.incident_gauge_to_face_m / layout.incident_bar_wave_speed_m_s;
  const double dtr = layout.transmission_gauge_to_face_m / layout.transmission_bar_wave_speed_m_s;
  return FaceStrains{shift(incident_part, +di), shift(reflected_part, -di), shift(transmitted_gauge, -dtr)};
}

FaceForces face_forces(const FaceStrains& strains, const BarSection& incident_bar, const BarSection& transmission_bar) {
  // Eq. 3 / 5a: F_a = E A (eps_I + eps_R), F_b = E A eps_T, with the minus sign that turns
  // tension-positive bar strains into compression-positive loads.
  return FaceForces{scaled(add(strains.incident, strains.reflected), -incident_bar.modulus_Pa * incident_bar.area_m2),
                    scaled(strains.transmitted, -transmission_bar.modulus_Pa * transmission_bar.area_m2)};
}

Equilibrium dynamic_equilibrium(const Signal& force_a_N, const Signal& force_b_N, double tolerance,
                                double start_fraction) {
  check(force_a_N, "force_a_N");
  check(force_b_N, "force_b_N");
  Equilibrium eq;
  eq.tolerance = tolerance;
  const std::size_t p = peak_index(force_b_N);
  const double peak = force_b_N.values[p];
  require_positive(peak, "peak of force_b_N");
  eq.window_start_s = rise_start_time(force_b_N, start_fraction);
  eq.window_end_s = force_b_N.time(p);
  double worst = 0.0;
  for (std::size_t i = 0; i <= p; ++i) {
    const double t = force_b_N.time(i);
    if (t < eq.window_start_s) continue;
    worst = std::max(worst, std::abs(value_at(force_a_N, t) - force_b_N.values[i]));
  }
  eq.measure = worst / peak;
  eq.pass = eq.measure <= tolerance;
  return eq;
}

BrazilianResult analyse_brazilian(const Signal& load_N, const BrazilianSpecimen& specimen,
                                  const BrazilianOptions& options) {
  check(load_N, "load_N");
  require_positive(specimen.diameter_m, "specimen.diameter_m");
  require_positive(specimen.thickness_m, "specimen.thickness_m");
  require_positive(specimen.modulus_Pa, "specimen.modulus_Pa");
  if (!(options.fit_low_fraction < options.fit_high_fraction)) {
    throw std::invalid_argument("analysis: fit_low_fraction must be < fit_high_fraction");
  }
  BrazilianResult r;
  // Eq. 4 with Eq. 5b: sigma_t = 2 P / (pi D t).
  r.tensile_stress_Pa = scaled(load_N, 2.0 / (std::numbers::pi * specimen.diameter_m * specimen.thickness_m));
  const Signal& sigma = r.tensile_stress_Pa;
  const std::size_t p = peak_index(sigma);
  r.tensile_strength_Pa = sigma.values[p];
  require_positive(r.tensile_strength_Pa, "peak of the Brazilian load");
  r.peak_time_s = sigma.time(p);

  // Method 1 (Eqs. 6-7). sigma_t is proportional to P = E A eps_T, so the start and peak of the
  // transmitted wave are those of sigma_t.
  r.start_time_s = rise_start_time(sigma, options.start_fraction);
  r.tau_prime_s = r.peak_time_s - r.start_time_s;
  require_positive(r.tau_prime_s, "tau' (peak time - start time)");
  r.strain_rate_1_per_s = r.tensile_strength_Pa / r.tau_prime_s / specimen.modulus_Pa;

  // Method 2: least-squares slope of sigma_t over the samples between the last upward crossings of
  // the low and high fractions before the peak.
  r.fit_start_s = rise_start_time(sigma, options.fit_low_fraction);
  r.fit_end_s = rise_start_time(sigma, options.fit_high_fraction);
  const auto first =
      static_cast<std::size_t>(std::max(0.0, std::ceil((r.fit_start_s - sigma.t0_s) / sigma.dt_s - 1e-9)));
  const auto last = static_cast<std::size_t>(std::max(0.0, std::floor((r.fit_end_s - sigma.t0_s) / sigma.dt_s + 1e-9)));
  if (last <= first || last > p) {
    throw std::invalid_argument(
        "analysis: the Brazilian fit window (fit_low_fraction..fit_high_fraction of the peak) holds "
        "fewer than 2 samples; sample the signal more finely");
  }
  r.fit_samples = last - first + 1;
  r.loading_rate_Pa_s = fitted_slope(sigma, first, last);
  r.strain_rate_2_per_s = r.loading_rate_Pa_s / specimen.modulus_Pa;

  // Method 3 (Eqs. 8b-11): at the centre sigma_y = sigma_t, sigma_z = -3 sigma_t, sigma_x = 0, so
  // eps_y = (sigma_y - nu sigma_z) / E_s = (1 + 3 nu) sigma_t / E_s; its rate uses the same slope.
  r.strain_rate_3_per_s = (1.0 + 3.0 * specimen.poisson) * r.loading_rate_Pa_s / specimen.modulus_Pa;
  return r;
}

CompressionResult analyse_compression(const Signal& load_N, const Signal& reflected_face_strain,
                                      double bar_wave_speed_m_s, const CompressionSpecimen& specimen,
                                      double start_fraction) {
  check(load_N, "load_N");
  check(reflected_face_strain, "reflected_face_strain");
  require_positive(bar_wave_speed_m_s, "bar_wave_speed_m_s");
  require_positive(specimen.diameter_m, "specimen.diameter_m");
  require_positive(specimen.length_m, "specimen.length_m");
  CompressionResult r;
  const double area = std::numbers::pi * specimen.diameter_m * specimen.diameter_m / 4.0;
  r.stress_Pa = scaled(load_N, 1.0 / area);
  r.strain_rate_1_per_s = scaled(reflected_face_strain, 2.0 * bar_wave_speed_m_s / specimen.length_m);
  const std::size_t p = peak_index(r.stress_Pa);
  r.strength_Pa = r.stress_Pa.values[p];
  require_positive(r.strength_Pa, "peak of the compression load");
  r.peak_time_s = r.stress_Pa.time(p);
  r.start_time_s = rise_start_time(r.stress_Pa, start_fraction);
  r.strain_rate_at_peak_1_per_s = value_at(r.strain_rate_1_per_s, r.peak_time_s);
  double sum = 0.0;
  std::size_t count = 0;
  for (std::size_t i = 0; i <= p; ++i) {
    const double t = r.stress_Pa.time(i);
    if (t < r.start_time_s) continue;
    sum += value_at(r.strain_rate_1_per_s, t);
    ++count;
  }
  r.mean_strain_rate_1_per_s = count > 0 ? sum / static_cast<double>(count) : 0.0;
  return r;
}

double dynamic_increase_factor(double dynamic_strength_Pa, double static_strength_Pa) {
  require_positive(static_strength_Pa, "static_strength_Pa");
  if (!std::isfinite(dynamic_strength_Pa)) {
    throw std::invalid_argument("analysis: dynamic_strength_Pa must be finite");
  }
  return dynamic_strength_Pa / static_strength_Pa;
}

}  // namespace shpb::solver
