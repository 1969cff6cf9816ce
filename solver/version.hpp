// The solver version string: part of every run hash, result.json and run.h5 (set by CMake).
#pragma once

namespace shpb::solver {

extern const char* const kSolverVersion;

}  // namespace shpb::solver
