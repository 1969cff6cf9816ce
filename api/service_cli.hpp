// api/service_cli: the study-service subcommands `shpb study {submit, run, status, export, cancel,
// list, retry}`, `shpb serve` and `shpb worker` (local, or `--server URL` over the HTTP queue): their flags
// (the structs below, put on their CLI::App by the declare_* functions; api/cli.cpp registers them)
// and their bodies. They take the physics as
// runner::SceneOps so that the test binary (tests/fake_shpb_main.cpp) runs them over a fake solver; the
// `shpb` executable passes solver_scene_ops() (api/solver_ops.cpp, linked into the executable only,
// so the service tests build without it).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <map>
#include <optional>
#include <string>

#include "api/server.hpp"
#include "runner/catalog.hpp"
#include "runner/scene_ops.hpp"
#include "runner/worker.hpp"

namespace CLI {
class App;
}

namespace shpb::api {

// The flags of every `shpb study` subcommand; each declares the ones it takes.
struct StudyFlags {
  std::string data;                      // --data DIR ("" = $SHPB_DATA, else ./data), all
  std::string file;                      // FILE: submit, run
  std::int64_t id = 0;                   // ID: status, cancel, export
  int workers = 2;                       // run
  double lease_s = 30.0;                 // run
  std::string exports;                   // run ("" = DATA/exports)
  std::string format;                    // export: csv, md, tex, json or svg
  std::string out;                       // export ("" = stdout)
  bool summary = false;                  // export
  int rate = 2;                          // export: strain rate method of the svg figure
  std::map<std::string, double> limits;  // submit, run: --limits, raised cost limits by name
  bool resubmit = false;                 // --new: submit (a new study row even when an identical study exists)
  std::int64_t run = 0;                  // --run R: retry (0 = every failed run of the study)
  std::string name;                      // --name SUBSTR: list
  std::string state;                     // --state active|finished|failed|cancelled: list
  std::int64_t limit = 0;                // --limit N: list (the newest N)
};
void declare_study_submit(CLI::App& app, StudyFlags& f);
void declare_study_run(CLI::App& app, StudyFlags& f);
void declare_study_id(CLI::App& app, StudyFlags& f);  // status, cancel
void declare_study_export(CLI::App& app, StudyFlags& f);
void declare_study_list(CLI::App& app, StudyFlags& f);
void declare_study_retry(CLI::App& app, StudyFlags& f);
// `shpb study SUB ...` with SUB one of submit, run, status, export, cancel, list, retry.
int study_command(const std::string& sub, const StudyFlags& f, std::ostream& out, std::ostream& err,
                  const runner::SceneOps& ops);

struct ServeFlags {
  ServeOptions options;                  // all but the token
  std::string token_file;                // "" = $SHPB_TOKEN, else none
  std::string input_dir;                 // --input-dir: the only folder a submitted scene may name files in ("" = none)
  std::map<std::string, double> limits;  // --limits: raised cost limits by name
};
void declare_serve(CLI::App& app, ServeFlags& f);
int serve_command(const ServeFlags& f, std::ostream& out, std::ostream& err, const runner::SceneOps& ops);
// The ops `shpb serve` plans submitted studies with: file paths only inside --input-dir (none
// without it), the --limits raised.
runner::SceneOps served_scene_ops(const ServeFlags& f, const runner::SceneOps& ops);

struct WorkerFlags {
  std::string data;  // the embedded store's folder; with --server: local scratch (tmp/, packings/)
  runner::WorkerOptions options;
  std::string server;      // --server URL: claim over HTTP from `shpb serve` (runner/http_queue.hpp)
  std::string token_file;  // with --server: the bearer token ("" = $SHPB_TOKEN, else none)
  std::int64_t tail_threads = 0;  // --tail-threads (0: the CPUs this process may run on)
};
void declare_worker(CLI::App& app, WorkerFlags& f);
int worker_command(const WorkerFlags& f, std::ostream& out, std::ostream& err, const runner::SceneOps& ops);

// Why a retry queued nothing, as one sentence ("" when it queued runs): for the CLI and HTTP.
std::string retry_refusal(const runner::RetryResult& r, std::int64_t study, std::optional<std::int64_t> run);

// The bearer token: token_file's text without trailing newlines and spaces when given (an empty one is
// a UsageError), else $SHPB_TOKEN, else "" (none).
std::string read_token(const std::string& token_file);

// The real solver behind SceneOps (defined in api/solver_ops.cpp).
runner::SceneOps solver_scene_ops();

}  // namespace shpb::api
