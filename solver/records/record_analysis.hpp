// record_analysis.hpp: the project's SHPB analysis (analysis.hpp) on measured waves, with the lab
// definitions as options, and the comparison of a record-driven run with its record.
//
// Options (each named in the output):
//  - stress: "back" (1-wave: F_b = E A eps_T, the paper's Eq. 5b and the model's default), "front"
//    (2-wave: F_a = E A (eps_I + eps_R)) or "mean" (3-wave: (F_a + F_b) / 2, the paper's Eq. 5a and
//    the ISRM suggested method's P(t)).
//  - strain_rate (compression): "reflected" (1-wave: 2 c eps_R / L_s) or "three_wave"
//    (c (eps_R - eps_I + eps_T) / L_s); rate 1 is its value at the stress peak, rate 2 its mean over
//    the loading phase (2 % of the peak to the peak), rate 3 (strength / rise time) / E_s.
//    Brazilian: the paper's three methods (analysis.hpp), whatever this option says.
//  - loading_rate: "rise" (strength / rise time, the model's compression default) or "linear_fit"
//    (least-squares slope over 30-70 % of the peak on the rise, the ISRM's "slope of the pre-peak
//    linear portion"; the Brazilian default, method 2).
//  - strain at failure (compression): the integral of the chosen strain rate from the start of the
//    loading phase to the stress peak.
//  - the rise strain rate (rise_from, rise_to; 0.5 and 1 by default): the mean of the chosen strain
//    rate from rise_from x the peak stress on the rise to rise_to x the peak (1: the peak), the rate
//    many labs publish; Brazilian: the stress's rise over that window / its duration / E_s.
//  - window_end_s: the waves after it are not analysed (the end of the loading pulse for a record:
//    unloading and end reflections give no peak).
// Defaults are the model's own analysis, so a simulation and its record give the same numbers.
//
// Units: SI inside; the JSON fields carry units in their names (as result.json).
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "solver/records/lab_record.hpp"

namespace shpb::solver::records {

// The ISRM suggested method's choices (Zhou et al. 2012): 3-wave stress, 3-wave strain rate, the
// loading rate from the pre-peak linear portion.
AnalysisOptions isrm_options();

struct WaveAnalysis {
  Signal stress_Pa;  // specimen stress (compression > 0, or the Brazilian sigma_t)
  double strength_Pa = 0, peak_time_s = 0, start_time_s = 0;
  double strain_rate[3] = {0, 0, 0};
  double loading_rate_Pa_s = 0;
  double rise_strain_rate = 0;  // the mean strain rate over options.rise_from .. rise_to of the rise
  std::pair<double, double> rise_window_s{0, 0};
  double strain_at_failure = std::numeric_limits<double>::quiet_NaN();
  Equilibrium equilibrium;
  nlohmann::json fields;  // the numbers and the named definitions, as `shpb record analyse` prints
};

// Analyses face strains of bars `bars` on specimen `specimen`. Throws std::invalid_argument for an
// unknown option or waves the analysis cannot use (no positive load peak).
WaveAnalysis analyse_waves(const FaceStrains& faces, const BarsSpec& bars, const SpecimenSpecRecord& specimen,
                           const AnalysisOptions& options = {});

// The comparison of a run driven by the record `record_json` with it: reflected and transmitted
// strains and specimen stress over the comparison window (the pulse's t = 0 at face a to its end),
// simulated against measured (RMS difference, peak and time of peak of each), and strength and
// strain rates both ways, both analysed in the definitions record.json names (chosen at import). `simulated` are the run's face strains and stress, on the run's clock
// shifted so that t = 0 is the pulse's t = 0 at face a. Writes `figure` (SVG) when not empty.
struct SimulatedWaves {
  Signal incident, reflected, transmitted, stress;
  double run_clock_offset_s = 0;  // the run's time of this clock's t = 0
  double strength_Pa = 0, strain_rate[3] = {0, 0, 0};
  double peak_time_s = 0;            // the run's own peak time (result.json's), on the same clock
  double particle_window_end_s = 0;  // on the same clock
};
nlohmann::json compare_with_record(const SimulatedWaves& sim, const std::filesystem::path& record_json,
                                   const std::filesystem::path& figure);

}  // namespace shpb::solver::records
