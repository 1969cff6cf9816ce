// wave.cpp: evaluation, validation, CSV loading and presets of the incident waves (see wave.hpp).
#include "solver/bars/wave.hpp"

#include "solver/input_file.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <numbers>
#include <stdexcept>
#include <string_view>

namespace shpb::solver {

namespace {

// ---------------------------------------------------------------------------------------------
// PRESETS: the paper's three incident waves (Fig. 13, shown only as a figure, no numbers given).
// The shapes (rise, plateau, fall) are kept from a reading of the figure; each amplitude was found
// by a secant search on log(amplitude) so that the beta' = 0 Brazilian SHPB run with the
// calibrated micro-parameters gives Table 7's beta' = 0 strain rate by method (1): 12.3, 25.3 and
// 62.5 1/s (docs/scenes.md gives the search and the rates reached). Each must last
// less than 2 * 930 mm / c = 374 us (see max_separable_duration).
// ---------------------------------------------------------------------------------------------
struct PresetRow {
  const char* name;
  double amplitude_MPa;
  double rise_us;
  double plateau_us;
  double fall_us;
};
constexpr std::array<PresetRow, 3> kPresets{{
    {"wave1", 162.0, 120.0, 60.0, 60.0},
    {"wave2", 298.0, 100.0, 60.0, 60.0},
    {"wave3", 728.0, 60.0, 60.0, 60.0},
}};

struct StressVisitor {
  double t;
  double operator()(const HalfSine& w) const {
    if (t < 0.0 || t > w.duration_s || w.duration_s <= 0.0) return 0.0;
    return w.amplitude_Pa * std::sin(std::numbers::pi * t / w.duration_s);
  }
  double operator()(const Trapezoid& w) const {
    if (t < 0.0) return 0.0;
    if (t < w.rise_s) return w.amplitude_Pa * t / w.rise_s;
    const double fall_start = w.rise_s + w.plateau_s;
    if (t <= fall_start) return w.amplitude_Pa;
    const double end = fall_start + w.fall_s;
    if (t >= end) return 0.0;
    return w.amplitude_Pa * (end - t) / w.fall_s;
  }
  double operator()(const Measured& w) const {
    const auto& ts = w.times_s;
    if (ts.size() < 2 || t < ts.front() || t > ts.back()) return 0.0;
    // First sample strictly after t; interpolate on [i-1, i].
    auto it = std::upper_bound(ts.begin(), ts.end(), t);
    if (it == ts.end()) return w.stresses_Pa.back();
    const auto i = static_cast<std::size_t>(it - ts.begin());
    const double s = (t - ts[i - 1]) / (ts[i] - ts[i - 1]);
    return w.stresses_Pa[i - 1] + s * (w.stresses_Pa[i] - w.stresses_Pa[i - 1]);
  }
};

struct DurationVisitor {
  double operator()(const HalfSine& w) const { return w.duration_s; }
  double operator()(const Trapezoid& w) const { return w.rise_s + w.plateau_s + w.fall_s; }
  double operator()(const Measured& w) const { return w.times_s.empty() ? 0.0 : w.times_s.back(); }
};

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("wave: " + what);
}

bool finite_nonneg(double x) { return std::isfinite(x) && x >= 0.0; }

std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r\n");
  return s.substr(first, last - first + 1);
}

[[noreturn]] void csv_error(const std::string& path, std::size_t line, const std::string& what) {
  throw std::invalid_argument(path + ": line " + std::to_string(line) + ": " + what);
}

// The field's text is never quoted: the file may be anyone's (docs/scenes.md).
double parse_field(std::string_view field, const std::string& path, std::size_t line, const char* column) {
  const std::string text(trim(field));
  const std::string where = std::string("column ") + column;
  if (text.empty()) csv_error(path, line, where + ": empty");
  char* end = nullptr;
  errno = 0;
  const double value = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size()) csv_error(path, line, where + ": not a number");
  if (!std::isfinite(value) || errno == ERANGE) csv_error(path, line, where + ": not a finite number");
  return value;
}

}  // namespace

double stress_at(const Wave& wave, double t) { return std::visit(StressVisitor{t}, wave); }

double duration(const Wave& wave) { return std::visit(DurationVisitor{}, wave); }

void validate(const Wave& wave) {
  if (const auto* h = std::get_if<HalfSine>(&wave)) {
    require(std::isfinite(h->amplitude_Pa), "half_sine.amplitude_Pa must be finite");
    require(std::isfinite(h->duration_s) && h->duration_s > 0.0, "half_sine.duration_s must be finite and > 0");
  } else if (const auto* z = std::get_if<Trapezoid>(&wave)) {
    require(std::isfinite(z->amplitude_Pa), "trapezoid.amplitude_Pa must be finite");
    require(finite_nonneg(z->rise_s), "trapezoid.rise_s must be finite and >= 0");
    require(finite_nonneg(z->plateau_s), "trapezoid.plateau_s must be finite and >= 0");
    require(finite_nonneg(z->fall_s), "trapezoid.fall_s must be finite and >= 0");
    require(duration(wave) > 0.0, "trapezoid: rise_s + plateau_s + fall_s must be > 0");
  } else {
    const auto& m = std::get<Measured>(wave);
    require(m.times_s.size() == m.stresses_Pa.size(), "measured: times_s and stresses_Pa must have the same length");
    require(m.times_s.size() >= 2, "measured: needs at least 2 samples");
    for (std::size_t i = 0; i < m.times_s.size(); ++i) {
      require(std::isfinite(m.times_s[i]) && std::isfinite(m.stresses_Pa[i]),
              "measured: sample " + std::to_string(i) + " is not finite");
      require(i == 0 || m.times_s[i] > m.times_s[i - 1],
              "measured: times_s must increase strictly (sample " + std::to_string(i) + ")");
    }
  }
}

