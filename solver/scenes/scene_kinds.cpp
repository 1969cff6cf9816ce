// The table of scene kinds (scene_kind.hpp). Adding a kind: its file in solver/scenes/kinds/
// (defining `const SceneKind& NAME_kind()` in namespace shpb::solver::kinds), its line in
// SHPB_SCENE_KINDS below, and its source in solver/CMakeLists.txt.
#include "solver/scenes/scene_kind.hpp"
#include "solver/scenes/kind_names.hpp"

// One line per kind, in --help order (every line ends in a backslash, the list in the comment).
#define SHPB_SCENE_KINDS(X) \
  X(static_ucs)             \
  X(static_brazilian)       \
  X(shpb_brazilian)         \
  X(shpb_compression)       \
  /* end of the kinds */

namespace shpb::solver {

namespace kinds {
#define SHPB_DECLARE_KIND(name) const SceneKind& name##_kind();
SHPB_SCENE_KINDS(SHPB_DECLARE_KIND)
#undef SHPB_DECLARE_KIND
}  // namespace kinds

const std::vector<const SceneKind*>& scene_kinds() {
#define SHPB_KIND_ENTRY(name) &kinds::name##_kind(),
  static const std::vector<const SceneKind*> table = {SHPB_SCENE_KINDS(SHPB_KIND_ENTRY)};
#undef SHPB_KIND_ENTRY
  return table;
}

const SceneKind* find_scene_kind(std::string_view name) {
  for (const SceneKind* k : scene_kinds())
    if (name == k->name) return k;
  return nullptr;
}

const SceneKind& default_scene_kind() { return *find_scene_kind(kind_names::kShpbBrazilian); }

std::string scene_kind_names(std::string_view separator) {
  std::string out;
  for (const SceneKind* k : scene_kinds()) {
    if (!out.empty()) out += separator;
    out += k->name;
  }
  return out;
}

std::vector<double> default_kind_options(const SceneKind& kind) { return default_options(kind.keys); }

}  // namespace shpb::solver
