// runner/figures/run_data: what the run figures read from one run's run.h5 (its layout, version and
// dataset paths: solver/io/run_layout.hpp, shared with the writer solver/io/run_output.cpp; docs/results.md
// "Outputs"), read here with the HDF5 C library, never the solver's code. SI units as stored (s, m, N, Pa);
// figures convert to us, mm, kN, MPa.
//
// `result` is the root attribute "result" (the result.json of the run). When the file lacks it, a
// result.json beside run.h5 is read instead; the figures need from it only the analysis numbers
// (tau_prime_us, fit_window_us, peak_time_us, dynamic_strength_MPa, equilibrium_error/_ok, E_GPa, nu,
// peak_stress_MPa, bonds_broken_tension/_shear), everything else comes from the datasets.
//
// The file is hostile input (a worker uploads it): nothing is drawn from it before all of it passed.
// Every dataset the figures read must be 64-bit floats, 1D (/cracks/position: M x 3), of at most
// kMaxSamples rows, stored in the file in full (layout version 1 writes contiguous, uncompressed
// datasets: a dataset declaring more than the file holds is refused before anything is allocated),
// as long as the other datasets of its group (/gauges/*, /waves/NAME/*, /faces/X/*, /specimen/*,
// /curve/*, /cracks/*), every value finite, /cracks/mode 1 or 2, and /cracks no longer than the
// bonds_broken_tension + bonds_broken_shear the result declares. All datasets together hold at most
// kMaxTotalSamples values; the scene and result attributes at most kMaxAttributeBytes each, and the
// result's analysis numbers have their types (numbers, a boolean, a [from, to] pair).
#pragma once

#include <array>
#include <filesystem>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace shpb::runner::figures {

struct Cracks {
  std::vector<double> time;                     // s
  std::vector<std::array<double, 3>> position;  // m, the specimen's frame (centre at the origin)
  std::vector<int> mode;                        // 1 tension, 2 shear
};

struct RunData {
  std::filesystem::path h5_path;
  std::string shown;       // what messages call the file (its path, or the name a server gives it)
  std::string scene_type;  // static_ucs, static_brazilian, shpb_brazilian, shpb_compression
  nlohmann::json scene;    // resolved
  nlohmann::json result;
  std::map<std::string, std::vector<double>> series;  // "/gauges/time" -> values (1D datasets)
  Cracks cracks;

  bool has(const std::string& name) const { return series.count(name) && !series.at(name).empty(); }
  // The dataset; throws std::runtime_error naming it and the file when absent.
  const std::vector<double>& at(const std::string& name) const;
  // A number of `result`, when present and finite.
  std::optional<double> number(const std::string& key) const;
};

// What read_run throws for a file that is not a readable run.h5 within those bounds (input, not a fault).
struct RunFileError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

inline constexpr std::size_t kMaxSamples = std::size_t(1) << 23;       // rows of one dataset
inline constexpr std::size_t kMaxTotalSamples = std::size_t(1) << 25;  // values of all datasets read
inline constexpr std::size_t kMaxAttributeBytes = std::size_t(16) << 20;

// Reads `path` (a run.h5, or a folder holding one). Throws std::runtime_error naming the file (as
// `shown_as` when given: a server names no path of its own to a client), the dataset or field, the value
// and what was expected (not HDF5, no scene_type, a layout_version other than run_layout::kLayoutVersion,
// a dataset too long, of the wrong type, NaN, ...).
RunData read_run(const std::filesystem::path& path, const std::string& shown_as = "");

}  // namespace shpb::runner::figures
