// runner/scene_ops: what the runner needs from a physics engine, as plain function objects.
//
// The runner never calls the solver directly: the `shpb` executable injects the real solver
// (api/solver_ops.cpp), the tests inject a fake that understands {"type":"fake", ...} scenes. So the
// runner library and its tests build and run without the physics.
//
// The solver side also names what the runner reads back: `results`, the result.json keys of the
// quantities the runner stores and tabulates (runner/result_schema.hpp), and `labels`, which reads the
// DIF table's labels out of a resolved scene.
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

// What scenes from outside may ask for (docs/scenes.md, input limits), handed to SceneOps::admit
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
  double static_strength_MPa = std::numeric_limits<double>::quiet_NaN();
  int64_t run_id = 0;
  int64_t lease_token = 0;  // unique per claim of a run
  int attempt = 0;
};

struct SceneOps {
  std::string solver_version;
  std::function<std::vector<PathError>(const nlohmann::json&)> validate;
  std::function<nlohmann::json(const nlohmann::json&)> resolve;
  std::function<nlohmann::json(const nlohmann::json&)> static_reference;  // null for static scenes
  std::function<nlohmann::json(const nlohmann::json&, const ComputeContext&)> compute;
  // Reads the files a scene names into it and checks its cost under `policy`, before validate
  // (unset: nothing to admit). The scene then needs no file to run, and its hash covers the content.
  std::function<std::vector<PathError>(nlohmann::json& scene, const InputPolicy& policy)> admit;
  InputPolicy policy;  // what plan_study admits under
  // {"wave", "beta_n", "beta_s", "seed", "type"} of a resolved scene (null where it has none).
  std::function<nlohmann::json(const nlohmann::json&)> labels;
  ResultSchema results;
};

}  // namespace shpb::runner
