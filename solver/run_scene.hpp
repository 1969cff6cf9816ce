// The solver library's entry points for its clients (runner/, api/): a scene as JSON in, a result as
// JSON out, files written to a folder. Nothing here knows about SQLite, HTTP or queues.
//
// Contract:
// - plan_scene() takes a scene from outside once: its files admitted, parsed into the typed Scene
//   (every error), its cost checked; from the typed value its canonical JSON, its DIF-table labels
//   and its static reference. What the study planner (through runner::SceneOps::plan) queues.
// - validate_scene() returns every problem of a scene (empty when valid); each names the JSON pointer
//   of the offending key, the value and what was expected. Unknown keys are errors.
// - resolve_scene() returns the scene with every default filled in: its canonical form. Hashing the
//   resolved scene plus kSolverVersion identifies a run.
// - static_reference_scene() is the static test (static_brazilian for shpb_brazilian, static_ucs for
//   shpb_compression) of the same packing that gives the DIF denominator; null for static scenes.
// - run_scene() runs it, writes out_dir/result.json and out_dir/run.h5, and returns the result.
//   It throws SceneError for bad input (a cost over options.limits included) and NumericalError when
//   the state goes non-finite. result.json carries the scene's "cost_estimate".
#pragma once

#include <filesystem>
#include <limits>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "solver/dem/world.hpp"
#include "solver/errors.hpp"
#include "solver/io/scene_json.hpp"
#include "solver/version.hpp"

namespace shpb::solver {

std::vector<InputError> validate_scene(const nlohmann::json& scene, const FileAccess& files = {});
nlohmann::json resolve_scene(const nlohmann::json& scene, const FileAccess& files = {});

// The estimate of a valid scene as result.json's "cost_estimate" object.
nlohmann::json cost_estimate_json(const CostEstimate& estimate);
nlohmann::json static_reference_scene(const nlohmann::json& scene);

// The static test of the same packing that gives a dynamic scene's DIF denominator (SceneKind::
// static_reference), made from the typed scene; nullopt for a static scene.
std::optional<Scene> static_reference(const Scene& scene);

// The DIF table's labels of a scene: {"wave" (its preset or shape, "custom" for a lab record; null
// for a static scene), "beta_n", "beta_s" (the dimensionless beta'), "seed", "type"}.
nlohmann::json scene_labels(const Scene& scene);

// A scene planned once. `errors` holds the first stage's that failed, all of them: the files
// (inline_wave_file under `files`), else the scene's own (parse_scene), else the cost's (check_cost
// against `limits`); `admitted` is false for the files' and the cost's. The rest is set only when
// `errors` is empty.
struct ScenePlan {
  std::vector<InputError> errors;
  bool admitted = true;
  Scene scene;                      // the parsed scene (resolution scale not applied)
  nlohmann::json resolved;          // scene_to_json(scene): the canonical form a run hash covers
  nlohmann::json labels;            // scene_labels(scene)
  nlohmann::json static_reference;  // scene_to_json of static_reference(scene), or null
  CostEstimate cost;                // estimate_cost(scene)
};
// Throws SceneError when the scene is valid but its static reference is not.
ScenePlan plan_scene(nlohmann::json scene, const FileAccess& files, const CostLimits& limits);

struct RunOptions {
  std::filesystem::path out_dir;        // result.json and run.h5 go here (created if missing)
  std::filesystem::path packing_cache;  // folder of shared packings ("" = no cache)
  // Folder of the SHPB runs' shared starts ("" = none): a run of a wave begins where an earlier run
  // of the same scene but its rate coefficients stored its state, and stores one otherwise
  // (scenes/shared_start.hpp; shared_start_key).
  std::filesystem::path start_folder;
  double static_strength_MPa = std::numeric_limits<double>::quiet_NaN();  // DIF denominator if known
  int threads = 1;   // threads inside the run (SHPB_THREADS builds); the results do not depend on it
  PassAlternation alternate;  // a measurement of the contact pass (`shpb run --alternate`); none by default
  FileAccess files;  // what the scene's wave file may be
  // Checked before any work when set (`shpb run`); a queued run was checked when its study was planned.
  std::optional<CostLimits> limits;
};

// The key of a scene's shared start: its canonical JSON without contact.beta_n and beta_s, whether
// its law state moves (LawStyle::state_moves: the filtered law's with a rate coefficient not zero),
// and the build (build_identity); "" for a static scene or an unknown build.
std::string shared_start_key(const Scene& scene, bool law_state_moves);

nlohmann::json run_scene(const nlohmann::json& scene, const RunOptions& options);
// The same on a scene already parsed (a resolved scene read back: the worker parses it once).
nlohmann::json run_scene(const Scene& scene, const RunOptions& options);

}  // namespace shpb::solver
