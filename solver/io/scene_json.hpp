// The JSON form of a scene (keys in the paper's units where their names say so; unknown keys are
// errors). parse_scene collects every error with its JSON pointer; scene_to_json writes the
// canonical, fully resolved form, which parse_scene reads back unchanged.
#pragma once

#include <nlohmann/json.hpp>

#include "solver/scenes/scene.hpp"

namespace shpb::solver {

// Which files a scene may name (a wave's "file"), docs/scenes.md. The CLI reads
// local files relative to the scene or study file; the server only inside its --input-dir, or none.
struct FileAccess {
  std::string base_dir;  // a relative path resolves from here ("" = the current folder)
  std::string root;      // when not empty, a path must resolve (symlinks followed) inside this folder
  bool allowed = true;   // false: a file path is refused with `refusal` as the advice
  std::string refusal;
};

// The wave's file (if any) is read under `files`; a wave given by "samples" reads no file.
Scene parse_scene(const nlohmann::json& j, std::vector<InputError>& errors, const FileAccess& files = {});

// A wave given by "file" (and no "samples") gets the file's rows as "samples", read under `files`;
// the file name stays as a label. Errors name /wave/file. Nothing else is changed.
std::vector<InputError> inline_wave_file(nlohmann::json& scene, const FileAccess& files);
nlohmann::json scene_to_json(const Scene& scene);

}  // namespace shpb::solver
