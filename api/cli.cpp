// api/cli: the `shpb` command tree, one line per subcommand (its name, its one-line summary, the
// function that declares its flags and its body), and the exit-code convention of api/cli.hpp.
// Adding a subcommand: a flags struct, declare_* and a body beside the others, and one line here.
#include "api/cli.hpp"

#include <ostream>

#include "api/cli_figures.hpp"
#include "api/cli_fit.hpp"
#include "api/cli_flags.hpp"
#include "api/cli_record.hpp"
#include "api/cli_slurm.hpp"
#include "api/service_cli.hpp"
#include "runner/table_writer.hpp"
#include "solver/run_scene.hpp"

namespace shpb::api {

namespace {

// "submit, run, status, ...": a group's subcommands in the order they were added.
std::string subcommand_names(const CLI::App& group) {
  std::string names;
  for (const CLI::App* sub : group.get_subcommands({})) names += (names.empty() ? "" : ", ") + sub->get_name();
  return names;
}

}  // namespace

int run_cli(const Args& args, std::ostream& out, std::ostream& err, const runner::SceneOps& ops) {
  CLI::App shpb{"SHPB tests on rock: a bonded particle specimen between FE bars, and the study service.", "shpb"};
  configure_root(shpb);
  Chosen chosen;
  const auto plain = [&](auto body) { return [&out, &err, body](const auto& f) { return body(f, out, err); }; };
  const auto service = [&](auto body) {
    return [&out, &err, &ops, body](const auto& f) { return body(f, out, err, ops); };
  };
  const auto study_sub = [&](const char* sub) {
    return [&out, &err, &ops, sub](const StudyFlags& f) { return study_command(sub, f, out, err, ops); };
  };

  add_command(shpb, "pack", "generate a bonded specimen and print its statistics as JSON", declare_pack,
              plain(cmd_pack), chosen);
  add_command(shpb, "run", "run one scene: writes DIR/result.json and DIR/run.h5", declare_run, plain(cmd_run), chosen);
  CLI::App* scene = add_group(shpb, "scene", "scene files");
  add_command(*scene, "defaults", "the resolved scene of {\"type\": KIND}: every default key", declare_scene_defaults,
              plain(cmd_scene_defaults), chosen);
  scene->description("scene files: " + subcommand_names(*scene));
  add_command(shpb, "calibrate", "static UCS and Brazilian tests of one packing beside Table 4", declare_calibrate,
              plain(cmd_calibrate), chosen);
  add_command(shpb, "convergence", "one scene at several resolutions: error against run time", declare_convergence,
              plain(cmd_convergence), chosen);
  add_command(shpb, "bench", "time the contact and bond force loop", declare_bench, plain(cmd_bench), chosen);
  add_command(shpb, "figures", "the figures of a run (from run.h5) or of a study (DIF against strain rate)",
              declare_figures, service(cmd_figures), chosen);
  CLI::App* study = add_group(shpb, "study", "parameter studies");  // its summary lists the lines below
  add_command(*study, "submit", "validate and queue a study", declare_study_submit, study_sub("submit"), chosen);
  add_command(*study, "run", "submit, run with local workers, print the DIF table, write the exports",
              declare_study_run, study_sub("run"), chosen);
  add_command(*study, "status", "state counts and progress as JSON", declare_study_id, study_sub("status"), chosen);
  add_command(*study, "export", "the DIF table (" + runner::table_writer_names(false, ", ") + ") or its figure (svg)",
              declare_study_export, study_sub("export"), chosen);
  add_command(*study, "cancel", "cancel the queued and running runs of a study", declare_study_id, study_sub("cancel"),
              chosen);
  add_command(*study, "list", "studies as JSON (filters: --name, --state, --limit)", declare_study_list,
              study_sub("list"), chosen);
  add_command(*study, "retry", "queue the failed runs of a study again", declare_study_retry, study_sub("retry"),
              chosen);
  study->description("parameter studies: " + subcommand_names(*study));
  add_command(shpb, "serve", "HTTP API for studies (127.0.0.1:8080) with local workers", declare_serve,
              service(serve_command), chosen);
  add_command(shpb, "worker", "claim queued runs and compute them one at a time", declare_worker,
              service(worker_command), chosen);
  add_command(shpb, "slurm", "submit a Slurm job array of workers for a study of shpb serve", declare_slurm,
              service(slurm_command), chosen);
  add_record_commands(shpb, out, err, chosen);   // record import, record analyse (api/cli_record.cpp)
  add_fit_command(shpb, out, err, ops, chosen);  // fit (api/cli_fit.cpp)

  shpb.footer(  // after the subcommands, which would inherit it
      "Exit codes: 0 success, 1 a failed run, 2 a usage or input error (one line on stderr,\n"
      "\"shpb COMMAND: REASON\"). The data folder of the study service is --data DIR, else $SHPB_DATA,\n"
      "else ./data. shpb --version prints the solver version (part of every run's identity).");

  if (args.size() == 1 && args[0] == "--version") {
    out << "shpb " << solver::kSolverVersion << "\n";
    return 0;
  }
  const Args words = args.size() == 1 && args[0] == "help" ? Args{"--help"} : args;
  if (const auto code = parse_command_line(shpb, words, out, err)) return *code;
  try {
    return chosen.run();
  } catch (const UsageError& e) {
    err << chosen.path << ": " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    err << chosen.path << ": " << e.what() << "\n";
    return 1;
  }
}

}  // namespace shpb::api
