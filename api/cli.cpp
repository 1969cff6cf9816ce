// Subcommand dispatch for `shpb`: the name table, top-level --help and the exit-code convention.
#include "api/cli.hpp"

#include "api/service_cli.hpp"

#include <functional>
#include <iostream>
#include <map>

namespace shpb::api {

namespace {

struct Command {
  std::function<int(const Args&, std::ostream&, std::ostream&)> run;
  const char* summary;
};

const std::map<std::string, Command>& commands() {
  static const std::map<std::string, Command> table = {
      {"pack", {cmd_pack, "generate a bonded specimen and print its statistics as JSON"}},
      {"run", {cmd_run, "run one scene: writes DIR/result.json and DIR/run.h5"}},
      {"calibrate", {cmd_calibrate, "static UCS and Brazilian tests of one packing beside Table 4"}},
      {"bench", {cmd_bench, "time the contact and bond force loop"}},
      {"convergence", {cmd_convergence, "one scene at several resolutions: error against run time"}},
      {"study", {cmd_study, "parameter studies: submit, run, status, export, cancel, list"}},
      {"serve", {cmd_serve, "HTTP API for studies (127.0.0.1:8080) with local workers"}},
      {"worker", {cmd_worker, "claim queued runs and compute them one at a time"}},
  };
  return table;
}

void print_usage(std::ostream& out) {
  out << "usage: shpb <command> [options]   (shpb <command> --help for its options)\n\ncommands:\n";
  for (const auto& [name, command] : commands()) out << "  " << name << "  " << command.summary << "\n";
}

}  // namespace

int cmd_study(const Args& args, std::ostream& out, std::ostream& err) {
  return study_command(args, out, err, solver_scene_ops());
}
int cmd_serve(const Args& args, std::ostream& out, std::ostream& err) {
  return serve_command(args, out, err, solver_scene_ops());
}
int cmd_worker(const Args& args, std::ostream& out, std::ostream& err) {
  return worker_command(args, out, err, solver_scene_ops());
}

int run_cli(const Args& args, std::ostream& out, std::ostream& err) {
  if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
    print_usage(args.empty() ? err : out);
    return args.empty() ? 2 : 0;
  }
  const auto it = commands().find(args[0]);
  if (it == commands().end()) {
    err << "shpb: unknown command '" << args[0] << "' (expected one of:";
    for (const auto& [name, command] : commands()) err << " " << name;
    err << ")\n";
    return 2;
  }
  try {
    return it->second.run(Args(args.begin() + 1, args.end()), out, err);
  } catch (const std::exception& e) {
    err << "shpb " << args[0] << ": " << e.what() << "\n";
    return 1;
  }
}

}  // namespace shpb::api
