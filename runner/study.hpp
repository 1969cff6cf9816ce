// runner/study: a study file (a base scene plus sweep axes) parsed, validated and expanded into runs.
//
// Study JSON (every key but "base" optional; unknown keys are errors):
//   { "name": "paper-table7", "description": "...",
//     "base": { ...scene... },
//     "rows": [ {"wave.preset": "wave1", "contact.beta_n": 0, "contact.beta_s": 0}, ... ],
//     "axes": [ {"path": "specimen.seed", "values": [1, 2, 3]}, ... ],
//     "max_attempts": 3, "timeout_s": 3600 }
// Paths are dotted ("wave.preset") or JSON pointers ("/wave/preset"). The runs are the product of the
// explicit rows (one row = one point; absent means one empty row) and every axis, in file order, the last
// axis varying fastest. Each expanded scene is planned once by SceneOps::plan; its errors are reported at
// the study location that set the offending value ("/rows/2/contact.beta_n", "/axes/0/values/1"), or
// under "/base" otherwise. A study with any error yields no plan (so nothing is stored).
// Each planned run carries its static reference (PlannedScene::static_reference, the same packing
// tested statically); references are deduplicated by hash so one packing is tested once per study.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "runner/scene_ops.hpp"

namespace shpb::runner {

constexpr int kMaxRunsPerStudy = 10000;

struct PlannedRun {
  nlohmann::json scene;  // resolved
  std::string hash;
  nlohmann::json labels;  // PlannedScene::labels, plus "point"
  int static_index = -1;  // into StudyPlan::statics, -1 when the scene needs none
};

struct PlannedStatic {
  nlohmann::json scene;  // resolved
  std::string hash;
};

struct StudyPlan {
  std::string name;
  nlohmann::json spec;  // the study as submitted
  int max_attempts = 3;
  double timeout_s = 3600.0;
  std::vector<PlannedRun> runs;
  std::vector<PlannedStatic> statics;
};

struct StudyParse {
  std::optional<StudyPlan> plan;
  std::vector<PathError> errors;
};

StudyParse plan_study(const nlohmann::json& spec, const SceneOps& ops);
StudyParse plan_study_text(const std::string& text, const SceneOps& ops);  // JSON syntax errors too

// "wave.preset" -> "/wave/preset"; a leading "/" means it is already a pointer.
std::string to_pointer(const std::string& path);

}  // namespace shpb::runner
