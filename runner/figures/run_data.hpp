// runner/figures/run_data: what the run figures read from one run's run.h5 (its layout, version and
// dataset paths: solver/io/run_layout.hpp, shared with the writer solver/io/run_output.cpp; docs/results.md
// "Outputs"), read here with the HDF5 C library, never the solver's code. SI units as stored (s, m, N, Pa);
// figures convert to us, mm, kN, MPa.
//
// `result` is the root attribute "result" (the result.json of the run). When the file lacks it, a
// result.json beside run.h5 is read instead; the figures need from it only the analysis numbers
// (tau_prime_us, fit_window_us, peak_time_us, dynamic_strength_MPa, equilibrium_error/_ok, E_GPa, nu,
// peak_stress_MPa), everything else comes from the datasets.
#pragma once

#include <array>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace shpb::runner::figures {

struct Cracks {
  std::vector<double> time;                 // s
  std::vector<std::array<double, 3>> position;  // m, the specimen's frame (centre at the origin)
  std::vector<int> mode;                    // 1 tension, 2 shear
};

struct RunData {
  std::filesystem::path h5_path;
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

// Reads `path` (a run.h5, or a folder holding one). Throws std::runtime_error naming the file and what
// is wrong (not HDF5, no scene_type, a layout_version other than run_layout::kLayoutVersion: the
// message names the version found and the one expected).
RunData read_run(const std::filesystem::path& path);

}  // namespace shpb::runner::figures
