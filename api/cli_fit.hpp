// api/cli_fit: `shpb fit FILE`: rate parameters fitted to DIF or strength targets through the study
// queue (runner/fit.hpp). One call puts the command on the command tree (api/cli.cpp).
#pragma once

#include <iosfwd>

#include "api/cli_flags.hpp"
#include "runner/fit.hpp"
#include "runner/scene_ops.hpp"

namespace shpb::api {

// The fit's runner::fit::RecordReader: a record target's scene.json (beside its record.json, as
// `shpb record import` wrote it) and its strength as `shpb record analyse` gives it in `analysis`
// (bad analysis values throw runner::fit::RecordPathError naming their key).
runner::fit::RecordData read_record_target(const std::string& record_json, const nlohmann::json& analysis);

void add_fit_command(CLI::App& root, std::ostream& out, std::ostream& err, const runner::SceneOps& ops, Chosen& chosen);

}  // namespace shpb::api
