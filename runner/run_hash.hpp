// runner/run_hash: the identity of a run.
//
// A run is identified by its resolved (canonical) scene and the solver version. The canonical text is
// nlohmann::json::dump() of the resolved scene: object keys are sorted (std::map), no whitespace,
// doubles printed round-trip. The hash is 64-bit FNV-1a over "shpb-run\n" + version + "\n" + text,
// printed as 16 hex digits. FNV-1a is not cryptographic; none of the libraries we link provides SHA-2,
// and at the scale of parameter studies (thousands of runs) a 64-bit hash collides with probability
// ~n^2/2^65, below 1e-12. A collision would only make two runs share one result.
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

namespace shpb::runner {

uint64_t fnv1a64(const std::string& bytes);
std::string canonical_text(const nlohmann::json& resolved_scene);
std::string run_hash(const nlohmann::json& resolved_scene, const std::string& solver_version);

}  // namespace shpb::runner
