// api/cli_fit: `shpb fit FILE`: rate parameters fitted to DIF or strength targets through the study
// queue (runner/fit.hpp). One call puts the command on the command tree (api/cli.cpp).
#pragma once

#include <iosfwd>

#include "api/cli_flags.hpp"
#include "runner/scene_ops.hpp"

namespace shpb::api {

void add_fit_command(CLI::App& root, std::ostream& out, std::ostream& err, const runner::SceneOps& ops, Chosen& chosen);

}  // namespace shpb::api