double max_separable_duration(double gauge_to_end_m, double wave_speed_m_s) {
  return 2.0 * gauge_to_end_m / wave_speed_m_s;
}

Measured load_wave_csv(const std::string& path, std::vector<std::array<double, 2>>* samples_us_MPa) {
  std::string text_all;
  try {
    text_all = read_input_file(path, kMaxWaveFileBytes);
  } catch (const InputFileError& e) {
    throw std::invalid_argument(e.what());
  }
  Measured out;
  std::vector<std::array<double, 2>> rows;
  std::size_t line = 0, previous_line = 0;
  bool seen_content = false;  // a header is accepted only as the first non-comment line
  std::size_t pos = 0;
  while (pos < text_all.size()) {
    std::size_t eol = text_all.find('\n', pos);
    if (eol == std::string::npos) eol = text_all.size();
    const std::string_view raw(text_all.data() + pos, eol - pos);
    pos = eol + 1;
    ++line;
    const std::string_view text = trim(raw);
    if (text.empty() || text.front() == '#') continue;
    if (!seen_content) {
      seen_content = true;
      if (text == "time_us,stress_MPa") continue;
    }
    const auto comma = text.find(',');
    if (comma == std::string_view::npos || text.find(',', comma + 1) != std::string_view::npos) {
      const auto columns = static_cast<std::size_t>(std::count(text.begin(), text.end(), ',')) + 1;
      csv_error(path, line, "expected 2 columns (time_us,stress_MPa), got " + std::to_string(columns));
    }
    if (rows.size() == kMaxWaveSamples)
      csv_error(path, line, "more than " + std::to_string(kMaxWaveSamples) + " data rows (the limit)");
    const double t_us = parse_field(text.substr(0, comma), path, line, "time_us");
    const double s_MPa = parse_field(text.substr(comma + 1), path, line, "stress_MPa");
    const double t_s = t_us * 1e-6;
    if (!out.times_s.empty() && !(t_s > out.times_s.back()))
      csv_error(path, line, "column time_us: not later than the time on line " + std::to_string(previous_line));
    previous_line = line;
    rows.push_back({t_us, s_MPa});
    out.times_s.push_back(t_s);
    out.stresses_Pa.push_back(s_MPa * 1e6);
  }
  if (out.times_s.size() < 2)
    csv_error(path, line, "needs at least 2 data rows, found " + std::to_string(out.times_s.size()));
  if (samples_us_MPa) *samples_us_MPa = std::move(rows);
  return out;
}

Measured measured_from_samples(const std::vector<std::array<double, 2>>& samples_us_MPa) {
  const std::size_t n = samples_us_MPa.size();
  if (n > kMaxWaveSamples)
    throw std::invalid_argument(std::to_string(n) + " samples: the limit is " + std::to_string(kMaxWaveSamples));
  if (n < 2) throw std::invalid_argument("needs at least 2 samples [time_us, stress_MPa], found " + std::to_string(n));
  Measured out;
  for (std::size_t i = 0; i < n; ++i) {
    const double t_s = samples_us_MPa[i][0] * 1e-6;  // the CSV reader's conversion, so both give the same bits
    if (!std::isfinite(t_s) || !std::isfinite(samples_us_MPa[i][1] * 1e6))
      throw std::invalid_argument("sample " + std::to_string(i) + ": not finite");
    if (i > 0 && !(t_s > out.times_s.back()))
      throw std::invalid_argument("sample " + std::to_string(i) + ": time_us not later than sample " +
                                  std::to_string(i - 1) + "'s");
    out.times_s.push_back(t_s);
    out.stresses_Pa.push_back(samples_us_MPa[i][1] * 1e6);
  }
  return out;
}

Wave preset_wave(const std::string& name) {
  for (const PresetRow& row : kPresets) {
    if (name == row.name) {
      return Trapezoid{row.amplitude_MPa * 1e6, row.rise_us * 1e-6, row.plateau_us * 1e-6, row.fall_us * 1e-6};
    }
  }
  std::string valid;
  for (const PresetRow& row : kPresets) valid += (valid.empty() ? "" : ", ") + std::string(row.name);
  throw std::invalid_argument("wave: unknown preset '" + name + "' (valid: " + valid + ")");
}

std::vector<std::string> preset_names() {
  std::vector<std::string> names;
  for (const PresetRow& row : kPresets) names.emplace_back(row.name);
  return names;
}

}  // namespace shpb::solver
