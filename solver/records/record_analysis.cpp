// The analysis of measured waves and the record comparison (record_analysis.hpp).
#include "solver/records/record_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace shpb::solver::records {

using nlohmann::json;

namespace {

// Least-squares slope of s over the samples in [t_a, t_b].
double slope_between(const Signal& s, double ta, double tb) {
  double n = 0, st = 0, sy = 0;
  for (std::size_t i = 0; i < s.size(); ++i)
    if (s.time(i) >= ta && s.time(i) <= tb) {
      n += 1;
      st += s.time(i);
      sy += s.values[i];
    }
  if (n < 2) throw std::invalid_argument("analysis: the 30-70 % window holds fewer than 2 samples");
  st /= n;
  sy /= n;
  double num = 0, den = 0;
  for (std::size_t i = 0; i < s.size(); ++i)
    if (s.time(i) >= ta && s.time(i) <= tb) {
      num += (s.time(i) - st) * (s.values[i] - sy);
      den += (s.time(i) - st) * (s.time(i) - st);
    }
  return num / den;
}

// The extreme value (largest |x|, with its sign) of s over [ta, tb] and its time.
std::pair<double, double> extreme(const Signal& s, double ta, double tb) {
  double best = 0.0, when = ta;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double t = s.time(i);
    if (t < ta || t > tb) continue;
    if (std::abs(s.values[i]) > std::abs(best)) {
      best = s.values[i];
      when = t;
    }
  }
  return {best, when};
}

}  // namespace

AnalysisOptions isrm_options() {
  AnalysisOptions o;
  o.definitions = "isrm";
  o.stress = "mean";
  o.strain_rate = "three_wave";
  o.loading_rate = "linear_fit";
  return o;
}

namespace {

// s up to time `end` (the samples after it dropped).
Signal up_to(const Signal& s, double end) {
  if (!(end < s.end_time())) return s;
  Signal out = s;
  const double k = std::floor((end - s.t0_s) / s.dt_s);
  out.values.resize(static_cast<std::size_t>(std::max(1.0, k + 1)));
  return out;
}

// The mean of `rate` over [ta, tb] (trapezoids on rate's own step; exact for a linear rate).
double mean_over(const Signal& rate, double ta, double tb) {
  if (!(tb > ta)) return value_at(rate, ta);
  const auto steps = static_cast<std::size_t>(std::max(2.0, std::ceil((tb - ta) / rate.dt_s)));
  const double h = (tb - ta) / static_cast<double>(steps);
  double sum = 0.0;
  for (std::size_t i = 0; i < steps; ++i)
    sum += 0.5 * h * (value_at(rate, ta + double(i) * h) + value_at(rate, ta + double(i + 1) * h));
  return sum / (tb - ta);
}

std::string percent(double f) {
  std::ostringstream o;
  o << f * 100 << " %";
  return o.str();
}

}  // namespace

