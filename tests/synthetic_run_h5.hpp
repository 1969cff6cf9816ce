// tests/synthetic_run_h5: a run.h5 of the current layout (solver/io/run_layout.hpp) with known, analytic signals,
// written with the HDF5 C library, for the figure tests and for the fake solver's `"h5": true` runs (so
// the web page's run figures are tested without the physics). What it holds, in SI units:
//   SHPB (shpb_brazilian, shpb_compression): gauges and waves from a 240 us trapezoid of strain 5e-4;
//     F_a, F_b rising linearly from 400 us to the peak at 450 us (F_b peak 20 kN), then falling;
//     /specimen/stress the same shape with peak `peak_MPa` at 450 us;
//   static: a linear /curve (E = peak / 3e-3, nu 0.2) up to the peak at strain 3e-3, then falling;
//   /cracks: `cracks` events on a ring of radius 4 mm in the specimen's face, every tenth one shear,
//     times 420-460 us.
// The result attribute holds `result` (merged over the analysis numbers the figures read).
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "solver/io/run_layout.hpp"

namespace shpb::testing {

struct SyntheticRun {
  std::string scene_type = "shpb_brazilian";
  nlohmann::json scene = nlohmann::json::object();   // the resolved scene attribute
  nlohmann::json result = nlohmann::json::object();  // merged into the default result
  int cracks = 40;
  double peak_MPa = 30.0;
  // The root attribute layout_version; nothing: none written (a file the readers refuse).
  std::optional<double> layout_version = shpb::solver::run_layout::kLayoutVersion;
};

// Writes the file; returns the result JSON stored in it.
nlohmann::json write_synthetic_run_h5(const std::filesystem::path& path, const SyntheticRun& run);

// A hostile run.h5: the synthetic SHPB run with one thing wrong.
enum class Hostile {
  huge_contiguous,    // /specimen/stress declares 2^33 doubles, none stored (a file of a few KB)
  huge_chunked,       // the same as a chunked dataset with no chunk written
  unstored,           // /specimen/stress declares 2^20 doubles (under the cap), a chunked dataset storing none
  nan_sample,         // /specimen/stress holds a NaN
  string_dataset,     // /gauges/time holds strings
  int_dataset,        // /faces/b/force holds 32-bit integers
  short_group,        // /faces/b/force is one row shorter than /faces/b/time
  cracks_over_count,  // /cracks holds more events than the result's broken bonds
  bad_mode,           // /cracks/mode holds a 7
  result_types,       // the result's equilibrium_ok is "yes"
};
void write_hostile_run_h5(const std::filesystem::path& path, Hostile what);

}  // namespace shpb::testing
