// solver/io/result_keys: the keys of result.json that more than one place writes or reads: the
// solver's writers (scenes/bar_rig.cpp, scenes/platen_rig.cpp, io/run_output.cpp), the schema that
// tells the runner where its slots are (api/solver_ops.cpp; runner/result_schema.hpp), the readers
// (records, figures, convergence) and the test fakes. Each key carries its unit. Header-only: the
// runner and the tests read it without linking the solver.
#pragma once

namespace shpb::solver::result_keys {

// SHPB kinds (scenes/bar_rig.hpp add_bar_results).
inline constexpr const char* kDynamicStrength = "dynamic_strength_MPa";
inline constexpr const char* kStrainRate1 = "strain_rate_1_per_s";
inline constexpr const char* kStrainRate2 = "strain_rate_2_per_s";
inline constexpr const char* kStrainRate3 = "strain_rate_3_per_s";
inline constexpr const char* kLoadingRate = "loading_rate_GPa_per_s";
inline constexpr const char* kEquilibriumError = "equilibrium_error";
inline constexpr const char* kEquilibriumOk = "equilibrium_ok";
// Whether the DIF is only a lower bound (the specimen had not failed when the load stopped rising),
// and why (scenes/bar_rig.cpp).
inline constexpr const char* kDifIsLowerBound = "dif_is_lower_bound";
inline constexpr const char* kDifBoundReason = "dif_bound_reason";
// With a static reference (io/run_output.cpp): the DIF's denominator and the DIF.
inline constexpr const char* kStaticStrength = "static_strength_MPa";
inline constexpr const char* kDif = "DIF";

// Record-driven runs (run_scene.cpp, from records/record_analysis.cpp's comparison): the RMS of the
// simulated minus the recorded transmitted bar strain over the comparison window, on the record's
// time base, over the recorded transmitted peak's magnitude (dimensionless).
inline constexpr const char* kRecordTransmittedRms = "record_transmitted_rms";

// Static kinds (scenes/platen_rig.cpp): the peak stress is the static strength of a reference run.
inline constexpr const char* kPeakStress = "peak_stress_MPa";

// Every run (io/run_output.cpp).
inline constexpr const char* kWallTime = "wall_s";
inline constexpr const char* kEnergyError = "energy_error";

}  // namespace shpb::solver::result_keys
