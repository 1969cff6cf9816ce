// api/service_cli: see service_cli.hpp. File helpers and the body of `study run`, then the declare_*
// functions (each command's flags), then the other bodies. Exit codes: 0 success, 1 failure (failed
// runs, I/O), 2 usage or input error (a bad flag, an invalid study file), 3 a worker stopped by its
// store or disk; every failure ends with a one-line reason on stderr.
#include "api/service_cli.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>

#include "api/cli_flags.hpp"
#include "api/server.hpp"
#include "runner/http_queue.hpp"
#include "runner/pool.hpp"
#include "runner/store.hpp"
#include "runner/study.hpp"
#include "runner/table_writer.hpp"
#include "runner/worker.hpp"
#include "solver/dem/world.hpp"
#include "solver/input_file.hpp"

namespace shpb::api {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

void write_file(const fs::path& path, const std::string& text) {
  if (path.has_parent_path()) fs::create_directories(path.parent_path());
  std::ofstream o(path, std::ios::binary);
  o << text;
  if (!o) throw std::runtime_error("cannot write " + path.string());
}

constexpr std::size_t kMaxStudyFileBytes = 16 * 1024 * 1024;

// Parses and validates a study file; prints its errors; nullopt when invalid.
std::optional<runner::StudyPlan> load_study(const std::string& file, const runner::SceneOps& cli_ops, std::ostream& err,
                                            const std::string& cmd, const std::map<std::string, double>& limits) {
  if (fs::is_directory(file)) throw UsageError("'" + file + "' is a folder, expected a study JSON file");
  // The CLI reads local files, relative to the study file (docs/scenes.md).
  runner::SceneOps ops = cli_ops;
  ops.policy.files_allowed = true;
  ops.policy.base_dir = fs::path(file).parent_path().string();
  ops.policy.limits = limits;
  std::string text;
  try {
    text = solver::read_input_file(file, kMaxStudyFileBytes);  // a FIFO or /dev/zero is refused, not read
  } catch (const solver::InputFileError& e) {
    throw UsageError(e.what());
  }
  const runner::StudyParse p = runner::plan_study_text(text, ops);
  if (p.plan) return p.plan;
  for (const auto& e : p.errors) err << "  " << (e.path.empty() ? "/" : e.path) << ": " << e.message << "\n";
  err << cmd << ": " << file << " is not a valid study (" << p.errors.size() << " error"
      << (p.errors.size() == 1 ? "" : "s") << "; nothing stored)\n";
  return std::nullopt;
}

std::string format_duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const long t = std::lround(s);
  char buf[32];
  if (t >= 3600) std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  else std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  return buf;
}

// "HOST pid N", plus " slurm JOB_TASK" inside a Slurm job: the lease owner `study status` shows.
std::string worker_owner() {
  char host[256] = {};
  gethostname(host, sizeof host - 1);
  std::string owner = std::string(host) + " pid " + std::to_string(getpid());
  const char* job = std::getenv("SLURM_ARRAY_JOB_ID");
  const char* task = std::getenv("SLURM_ARRAY_TASK_ID");
  if (job && task) owner += std::string(" slurm ") + job + "_" + task;
  else if (const char* id = std::getenv("SLURM_JOB_ID")) owner += std::string(" slurm ") + id;
  return owner;
}

// `shpb worker --server URL`: the same loop over the HTTP queue; packings are made locally.
int http_worker(const WorkerFlags& f, const runner::WorkerOptions& o, std::ostream& err, const runner::SceneOps& ops) {
  std::string why;
  if (!runner::parse_server_url(f.server, why)) throw UsageError("--server: " + why);
  if (o.lease_s > runner::kMaxLease_s)
    throw UsageError("--lease: " + std::to_string(std::lround(o.lease_s)) + " s is longer than the " +
                     std::to_string(std::lround(runner::kMaxLease_s)) + " s a server grants: expected at most " +
                     std::to_string(std::lround(runner::kMaxLease_s)));
  runner::HttpQueueOptions q;
  q.token = read_token(f.token_file);
  runner::HttpQueue queue(f.server, q, err);
  const runner::DataDir local(runner::resolve_data_dir(f.data));
  return runner::run_worker(queue, local, ops, o, err);
}

