// wave.hpp: incident waves, the stress history applied at the free end of the incident bar
// (docs/scenes.md, paper Fig. 13).
//
// Owns: the wave shapes (half-sine, trapezoid, measured pulse), their evaluation, the CSV loader of a
// measured pulse and the named presets wave1..wave3 of the paper.
//
// Invariants: a wave is zero before t = 0 (measured: before its first sample) and after duration();
// a measured pulse has >= 2 samples, strictly increasing finite times and finite stresses.
//
// Units and signs: SI (s, Pa) inside; the CSV file is in us and MPa (its header says so). Stress is
// positive in compression, the sign of the paper's incident waves; the bar applies it at node 0 as
// the force +stress * A (see bar.hpp), which launches a compressive pulse in +x.
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <variant>
#include <vector>

namespace shpb::solver {

// sigma(t) = A sin(pi t / T) on [0, T].
struct HalfSine {
  double amplitude_Pa = 0.0;
  double duration_s = 0.0;
};

// Linear rise on [0, r], plateau A on [r, r + p], linear fall to zero on [r + p, r + p + f].
struct Trapezoid {
  double amplitude_Pa = 0.0;
  double rise_s = 0.0;
  double plateau_s = 0.0;
  double fall_s = 0.0;
};

// The shapes' values where a scene gives a shape without them (and the bars' own default pulse).
inline constexpr HalfSine kDefaultHalfSine{100e6, 100e-6};
inline constexpr Trapezoid kDefaultTrapezoid{100e6, 50e-6, 50e-6, 50e-6};

// Linear interpolation between samples; zero outside [times_s.front(), times_s.back()].
struct Measured {
  std::vector<double> times_s;
  std::vector<double> stresses_Pa;
};

using Wave = std::variant<HalfSine, Trapezoid, Measured>;

// Stress (Pa, compression > 0) at time t (s) after the start of loading; zero outside the support.
double stress_at(const Wave& wave, double t);

// Time (s) after which the wave is zero for good: T, r + p + f, or the last sample time.
double duration(const Wave& wave);

// Throws std::invalid_argument naming the field if the wave is malformed (non-finite or negative
// times and amplitudes, zero total duration, too few or non-increasing samples).
void validate(const Wave& wave);

// Longest incident wave whose incident and reflected parts do not overlap at a gauge `gauge_to_end_m`
// from the specimen: the reflected front returns to the gauge 2 L / c after the incident front passed
// it, so the incident wave must end before then. Paper Table 5: 2 * 0.930 / 4970 = 374.2 us.
double max_separable_duration(double gauge_to_end_m, double wave_speed_m_s);

// Bounds of a measured pulse, from a file or inline in a scene (docs/scenes.md): a
// digitised pulse of 400 us at 100 MS/s has 40,000 samples.
constexpr std::size_t kMaxWaveSamples = 50000;
constexpr std::size_t kMaxWaveFileBytes = 2 * 1024 * 1024;

// Reads a measured pulse. Format: optional header line exactly `time_us,stress_MPa` (no header means
// the same columns and units), '#' comment lines and blank lines ignored, two numeric columns per row.
// Throws std::invalid_argument with "<path>: line N: <what>" for: a missing file, one that is not a
// regular file or is over kMaxWaveFileBytes, wrong column count, non-numeric field, non-finite value,
// non-increasing time, fewer than 2 or more than kMaxWaveSamples rows. The messages give line and
// column, never the file's text. `samples_us_MPa`, when given, receives the rows as written.
Measured load_wave_csv(const std::string& path, std::vector<std::array<double, 2>>* samples_us_MPa = nullptr);
// The same checks on rows given as (time_us, stress_MPa); throws std::invalid_argument naming the
// sample index.
Measured measured_from_samples(const std::vector<std::array<double, 2>>& samples_us_MPa);

// The paper's incident waves of Fig. 13 as trapezoids ("wave1", "wave2", "wave3"). Throws
// std::invalid_argument naming the unknown name and the valid ones.
Wave preset_wave(const std::string& name);
std::vector<std::string> preset_names();

}  // namespace shpb::solver
