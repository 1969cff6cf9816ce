// api/service_cli: the study-service subcommands `shpb study ...`, `shpb serve`, `shpb worker`.
// They take the physics as runner::SceneOps so that the test binary can run them with a fake solver;
// the `shpb` executable passes solver_scene_ops() (api/solver_ops.cpp, the only file of api/ that
// calls the solver and so is linked into the executable only).
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "runner/scene_ops.hpp"

namespace shpb::api {

using Args = std::vector<std::string>;

int study_command(const Args& args, std::ostream& out, std::ostream& err, const runner::SceneOps& ops);
int serve_command(const Args& args, std::ostream& out, std::ostream& err, const runner::SceneOps& ops);
int worker_command(const Args& args, std::ostream& out, std::ostream& err, const runner::SceneOps& ops);
// Dispatches "study", "serve", "worker" (args[0]); 2 for anything else.
int run_service_cli(const Args& args, std::ostream& out, std::ostream& err, const runner::SceneOps& ops);

// The real solver behind SceneOps (defined in api/solver_ops.cpp).
runner::SceneOps solver_scene_ops();

}  // namespace shpb::api