int study_run(const StudyFlags& flags, std::ostream& out, std::ostream& err, const runner::SceneOps& ops) {
  const int workers = flags.workers;
  const double lease = flags.lease_s;
  auto plan = load_study(flags.file, ops, err, "shpb study run", flags.limits);
  if (!plan) return 2;
  const fs::path data = runner::resolve_data_dir(flags.data);
  runner::Store store(data, ops.results);
  // Always a study of its own (the record of this run and of its exports); its runs are shared with
  // any identical study stored before, so nothing is computed twice.
  const runner::SubmitResult sub = store.catalog().submit(*plan);
  err << "shpb study run: study " << sub.study_id << ": " << sub.runs << " runs (" << sub.new_runs << " new), "
      << workers << " workers\n";

  runner::ProcessSpawner spawner("/proc/self/exe",
                                 {"worker", "--data", fs::absolute(data).string(), "--lease", std::to_string(lease),
                                  "--exit-when-idle", "--parent", std::to_string(getpid())});
  const bool tty = isatty(STDOUT_FILENO);
  const auto t0 = std::chrono::steady_clock::now();
  json status = *store.catalog().status(sub.study_id);
  const auto tick = [&] {
    status = *store.catalog().status(sub.study_id);
    if (!tty) return;
    const auto& c = status["counts"];
    const int64_t total = status["total"], done = c["done"], failed = c["failed"], cancelled = c["cancelled"];
    const int64_t finished = done + failed + cancelled;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // The store's estimate: from the runs' durations, so runs shared with an earlier study, done
    // before this one started, do not make the rest look fast.
    const double eta = status["eta_s"].is_number() ? status["eta_s"].get<double>() : NAN;
    out << "\r\033[K[study " << sub.study_id << "] " << finished << "/" << total << " runs, " << failed << " failed, "
        << c["running"].get<int64_t>() << " running, elapsed " << format_duration(elapsed) << ", ETA "
        << (finished == total ? std::string("0m00s") : format_duration(eta)) << std::flush;
  };
  const runner::PoolReport report = runner::run_pool(
      spawner, workers, [&] { return !store.catalog().status(sub.study_id)->at("finished").get<bool>(); }, tick);
  if (tty) out << "\n";
  status = *store.catalog().status(sub.study_id);
  if (report.queue_failed) {
    err << "shpb study run: the workers stopped: the data folder " << data.string()
        << " cannot be used (reason above); study " << sub.study_id << " is unfinished\n";
    return 1;
  }
  if (!status["finished"].get<bool>()) {
    err << "shpb study run: workers keep failing to start or dying (" << report.spawned << " started); study "
        << sub.study_id << " is unfinished\n";
    return 1;
  }

  const runner::Table table{sub.study_id, plan->name, store.reports().table_rows(sub.study_id)};
  const runner::TableWriter& md = *runner::find_table_writer("md");
  out << runner::render(md, table);
  const bool repeats = runner::has_repeats(runner::summarize(table.rows));
  if (repeats) out << "\n" << runner::render(md, table, {/*summary=*/true});

  const fs::path exports = !flags.exports.empty() ? fs::path(flags.exports) : data / "exports";
  const std::string stem = "study-" + std::to_string(sub.study_id);
  std::string written;  // the extensions written, for the closing line
  for (const runner::TableWriter* w : runner::table_writers()) {
    try {
      write_file(exports / (stem + "." + w->extension()), runner::render(*w, table));
      written += (written.empty() ? "" : ",") + w->extension();
    } catch (const std::exception& e) {
      if (!w->is_figure()) throw;
      err << "shpb study run: no figure: " << e.what() << "\n";  // gnuplot missing: the tables still count
    }
    if (repeats && w->has_summary())
      write_file(exports / (stem + "-summary." + w->extension()), runner::render(*w, table, {/*summary=*/true}));
  }
  err << "shpb study run: exports in " << (exports / stem).string() << ".{" << written << "}\n";
  const int64_t failed = status["counts"]["failed"], total = status["total"];
  if (failed > 0) {
    err << "shpb study run: " << failed << " of " << total << " runs failed (see shpb study export " << sub.study_id
        << " --format json for their errors)\n";
    return 1;
  }
  return 0;
}