WaveAnalysis analyse_waves(const FaceStrains& faces, const BarsSpec& bars, const SpecimenSpecRecord& sp,
                           const AnalysisOptions& o) {
  for (const auto& [value, allowed] : {std::pair{o.stress, std::vector<std::string>{"back", "front", "mean"}},
                                       std::pair{o.strain_rate, std::vector<std::string>{"reflected", "three_wave"}},
                                       std::pair{o.loading_rate, std::vector<std::string>{"", "rise", "linear_fit"}}})
    if (std::find(allowed.begin(), allowed.end(), value) == allowed.end())
      throw std::invalid_argument("analysis: unknown option '" + escaped_prefix(value) + "'");
  if (!(o.rise_from > 0.0 && o.rise_from < o.rise_to && o.rise_to <= 1.0))
    throw std::invalid_argument("analysis: the rise rate's fractions " + detail::num(o.rise_from) + " to " +
                                detail::num(o.rise_to) +
                                " (--rate-rise-from, --rate-rise-to or /analysis/rate_rise_*): "
                                "expected 0 < from < to <= 1");
  WaveAnalysis w;
  const BarSection section{bars.modulus_Pa, bars.area()};
  // The loading window only: after the pulse come unloading and the bars' end reflections.
  const FaceStrains f{up_to(faces.incident, o.window_end_s), up_to(faces.reflected, o.window_end_s),
                      up_to(faces.transmitted, o.window_end_s)};
  const FaceForces forces = face_forces(f, section, section);
  w.equilibrium = dynamic_equilibrium(forces.force_a_N, forces.force_b_N, o.equilibrium_tolerance);
  const Signal load = o.stress == "back"    ? forces.force_b_N
                      : o.stress == "front" ? forces.force_a_N
                                            : scaled(add(forces.force_a_N, forces.force_b_N), 0.5);
  const char* stress_name = o.stress == "back"    ? "1-wave: back face, F_b = E A eps_T"
                            : o.stress == "front" ? "2-wave: front face, F_a = E A (eps_I + eps_R)"
                                                  : "3-wave: mean of the faces, (F_a + F_b) / 2";
  const double c = bars.wave_speed();
  json& j = w.fields;
  std::string loading = o.loading_rate;
  // The rise rate's window: from rise_from x the peak stress on the rise to rise_to x the peak.
  const auto rise_window = [&](const Signal& stress, double peak_time) {
    const double ta = rise_start_time(stress, o.rise_from);
    const double tb = o.rise_to >= 1.0 ? peak_time : rise_start_time(stress, o.rise_to);
    return std::pair{ta, tb};
  };
  const std::string rise_part = "from " + percent(o.rise_from) + " of the peak stress (on the rise) to " +
                                (o.rise_to >= 1.0 ? std::string("the peak") : percent(o.rise_to) + " of the peak");
  if (sp.type == "brazilian") {
    if (loading.empty()) loading = "linear_fit";
    const BrazilianResult r =
        analyse_brazilian(load, BrazilianSpecimen{sp.diameter_m, sp.length_m, sp.modulus_Pa, sp.poisson});
    w.stress_Pa = r.tensile_stress_Pa;
    w.strength_Pa = r.tensile_strength_Pa;
    w.peak_time_s = r.peak_time_s;
    w.start_time_s = r.start_time_s;
    w.loading_rate_Pa_s = loading == "rise" ? r.tensile_strength_Pa / r.tau_prime_s : r.loading_rate_Pa_s;
    w.strain_rate[0] = r.strain_rate_1_per_s;
    w.strain_rate[1] = r.strain_rate_2_per_s;
    w.strain_rate[2] = r.strain_rate_3_per_s;
    j["tau_prime_us"] = r.tau_prime_s * 1e6;
    const auto [ta, tb] = rise_window(r.tensile_stress_Pa, r.peak_time_s);
    w.rise_strain_rate =
        tb > ta ? (value_at(r.tensile_stress_Pa, tb) - value_at(r.tensile_stress_Pa, ta)) / (tb - ta) / sp.modulus_Pa
                : 0.0;
    w.rise_window_s = {ta, tb};
    j["definitions"] = {{"stress", std::string(stress_name) + "; sigma_t = 2 P / (pi D t) (Eq. 4)"},
                        {"strain_rate_1", "sigma_max / tau' / E_s (Eqs. 6-7)"},
                        {"strain_rate_2", "slope of sigma_t over 30-70 % of the peak / E_s"},
                        {"strain_rate_3", "(1 + 3 nu) slope / E_s (Eq. 11)"},
                        {"strain_rate_rise", "(sigma_t(t_b) - sigma_t(t_a)) / (t_b - t_a) / E_s, " + rise_part}};
  } else {
    // The 3-wave rate c (eps_R - eps_I + eps_T) / L_s is analyse_compression's 2 c x / L_s of
    // x = (eps_R - eps_I + eps_T) / 2.
    const Signal rate_strain = o.strain_rate == "reflected"
                                   ? f.reflected
                                   : scaled(add(add(f.reflected, scaled(f.incident, -1.0)), f.transmitted), 0.5);
    const CompressionResult r =
        analyse_compression(load, rate_strain, c, CompressionSpecimen{sp.diameter_m, sp.length_m});
    if (loading.empty()) loading = "rise";
    w.stress_Pa = r.stress_Pa;
    w.strength_Pa = r.strength_Pa;
    w.peak_time_s = r.peak_time_s;
    w.start_time_s = r.start_time_s;
    w.loading_rate_Pa_s =
        loading == "rise"
            ? (r.peak_time_s > r.start_time_s ? r.strength_Pa / (r.peak_time_s - r.start_time_s) : 0.0)
            : slope_between(r.stress_Pa, rise_start_time(r.stress_Pa, 0.3), rise_start_time(r.stress_Pa, 0.7));
    w.strain_rate[0] = r.strain_rate_at_peak_1_per_s;
    w.strain_rate[1] = r.mean_strain_rate_1_per_s;
    w.strain_rate[2] = w.loading_rate_Pa_s / sp.modulus_Pa;
    const auto [ta, tb] = rise_window(r.stress_Pa, r.peak_time_s);
    w.rise_strain_rate = mean_over(r.strain_rate_1_per_s, ta, tb);
    w.rise_window_s = {ta, tb};
    // Strain at failure: trapezoid integral of the rate from the start of loading to the peak.
    double strain = 0.0;
    const double h = r.strain_rate_1_per_s.dt_s;
    for (double t = r.start_time_s; t + h <= r.peak_time_s + 1e-15; t += h)
      strain += 0.5 * h * (value_at(r.strain_rate_1_per_s, t) + value_at(r.strain_rate_1_per_s, t + h));
    w.strain_at_failure = strain;
    j["strain_at_failure"] = strain;
    const std::string rate_name =
        o.strain_rate == "reflected" ? "1-wave: 2 c eps_R / L_s" : "3-wave: c (eps_R - eps_I + eps_T) / L_s";
    j["definitions"] = {
        {"stress", std::string(stress_name) + "; sigma = P / A_s"},
        {"strain_rate_1", rate_name + " at the stress peak"},
        {"strain_rate_2", rate_name + ", mean over the loading phase (2 % of the peak to the peak)"},
        {"strain_rate_3", "loading rate / E_s"},
        {"strain_rate_rise", rate_name + ", mean " + rise_part},
        {"strain_at_failure", "integral of the strain rate (" + rate_name + ") from the start of loading to the peak"}};
  }
  j["definitions"]["loading_rate"] = loading == "rise" ? "strength / rise time (2 % of the peak to the peak)"
                                                       : "least-squares slope of the stress over 30-70 % of the peak";
  j["options"] = {{"definitions", o.definitions},  {"stress", o.stress},
                  {"strain_rate", o.strain_rate},  {"loading_rate", loading},
                  {"rate_rise_from", o.rise_from}, {"rate_rise_to", o.rise_to}};
  j["strain_rate_rise_per_s"] = w.rise_strain_rate;
  j["rise_window_us"] = {w.rise_window_s.first * 1e6, w.rise_window_s.second * 1e6};
  if (std::isfinite(o.window_end_s)) j["analysis_window_end_us"] = o.window_end_s * 1e6;
  j["dynamic_strength_MPa"] = w.strength_Pa / 1e6;
  j["strain_rate_1_per_s"] = w.strain_rate[0];
  j["strain_rate_2_per_s"] = w.strain_rate[1];
  j["strain_rate_3_per_s"] = w.strain_rate[2];
  j["loading_rate_GPa_per_s"] = w.loading_rate_Pa_s / 1e9;
  j["peak_time_us"] = w.peak_time_s * 1e6;
  j["equilibrium_error"] = w.equilibrium.measure;
  j["equilibrium_ok"] = w.equilibrium.pass;
  return w;
}

