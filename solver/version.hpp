// The solver version string: part of every run hash, result.json and run.h5 (set by CMake).
#pragma once

#include <string>

namespace shpb::solver {

extern const char* const kSolverVersion;

// The identity of the running build: the FNV-1a hash of the executable's bytes, as 16 hex digits
// ("" where /proc/self/exe cannot be read). Two builds that could step a state differently never
// share one; the shared starts of the SHPB rig are keyed by it (scenes/shared_start.hpp).
const std::string& build_identity();

}  // namespace shpb::solver