void declare_data(CLI::App& app, StudyFlags& f) {
  app.add_option("--data", f.data, "data folder (shpb.sqlite, runs/*.h5); default $SHPB_DATA, else ./data")
      ->type_name("DIR");
}

}  // namespace

void declare_resubmit(CLI::App& app, StudyFlags& f) {
  app.add_flag("--new", f.resubmit,
               "store a new study even when an identical one (the same runs, name and settings) is stored");
}

void declare_study_submit(CLI::App& app, StudyFlags& f) {
  app.add_option("FILE", f.file, "study file (JSON)")->required();
  add_limits(app, f.limits);
  declare_resubmit(app, f);
  declare_data(app, f);
  app.footer(
      "Prints {\"id\", \"runs\", \"new_runs\", \"requeued\"}, plus \"duplicate_of\": ID when a study\n"
      "(not cancelled) that runs exactly the same runs (file contents included) was stored before and is\n"
      "answered instead (--new stores another); an invalid study is listed error by error, nothing is\n"
      "stored and the exit code is 2.");
}

void declare_study_run(CLI::App& app, StudyFlags& f) {
  app.add_option("FILE", f.file, "study file (JSON)")->required();
  add_limits(app, f.limits);
  add_integer(app, "--workers", f.workers, 1, 256, "local worker processes")->default_str("2");
  add_number(app, "--lease", f.lease_s, NumberKind::seconds, "lease of each claim (heartbeat every lease/3)")
      ->default_str("30");
  app.add_option("--exports", f.exports, "folder of study-ID.{csv,md,tex,json,svg} (default DATA/exports)")
      ->type_name("DIR");
  declare_data(app, f);
  app.footer(
      "Submits the study, runs it with local workers showing progress on a terminal, prints the DIF\n"
      "table and writes the exports.");
}

void declare_study_id(CLI::App& app, StudyFlags& f) {
  add_integer(app, "ID", f.id, 1, INT64_MAX, "study id")->required();
  declare_data(app, f);
}

void declare_study_export(CLI::App& app, StudyFlags& f) {
  add_integer(app, "ID", f.id, 1, INT64_MAX, "study id")->required();
  std::vector<std::string> formats;
  for (const runner::TableWriter* w : runner::table_writers()) formats.push_back(w->name());
  app.add_option("--format", f.format, "table format, or svg: DIF against strain rate (gnuplot)")
      ->required()
      ->check(one_of(formats));
  app.add_option("--out", f.out, "write to FILE instead of stdout")->type_name("FILE");
  app.add_flag("--summary", f.summary, "mean and standard deviation per point over seeds");
  add_integer(app, "--rate", f.rate, 1, 3, "strain rate method of the svg figure")->default_str("2");
  declare_data(app, f);
}

void declare_study_list(CLI::App& app, StudyFlags& f) {
  app.add_option("--name", f.name, "only studies whose name contains TEXT")->type_name("TEXT");
  app.add_option("--state", f.state,
                 "only active (unfinished, not cancelled), finished, failed (with failed runs) "
                 "or cancelled studies")
      ->check(one_of({"active", "finished", "failed", "cancelled"}));
  add_integer(app, "--limit", f.limit, 1, INT64_MAX, "only the newest N matching studies")->type_name("N");
  declare_data(app, f);
  app.footer("Prints the status of each matching study as a JSON array, oldest first.");
}

