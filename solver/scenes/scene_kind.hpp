// The scene-kind room (docs/design.md, section 5): what `"type"` names. A kind is one file in
// solver/scenes/kinds/ that defines its SceneKind (its own keys with defaults and ranges, its
// validation, its run and the result fields and datasets that run reports) and one line in the
// table of scene_kinds.cpp, which the JSON reader (solver/io/scene_json.cpp) and `shpb run --help`
// read. Its name is said once, in kind_names.hpp, which every other place that names a kind uses.
//
// A kind runs in one of two rigs, which own the rest of the scene's keys and the shared part of the
// run: the static platens (block "loading", scenes/platen_rig.hpp) and the split Hopkinson bars
// (blocks "wave" and "bars", scenes/bar_rig.hpp). A kind's own keys sit in its rig's block; their
// values are Scene::kind_options (SI, in key order), like a contact law's (laws/law_table.hpp).
//
// Result values are plain data (no JSON here, docs/design.md); solver/io/run_output.cpp writes
// them to result.json and run.h5. Units: each field's name carries it (as in result.json), each
// dataset its `units` attribute.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "solver/errors.hpp"
#include "solver/laws/contact_law.hpp"

namespace shpb::solver {

struct Scene;
struct RunRecord;
class World;

// What a run is given beside its scene (run_scene.hpp RunOptions).
struct RunContext {
  // The SHPB rig's shared starts (bar_rig.hpp): the folder of their files ("" = none) and the
  // scene's key there ("" = the scene takes no part).
  std::filesystem::path start_folder;
  std::string start_key;
  // For a run whose law has a per-bond state that stands still (the filtered law at beta' = 0; ""
  // otherwise, and for a law without one, whose runs share one key): the key of
  // the same scene's runs whose law state moves, whose start this run may load too but never stores.
  // Until the first bond at a static strength both go through the same particles, bonds and bars,
  // and the still state is the law's initial one, which the run puts back after the load.
  std::string start_key_moving;
};

// The apparatus around the specimen; it decides which scene blocks a kind reads.
enum class TestRig {
  platens,  // two rigid platens closing at a constant speed: block "loading"
  bars,     // incident and transmission bars with a stress wave: blocks "wave", "bars"
};

// std::monostate is null (a value that could not be measured; a note field says why).
using ResultValue = std::variant<double, std::int64_t, bool, std::string, std::vector<double>, std::monostate>;
struct ResultField {
  std::string name;  // the result.json key, with its unit (e.g. "peak_stress_MPa")
  ResultValue value;
};
struct Dataset {
  std::string path;            // in run.h5, e.g. "/curve/stress"
  std::vector<double> values;  // rows x columns, row-major
  std::size_t columns = 1;
  std::string units;
};

struct SceneKind {
  const char* name = "";
  const char* summary = "";  // one line for --help and the scene table of docs/scenes.md
  TestRig rig = TestRig::platens;
  // The static kind of the same packing whose strength is this kind's DIF denominator
  // (run_scene.hpp static_reference_scene); "" when the kind is static itself.
  const char* static_reference = "";
  std::vector<LawKey> keys = {};  // own keys in the rig's block, in Scene::kind_options order
  bool axis_along_x = false;      // the specimen's axis turned from z to x (along the bars)
  // Checks of its own on the effective scene (resolution scale applied), appended to `errors`.
  void (*validate)(const Scene& scene, std::vector<InputError>& errors) = nullptr;
  // Runs the effective scene on its bonded world (scene_world) and reports.
  RunRecord (*run)(const Scene& scene, World world, const RunContext& context) = nullptr;
};

// Every kind, in the order --help lists them.
const std::vector<const SceneKind*>& scene_kinds();
const SceneKind* find_scene_kind(std::string_view name);   // null when no kind has that name
const SceneKind& default_scene_kind();                     // shpb_brazilian (a Scene's default)
std::string scene_kind_names(std::string_view separator);  // "static_ucs, static_brazilian, ..."
// The values of a kind's own keys at their defaults (SI).
std::vector<double> default_kind_options(const SceneKind& kind);

}  // namespace shpb::solver
