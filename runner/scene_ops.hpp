// runner/scene_ops: what the runner needs from a physics engine, as plain function objects.
//
// The runner never calls the solver directly: the `shpb` executable injects the real solver
// (api/solver_ops.cpp), the tests inject a fake that understands {"type":"fake", ...} scenes. So the
// runner library and its tests build and run without the physics.
//
// The solver side also names what the runner reads back: `results`, the result.json keys of the
// quantities the runner stores and tabulates (runner/result_schema.hpp); a planned scene carries the
// DIF table's labels.
//
// compute() runs inside a forked child process (runner/worker.cpp): it may abort, hang or throw; it
// must write ctx.out_dir/result.json and ctx.out_dir/run.h5 and return the result JSON.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "runner/result_schema.hpp"

namespace shpb::runner {

struct PathError {
  std::string path;     // JSON pointer into the document that was checked
  std::string message;  // the value and what was expected
};

// What scenes from outside may ask for (docs/scenes.md, input limits), handed to SceneOps::plan
// uninterpreted: the CLI reads local files relative to the study file, `shpb serve` only inside its
// --input-dir (or none); cost limits are raised by name ("particles", ...), the rest keep the
// engine's defaults.
struct InputPolicy {
  bool files_allowed = false;  // may a scene name a local file (a wave CSV)?
  std::string base_dir;        // relative paths resolve from here ("" = the current folder)
  std::string root;            // when not empty, a file must resolve (symlinks followed) inside it
  std::string refusal = "give the samples inline (\"samples\": [[time_us, stress_MPa], ...])";
  std::map<std::string, double> limits;
};

struct ComputeContext {
  std::filesystem::path out_dir;        // temporary folder of this attempt
  std::filesystem::path packing_cache;  // shared packings folder under the data folder
  std::filesystem::path start_folder;   // the SHPB runs' shared starts under the data folder
  double static_strength_MPa = std::numeric_limits<double>::quiet_NaN();
  int64_t run_id = 0;
  std::string lease_token;  // the claim's lease token (Claim::token)
  int attempt = 0;
  int threads = 1;  // threads inside the run (the run's results do not depend on them)
};

// A scene planned once by SceneOps::plan: admitted (its files read in, its cost checked), parsed
// once with every error, and what the runner keeps of it, derived from that one parse.
struct PlannedScene {
  // Every error of the first stage that failed: the files', else the scene's, else the cost's. The
  // fields below are set only when it is empty.
  std::vector<PathError> errors;
  bool admitted = true;             // false when the files or the cost failed (not the scene's own values)
  nlohmann::json resolved;          // canonical form, every default filled in: run_hash covers its text
  nlohmann::json labels;            // {"wave", "beta_n", "beta_s", "seed", "type"} (null where it has none)
  nlohmann::json static_reference;  // its DIF denominator's static scene, resolved; null for static scenes
  nlohmann::json cost_estimate;     // the engine's estimate of the run (null where it gives none)
};

struct SceneOps {
  std::string solver_version;
  // Plans a scene from outside under `policy`: the files it names read into it (so it needs no file
  // to run and its hash covers the content), its values checked and resolved. May throw when the
  // scene is valid but cannot be resolved.
  std::function<PlannedScene(nlohmann::json scene, const InputPolicy& policy)> plan;
  std::function<nlohmann::json(const nlohmann::json&, const ComputeContext&)> compute;
  InputPolicy policy;  // what plan_study plans under
  ResultSchema results;
};

}  // namespace shpb::runner