void declare_study_retry(CLI::App& app, StudyFlags& f) {
  add_integer(app, "ID", f.id, 1, INT64_MAX, "study id")->required();
  add_integer(app, "--run", f.run, 1, INT64_MAX, "only this run (a failed run of the study)")->type_name("R");
  declare_data(app, f);
  app.footer(
      "Queues the study's failed runs again with fresh attempts; prints {\"id\", \"requeued\", \"runs\"}.\n"
      "Workers (shpb worker, serve, study run) compute them.");
}

void declare_serve(CLI::App& app, ServeFlags& f) {
  ServeOptions& o = f.options;
  add_integer(app, "--port", o.port, 1, 65535, "TCP port")->default_str("8080");
  app.add_option("--bind", o.bind, "address; anything but loopback needs a token")->capture_default_str();
  add_integer(app, "--workers", o.workers, 0, 256, "local worker processes")->default_str("2");
  app.add_option("--token-file", f.token_file, "bearer token file (else $SHPB_TOKEN)")->type_name("FILE");
  add_integer(app, "--max-body", o.max_body, 1, 1 << 30, "request bodies above BYTES get 413")
      ->type_name("BYTES")
      ->default_str("1048576");
  add_integer(app, "--max-upload", o.max_upload, 1, std::int64_t(1) << 40,
              "HDF5 uploads of remote workers above BYTES get 413")
      ->type_name("BYTES")
      ->default_str("1073741824");
  add_number(app, "--lease", o.lease_s, NumberKind::seconds, "lease of each claim")->default_str("30");
  app.add_option("--allow-host", o.allow_hosts,
                 "also answer requests for Host NAME (a DNS name of this machine, a TLS proxy's name); repeatable")
      ->type_name("NAME");
  add_integer(app, "--http-threads", o.http_threads, 1, 4096, "connections served at once")->default_str("64");
  add_number(
      app, "--http-timeout", [&o](double s) { o.read_timeout_s = o.write_timeout_s = s; }, NumberKind::seconds,
      "drop a client that sends or reads nothing for S seconds")
      ->default_str("5");
  app.add_option("--data", o.data_dir, "data folder; default $SHPB_DATA, else ./data")->type_name("DIR");
  app.add_option("--input-dir", f.input_dir, "the only folder whose files a submitted scene may name (a wave CSV)")
      ->type_name("DIR");
  add_limits(app, f.limits);
  app.footer(
      "HTTP API for studies (JSON) with local workers. Requests without \"Authorization: Bearer TOKEN\"\n"
      "get 401 when a token is set.");
}

void declare_worker(CLI::App& app, WorkerFlags& f) {
  runner::WorkerOptions& o = f.options;
  app.add_option("--data", f.data, "data folder; default $SHPB_DATA, else ./data")->type_name("DIR");
  add_number(app, "--lease", o.lease_s, NumberKind::seconds, "lease of each claim (heartbeat every lease/3)")
      ->default_str("30");
  add_number(app, "--poll", o.poll_s, NumberKind::seconds, "sleep between empty claims")->default_str("0.5");
  add_integer(app, "--max-runs", o.max_runs, 1, 1 << 30, "exit after N attempts (default: no limit)");
  app.add_flag("--exit-when-idle", o.exit_when_idle, "exit when nothing is queued or running");
  add_integer(app, "--parent", o.parent_pid, 1, 1 << 30, "exit when process PID (the coordinator) dies")
      ->type_name("PID");
  app.add_option("--server", f.server, "claim from `shpb serve` at URL over HTTP instead of the data folder")
      ->type_name("URL");
  app.add_option("--token-file", f.token_file, "with --server: bearer token file (else $SHPB_TOKEN)")
      ->type_name("FILE");
  add_integer(app, "--tail-threads", f.tail_threads, 0, 256,
              "threads for a run claimed when no other run is queued (0: the CPUs this process may use; 1: off)")
      ->default_str("0");
  app.footer(
      "Claims queued runs one at a time and runs each in a child process. SIGTERM gives the current\n"
      "run back and exits. With --server, --data is local scratch (attempt folders, packing cache);\n"
      "a server that is down or restarting is retried with backoff. Exit 3: the store or the disk\n"
      "cannot be used (full, read-only, damaged; the reason is on stderr).");
}