namespace {

// RMS of a - b over [ta, tb] on a's grid, and the RMS of b there.
std::pair<double, double> rms_difference(const Signal& a, const Signal& b, double ta, double tb) {
  double d2 = 0, b2 = 0, n = 0;
  for (double t = ta; t <= tb; t += a.dt_s) {
    const double x = value_at(a, t), y = value_at(b, t);
    d2 += (x - y) * (x - y);
    b2 += y * y;
    n += 1;
  }
  return n > 0 ? std::pair{std::sqrt(d2 / n), std::sqrt(b2 / n)} : std::pair{0.0, 0.0};
}

json wave_comparison(const Signal& sim, const Signal& meas, double ta, double tb, double scale, const char* unit) {
  const auto [rms, ref] = rms_difference(sim, meas, ta, tb);
  const auto [sp, st] = extreme(sim, ta, tb);
  const auto [mp, mt] = extreme(meas, ta, tb);
  return {{std::string("rms_difference_") + unit, rms * scale},
          {"rms_relative", ref > 0 ? rms / ref : 0.0},
          {"simulated", {{std::string("peak_") + unit, sp * scale}, {"peak_time_us", st * 1e6}}},
          {"measured", {{std::string("peak_") + unit, mp * scale}, {"peak_time_us", mt * 1e6}}}};
}

// A plain SVG of one panel per quantity, simulated (solid) over measured (dashed).
struct Panel {
  std::string title, unit;
  std::vector<std::pair<const Signal*, const Signal*>> series;  // (simulated, measured)
  std::vector<std::string> names;
  double scale;
};

std::string svg_text(const std::string& s) {
  std::string out;
  for (char ch : s) {
    if (ch == '<') out += "&lt;";
    else if (ch == '>') out += "&gt;";
    else if (ch == '&') out += "&amp;";
    else if (static_cast<unsigned char>(ch) >= 0x20) out += ch;
  }
  return out;
}

void write_svg(const std::filesystem::path& file, const std::vector<Panel>& panels, double ta, double tb) {
  const double W = 640, H = 260, left = 70, right = 20, top = 30, bottom = 40;
  std::ostringstream o;
  o << std::setprecision(5);
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H * double(panels.size())
    << "\" font-family=\"DejaVu Sans, sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" "
       "fill=\"white\"/>\n";
  const char* colours[] = {"#1f77b4", "#d62728", "#2ca02c"};
  for (std::size_t p = 0; p < panels.size(); ++p) {
    const Panel& panel = panels[p];
    const double y0 = H * double(p);
    double lo = 0, hi = 0;
    for (const auto& [a, b] : panel.series)
      for (const Signal* s : {a, b})
        for (std::size_t i = 0; i < s->size(); ++i)
          if (s->time(i) >= ta && s->time(i) <= tb) {
            lo = std::min(lo, s->values[i] * panel.scale);
            hi = std::max(hi, s->values[i] * panel.scale);
          }
    if (hi - lo <= 0) hi = lo + 1;
    const auto X = [&](double t) { return left + (t - ta) / (tb - ta) * (W - left - right); };
    const auto Y = [&](double v) { return y0 + top + (hi - v) / (hi - lo) * (H - top - bottom); };
    o << "<rect x=\"" << left << "\" y=\"" << y0 + top << "\" width=\"" << W - left - right << "\" height=\""
      << H - top - bottom << "\" fill=\"none\" stroke=\"black\"/>\n";
    o << "<text x=\"" << left << "\" y=\"" << y0 + 18 << "\">" << svg_text(panel.title) << "</text>\n";
    o << "<text x=\"" << 4 << "\" y=\"" << Y(hi) + 4 << "\">" << hi << "</text><text x=\"4\" y=\"" << Y(lo) << "\">"
      << lo << "</text><text x=\"4\" y=\"" << Y(0.5 * (lo + hi)) << "\">" << svg_text(panel.unit) << "</text>\n";
    o << "<text x=\"" << left << "\" y=\"" << y0 + H - 12 << "\">" << ta * 1e6 << "</text><text x=\"" << W - right - 40
      << "\" y=\"" << y0 + H - 12 << "\">" << tb * 1e6 << "</text><text x=\"" << W / 2 - 60 << "\" y=\"" << y0 + H - 12
      << "\">time from the pulse at face a (us)</text>\n";
    for (std::size_t k = 0; k < panel.series.size(); ++k) {
      for (int which = 0; which < 2; ++which) {
        const Signal& s = which == 0 ? *panel.series[k].first : *panel.series[k].second;
        o << "<polyline fill=\"none\" stroke=\"" << colours[k % 3] << "\" stroke-width=\"1.2\""
          << (which == 1 ? " stroke-dasharray=\"5,3\"" : "") << " points=\"";
        const std::size_t stride = std::max<std::size_t>(1, s.size() / 2000);
        for (std::size_t i = 0; i < s.size(); i += stride)
          if (s.time(i) >= ta && s.time(i) <= tb) o << X(s.time(i)) << "," << Y(s.values[i] * panel.scale) << " ";
        o << "\"/>\n";
      }
      o << "<text x=\"" << W - right - 330 << "\" y=\"" << y0 + top + 14 + 13 * double(k) << "\" fill=\""
        << colours[k % 3] << "\">" << svg_text(panel.names[k]) << ": simulated solid, measured dashed</text>\n";
    }
  }
  o << "</svg>\n";
  std::ofstream out(file);
  out << o.str();
  if (!out) throw std::runtime_error("cannot write " + file.string());
}

}  // namespace

