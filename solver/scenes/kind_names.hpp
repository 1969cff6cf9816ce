// The names of the scene kinds (a scene's "type"), said once: each kind's SceneKind (kinds/*.cpp)
// takes its name from here, and so does every other place that names a kind (the lab records'
// scenes, calibrate, the figures' choices by kind, the command line's examples). Header-only: the
// runner and the tests read it without linking the solver. What a kind is and does: scene_kind.hpp.
#pragma once

namespace shpb::solver::kind_names {

inline constexpr const char* kStaticUcs = "static_ucs";
inline constexpr const char* kStaticBrazilian = "static_brazilian";
inline constexpr const char* kShpbBrazilian = "shpb_brazilian";
inline constexpr const char* kShpbCompression = "shpb_compression";

}  // namespace shpb::solver::kind_names
