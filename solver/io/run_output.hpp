// result.json and run.h5 of one run (docs/results.md, "Outputs", documents both layouts; the result keys
// read elsewhere are named in io/result_keys.hpp, run.h5's paths and layout_version in io/run_layout.hpp).
//
// run.h5 layout version 1 (units in each dataset's "units" attribute):
//   /                      attrs layout_version, solver_version, scene_type, scene (resolved JSON)
//   /cracks/time, /cracks/position (M x 3), /cracks/mode (1 tension, 2 shear)
//   static scenes:  /curve/{time, displacement, force, stress, strain, lateral_strain}
//   SHPB scenes:    /gauges/{time, incident_strain, transmission_strain, face_a_force, face_b_force}
//                   /waves/{incident,reflected,transmitted}/{time, strain}   (shifted to the faces)
//                   /faces/{a,b}/{time, force}                               (from the shifted waves)
//                   /specimen/{time, stress}                                 (sigma_t(t) or sigma(t))
//   snapshots (only when asked): /snapshots/NNNNNN/{x, v, radius, broken} with attr time, and an
//   XDMF file beside run.h5 that opens them in ParaView as point clouds.
#pragma once

#include <filesystem>

#include <nlohmann/json.hpp>

#include "solver/scenes/scene_run.hpp"

namespace shpb::solver {

// `scene` is the resolved scene as asked (resolution scale not yet applied: rec.scene has it applied).
nlohmann::json result_json(const RunRecord& rec, const nlohmann::json& scene, double static_strength_Pa);
// The measurement of a PassAlternation (StepProfile::alternate_passes, alternate_s): the knob, its
// two values, every how many passes it switched, each value's timed passes and seconds, and
// `ratio`, the second value's mean pass time over the first's (null while a side has no timed pass).
nlohmann::json alternation_json(const PassAlternation& a, const StepProfile& p);
void write_run_h5(const RunRecord& rec, const nlohmann::json& result, const std::filesystem::path& path);
void write_xdmf(const RunRecord& rec, const std::filesystem::path& h5_path, const std::filesystem::path& xdmf_path);

}  // namespace shpb::solver