namespace {
int study_command_body(const std::string& sub, const StudyFlags& f, std::ostream& out, std::ostream& err,
                       const runner::SceneOps& ops);
}  // namespace

int study_command(const std::string& sub, const StudyFlags& f, std::ostream& out, std::ostream& err,
                  const runner::SceneOps& ops) {
  try {
    return study_command_body(sub, f, out, err, ops);
  } catch (const runner::DbError& e) {
    if (e.transient()) throw;  // a lock held elsewhere past the busy timeout: SQLite's message says so
    const fs::path db = runner::resolve_data_dir(f.data) / "shpb.sqlite";  // DataDir::db_path(), without making folders
    throw std::runtime_error(std::string(e.what()) + "; " + runner::db_error_advice(e.code(), db));
  }
}

namespace {
int study_command_body(const std::string& sub, const StudyFlags& f, std::ostream& out, std::ostream& err,
                       const runner::SceneOps& ops) {
  if (sub == "run") {
    return study_run(f, out, err, ops);
  }
  if (sub == "submit") {
    auto plan = load_study(f.file, ops, err, "shpb study submit", f.limits);
    if (!plan) return 2;
    runner::Store store(runner::resolve_data_dir(f.data), ops.results);
    const auto r = store.catalog().submit(*plan, /*reuse_identical=*/!f.resubmit);
    json answer = {{"id", r.study_id}, {"runs", r.runs}, {"new_runs", r.new_runs}, {"requeued", r.requeued}};
    if (r.duplicate_of) answer["duplicate_of"] = r.duplicate_of;
    out << answer.dump() << "\n";
    return 0;
  }
  if (sub == "list") {
    runner::Store store(runner::resolve_data_dir(f.data), ops.results);
    out << store.catalog().list({f.name, f.state, f.limit}).dump(2) << "\n";
    return 0;
  }
  if (sub == "retry") {
    runner::Store store(runner::resolve_data_dir(f.data), ops.results);
    const std::optional<int64_t> run = f.run > 0 ? std::optional<int64_t>(f.run) : std::nullopt;
    const runner::RetryResult r = store.catalog().retry(f.id, run);
    const std::string why = retry_refusal(r, f.id, run);
    if (!why.empty()) {
      err << "shpb study retry: " << why << "\n";
      return 1;
    }
    out << json{{"id", f.id}, {"requeued", r.runs.size()}, {"runs", r.runs}}.dump() << "\n";
    return 0;
  }
  if (sub == "status" || sub == "cancel" || sub == "export") {
    const int64_t id = f.id;
    const runner::TableWriter* writer = nullptr;
    if (sub == "export") {
      writer = runner::find_table_writer(f.format);
      if (!writer)
        throw UsageError("--format expects " + runner::table_writer_names(true) + ", got '" + f.format + "'");
    }
    runner::Store store(runner::resolve_data_dir(f.data), ops.results);
    if (!store.catalog().exists(id)) {
      err << "shpb study " << sub << ": no study with id " << id << "\n";
      return 1;
    }
    if (sub == "status") {
      out << store.catalog().status(id)->dump(2) << "\n";
      return 0;
    }
    if (sub == "cancel") {
      out << json{{"id", id}, {"cancelled_runs", *store.catalog().cancel(id)}}.dump() << "\n";
      return 0;
    }
    runner::ExportOptions options;
    options.summary = f.summary;
    options.rate_method = f.rate;
    const std::string text =
        runner::render(*writer, {id, "study " + std::to_string(id), store.reports().table_rows(id)}, options);
    if (!f.out.empty()) write_file(f.out, text);
    else out << text;
    return 0;
  }
  throw UsageError("unknown study subcommand '" + sub +
                   "' (expected submit, run, status, export, cancel, list, retry)");
}
}  // namespace