json compare_with_record(const SimulatedWaves& sim, const std::filesystem::path& record_json,
                         const std::filesystem::path& figure) {
  const StoredRecord rec = load_stored_record(record_json);
  // Both sides in the definitions chosen at import (record.json "analysis"), on the same window.
  const WaveAnalysis meas = analyse_waves(rec.faces, rec.bars, rec.specimen, rec.options);
  const WaveAnalysis simulated =
      analyse_waves(FaceStrains{sim.incident, sim.reflected, sim.transmitted}, rec.bars, rec.specimen, rec.options);
  // The comparison window: the pulse's t = 0 at face a to the end of the pulse there.
  const double ta = 0.0;
  const double tb = std::min(rec.lead_s + rec.pulse_duration_s, rec.faces.reflected.end_time());
  if (sim.particle_window_end_s < tb)
    throw std::runtime_error("record comparison: the particle window ends at " +
                             std::to_string(sim.particle_window_end_s * 1e6) + " us, before the comparison window (" +
                             std::to_string(tb * 1e6) + " us)");
  json j;
  j["record"] = record_json.string();
  j["clock"] =
      "times from the pulse's t = 0 at face a (run_result's peak_time_us too); result.json's own times "
      "are on the run's clock, this plus run_clock_offset_us";
  j["run_clock_offset_us"] = sim.run_clock_offset_s * 1e6;
  j["window_us"] = {ta * 1e6, tb * 1e6};
  j["reflected"] = wave_comparison(sim.reflected, rec.faces.reflected, ta, tb, 1e6, "microstrain");
  j["transmitted"] = wave_comparison(sim.transmitted, rec.faces.transmitted, ta, tb, 1e6, "microstrain");
  {  // the fit's objective term: on the record's samples, relative to the recorded peak
    const double rms = rms_difference(rec.faces.transmitted, sim.transmitted, ta, tb).first;
    const double peak = std::abs(extreme(rec.faces.transmitted, ta, tb).first);
    // No recorded peak in the window (a dead gauge, a window off the wave): no measure at all, not
    // a perfect 0 that a fit would take for a match.
    j["transmitted"]["rms_over_measured_peak"] = peak > 0 ? json(rms / peak) : json();
  }
  j["specimen_stress"] = wave_comparison(simulated.stress_Pa, meas.stress_Pa, ta, tb, 1e-6, "MPa");
  j["definitions"] = meas.fields["definitions"];
  j["options"] = meas.fields["options"];
  j["dynamic_strength_MPa"] = {{"simulated", simulated.strength_Pa / 1e6}, {"measured", meas.strength_Pa / 1e6}};
  for (int k = 0; k < 3; ++k)
    j["strain_rate_" + std::to_string(k + 1) + "_per_s"] = {{"simulated", simulated.strain_rate[k]},
                                                            {"measured", meas.strain_rate[k]}};
  j["strain_rate_rise_per_s"] = {{"simulated", simulated.rise_strain_rate}, {"measured", meas.rise_strain_rate}};
  j["loading_rate_GPa_per_s"] = {{"simulated", simulated.loading_rate_Pa_s / 1e9},
                                 {"measured", meas.loading_rate_Pa_s / 1e9}};
  j["peak_time_us"] = {{"simulated", simulated.peak_time_s * 1e6}, {"measured", meas.peak_time_s * 1e6}};
  // The run's own analysis (the model's definitions, result.json), for reference.
  j["run_result"] = {{"dynamic_strength_MPa", sim.strength_Pa / 1e6},
                     {"strain_rate_1_per_s", sim.strain_rate[0]},
                     {"strain_rate_2_per_s", sim.strain_rate[1]},
                     {"strain_rate_3_per_s", sim.strain_rate[2]},
                     {"peak_time_us", sim.peak_time_s * 1e6}};
  j["measured_analysis"] = meas.fields;
  if (!figure.empty()) {
    write_svg(figure,
              {Panel{"bar waves at the faces",
                     "microstrain",
                     {{&sim.reflected, &rec.faces.reflected}, {&sim.transmitted, &rec.faces.transmitted}},
                     {"reflected", "transmitted"},
                     1e6},
               Panel{"specimen stress", "MPa", {{&simulated.stress_Pa, &meas.stress_Pa}}, {"stress"}, 1e-6}},
              ta, tb);
    j["figure"] = figure.filename().string();
  }
  return j;
}

}  // namespace shpb::solver::records
