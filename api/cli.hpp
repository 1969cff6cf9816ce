// The `shpb` command line: one dispatch table from subcommand name to handler. Each handler takes its
// own arguments (without the subcommand), writes its output to `out` and its one-line reason for a
// failure to `err`, and returns the process exit code (0 success, 1 runtime failure, 2 usage error).
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

namespace shpb::api {

using Args = std::vector<std::string>;

int run_cli(const Args& args, std::ostream& out, std::ostream& err);

// Solver-facing subcommands (api/cli_solver.cpp).
int cmd_pack(const Args& args, std::ostream& out, std::ostream& err);
int cmd_run(const Args& args, std::ostream& out, std::ostream& err);
int cmd_calibrate(const Args& args, std::ostream& out, std::ostream& err);
int cmd_bench(const Args& args, std::ostream& out, std::ostream& err);
int cmd_convergence(const Args& args, std::ostream& out, std::ostream& err);

// Study-service subcommands (api/service_cli.cpp, with the real solver from api/solver_ops.cpp).
int cmd_study(const Args& args, std::ostream& out, std::ostream& err);
int cmd_serve(const Args& args, std::ostream& out, std::ostream& err);
int cmd_worker(const Args& args, std::ostream& out, std::ostream& err);

}  // namespace shpb::api