std::string retry_refusal(const runner::RetryResult& r, int64_t study, std::optional<int64_t> run) {
  using S = runner::RetryResult::Status;
  const std::string sid = std::to_string(study), rid = run ? std::to_string(*run) : "";
  switch (r.status) {
    case S::ok:
      return "";
    case S::no_study:
      return "no study with id " + sid;
    case S::cancelled:
      return "study " + sid + " is cancelled (submit it again to queue its runs)";
    case S::not_in_study:
      return "run " + rid + " is not a run of study " + sid;
    case S::not_failed:
      return "run " + rid + " is " + r.state + ", not failed (only failed runs are retried)";
    case S::nothing_failed:
      return "study " + sid + " has no failed runs";
  }
  return "";
}

std::string read_token(const std::string& token_file) {
  if (!token_file.empty()) {
    // An input error (exit 2), like every other flag naming a file that is not there.
    std::string t;
    try {
      t = solver::read_input_file(token_file, 1 << 16);  // a FIFO or /dev/zero is refused, not read
    } catch (const solver::InputFileError& e) {
      throw UsageError(std::string("token file: ") + e.what());
    }
    while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ')) t.pop_back();
    if (t.empty()) throw UsageError("token file " + token_file + " is empty");
    return t;
  }
  if (const char* env = std::getenv("SHPB_TOKEN"); env && *env) return env;
  return "";
}

runner::SceneOps served_scene_ops(const ServeFlags& f, const runner::SceneOps& ops) {
  // Over HTTP a scene names files only inside --input-dir (docs/scenes.md).
  runner::SceneOps served = ops;
  served.policy.limits = f.limits;
  if (f.input_dir.empty()) {
    served.policy.files_allowed = false;
    served.policy.refusal =
        "give the samples inline (\"samples\": [[time_us, stress_MPa], ...]) or start "
        "shpb serve with --input-dir DIR";
  } else {
    std::error_code ec;
    if (!fs::is_directory(f.input_dir, ec)) throw UsageError("--input-dir '" + f.input_dir + "': not a folder");
    served.policy.files_allowed = true;
    served.policy.base_dir = served.policy.root = fs::canonical(f.input_dir).string();
  }
  return served;
}

int serve_command(const ServeFlags& f, std::ostream& out, std::ostream& err, const runner::SceneOps& ops) {
  ServeOptions o = f.options;
  for (const auto& h : o.allow_hosts)
    if (h.empty() || h.size() > 253 || h.find_first_of(":/[] \t\r\n") != std::string::npos)
      throw UsageError("--allow-host expects a host name without port or scheme, got '" + h.substr(0, 60) + "'");
  o.token = read_token(f.token_file);
  const runner::SceneOps served = served_scene_ops(f, ops);
  return run_server(o, served, out, err);
}

int worker_command(const WorkerFlags& f, std::ostream& /*out*/, std::ostream& err, const runner::SceneOps& ops) {
  runner::WorkerOptions o = f.options;
  o.owner = worker_owner();
  if (f.tail_threads > 1 && !solver::threads_available())
    throw UsageError("--tail-threads: " + std::to_string(f.tail_threads) +
                     " needs a build with threads (cmake -DSHPB_THREADS=ON); this one runs each run on one thread");
  o.tail_threads = !solver::threads_available() ? 1
                   : f.tail_threads > 0         ? static_cast<int>(f.tail_threads)
                                                : usable_cpus();
  if (!f.server.empty()) return http_worker(f, o, err, ops);
  if (!f.token_file.empty()) throw UsageError("--token-file is for a worker with --server URL");
  runner::Store store(runner::resolve_data_dir(f.data), ops.results);
  // SQLite already waits 30 s for a lock on each call: ten minutes of that in a row is not contention.
  if (o.unavailable_limit_s <= 0) o.unavailable_limit_s = 600;
  return runner::run_worker(store.queue(), store.files(), ops, o, err);
}

}  // namespace shpb::api
