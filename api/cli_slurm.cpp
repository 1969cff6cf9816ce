// api/cli_slurm: see cli_slurm.hpp. The checks of the #SBATCH values, the script, the flags, then the
// body (check the study on the server, write the script, sbatch it).
#include "api/cli_slurm.hpp"

#include <httplib.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <regex>
#include <sstream>
#include <sys/stat.h>
#include <sys/wait.h>

#include "api/cli_flags.hpp"
#include "api/service_cli.hpp"
#include "runner/http_queue.hpp"

namespace shpb::api {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

// A word for a POSIX shell: single quotes, each ' written as '\''.
std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// A value as an error shows it: quoted, control characters escaped (a newline as \n, never a line
// break of its own), at most 80 bytes.
std::string shown(const std::string& v) {
  std::string out = "'";
  for (std::size_t i = 0; i < v.size() && i < 80; ++i) {
    const unsigned char c = static_cast<unsigned char>(v[i]);
    if (c == '\n') out += "\\n";
    else if (c == '\r') out += "\\r";
    else if (c == '\t') out += "\\t";
    else if (c < 0x20 || c == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    } else out += static_cast<char>(c);
  }
  return out + (v.size() > 80 ? "...'" : "'");
}

// A value that can stand on an #SBATCH line as it is (sbatch splits those lines itself, no shell).
void check_sbatch_path(const std::string& flag, const std::string& value) {
  static const std::regex ok(R"(^[A-Za-z0-9_./+,@=:-]+$)");
  if (!std::regex_match(value, ok))
    throw UsageError(flag + ": " + shown(value) +
                     " has characters an #SBATCH line cannot carry (expected letters, digits and _ . / + , @ = : -)");
}

// --worker-data as one shell word: literal text single-quoted, each $NAME or ${NAME} expanded on the
// node as "${NAME:?...}" (an unset or empty variable stops the task, naming it). Nothing else expands:
// no command substitution, no globbing, no other parameter forms.
std::string expanding_word(const std::string& s) {
  static const std::regex name(R"(^\$(\{([A-Za-z_][A-Za-z0-9_]*)\}|([A-Za-z_][A-Za-z0-9_]*)))");
  std::string word, literal;
  const auto flush = [&] {
    if (!literal.empty()) word += shell_quote(literal);
    literal.clear();
  };
  for (std::size_t i = 0; i < s.size();) {
    std::smatch m;
    const std::string rest = s.substr(i);
    if (s[i] == '$' && std::regex_search(rest, m, name)) {
      const std::string var = m[2].matched ? m[2].str() : m[3].str();
      flush();
      word += "\"${" + var + ":?" + var + " is not set on this node (shpb slurm --worker-data)}\"";
      i += static_cast<std::size_t>(m.length(0));
    } else {
      literal += s[i++];
    }
  }
  flush();
  return word.empty() ? "''" : word;
}

// The token file the tasks will read: readable, a regular file, not readable by every user (the token
// lets its holder submit and complete runs). A file its group can read is only warned about.
void check_token_file(const std::string& file, std::ostream& err) {
  struct stat st {};
  if (::stat(file.c_str(), &st) != 0 || !std::ifstream(file))
    throw UsageError("--token-file: cannot read " + shown(file));
  if (!S_ISREG(st.st_mode)) throw UsageError("--token-file: " + shown(file) + " is not a regular file");
  char mode[8];
  std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
  if (st.st_mode & S_IROTH)
    throw UsageError("--token-file: " + shown(file) + " can be read by every user (mode " + mode +
                     "), and its token lets them use the server: chmod 600 it");
  if (st.st_mode & S_IRGRP)
    err << "shpb slurm: warning: --token-file " << shown(file) << " can be read by its group (mode " << mode
        << "); chmod 600 it unless the group is meant to hold the token\n";
}

std::string server_url(const SlurmFlags& f) {
  std::string url = f.server;
  if (url.empty())
    if (const char* env = std::getenv("SHPB_SERVER"); env && *env) url = env;
  if (url.empty())
    throw UsageError(
        "--server URL is needed (or $SHPB_SERVER): the address at which the compute nodes reach shpb serve, e.g. "
        "http://login1:8080");
  std::string why;
  if (!runner::parse_server_url(url, why)) throw UsageError("--server: " + why);
  return url;
}

}  // namespace

std::string slurm_script(const SlurmFlags& f, const std::string& exe) {
  static const std::regex partition(R"(^[A-Za-z0-9_.-]+(,[A-Za-z0-9_.-]+)*$)");
  // Slurm's time formats: M, M:S, H:M:S, D-H, D-H:M, D-H:M:S, or UNLIMITED.
  static const std::regex time(
      R"(^([0-9]+|[0-9]+:[0-9]{1,2}|[0-9]+:[0-9]{1,2}:[0-9]{1,2}|[0-9]+-[0-9]{1,2}(:[0-9]{1,2}){0,2}|UNLIMITED|unlimited|infinite|INFINITE)$)");
  static const std::regex mem(R"(^[0-9]{1,12}[KMGT]?$)");
  if (!f.partition.empty() && !std::regex_match(f.partition, partition))
    throw UsageError("--partition: " + shown(f.partition) +
                     " is not a partition name (expected letters, digits, _ . -, comma-separated)");
  if (!f.time.empty() && !std::regex_match(f.time, time))
    throw UsageError("--time: " + shown(f.time) +
                     " is not a Slurm time (expected MINUTES, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS)");
  if (!f.mem.empty() && !std::regex_match(f.mem, mem))
    throw UsageError("--mem: " + shown(f.mem) +
                     " is not a Slurm memory size (expected MEGABYTES or a number with K, M, G or T)");
  if (f.lease_s > runner::kMaxLease_s) {
    std::ostringstream why;
    why << "--lease: " << f.lease_s << " s is longer than the " << runner::kMaxLease_s
        << " s a server grants (every claim would be refused): expected at most " << runner::kMaxLease_s;
    throw UsageError(why.str());
  }
  const std::string url = server_url(f);
  const fs::path dir = fs::absolute(f.dir).lexically_normal();
  check_sbatch_path("--dir", dir.string());
  const std::string name = "shpb-study-" + std::to_string(f.study);

  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# Workers for study " << f.study << " of " << url << ", written by `shpb slurm`: each array task is one\n"
    << "# `shpb worker --server` that exits when nothing is queued or running. A task killed by Slurm loses\n"
    << "# nothing: its lease expires (or it gives its run back on SIGTERM) and the run is requeued.\n"
    << "#SBATCH --job-name=" << name << "\n"
    << "#SBATCH --array=0-" << f.workers - 1 << "\n"
    << "#SBATCH --ntasks=1\n"
    << "#SBATCH --cpus-per-task=" << f.cpus_per_task << "\n";
  if (!f.partition.empty()) s << "#SBATCH --partition=" << f.partition << "\n";
  if (!f.time.empty()) s << "#SBATCH --time=" << f.time << "\n";
  if (!f.mem.empty()) s << "#SBATCH --mem=" << f.mem << "\n";
  s << "#SBATCH --output=" << (dir / (name + "-%A_%a.out")).string() << "\n";
  std::ostringstream lease;
  lease << f.lease_s;
  std::vector<std::string> words = {exe, "worker", "--server", url};
  if (!f.token_file.empty()) {
    words.push_back("--token-file");
    words.push_back(fs::absolute(f.token_file).lexically_normal().string());
  }
  s << "exec";
  for (const auto& w : words) s << " " << shell_quote(w);
  // The scratch folder: the user's, with its variables expanded on the node, or one per user and job.
  s << " '--data' "
    << (f.worker_data.empty()
            ? std::string("\"${TMPDIR:-/tmp}/shpb-worker-$(id -un)-${SLURM_ARRAY_JOB_ID:-$SLURM_JOB_ID}\"")
            : expanding_word(f.worker_data));
  for (const std::string& w : std::vector<std::string>{"--lease", lease.str(), "--exit-when-idle"})
    s << " " << shell_quote(w);
  s << "\n";
  return s.str();
}

void declare_slurm(CLI::App& app, SlurmFlags& f) {
  add_integer(app, "STUDY_ID", f.study, 1, INT64_MAX, "study id on the server")->required();
  add_integer(app, "--workers", f.workers, 1, 10000, "array tasks, one worker each")->required();
  app.add_option("--partition", f.partition, "Slurm partition (default: the cluster's)")->type_name("P");
  app.add_option("--time", f.time, "time limit of each task (MM, HH:MM:SS, D-HH:MM, ...)")->type_name("T");
  app.add_option("--mem", f.mem, "memory of each task (MB, or with K, M, G, T: 4G)")->type_name("M");
  add_integer(app, "--cpus-per-task", f.cpus_per_task, 1, 1024, "CPUs of each task")->default_str("1");
  app.add_option("--server", f.server, "URL of shpb serve as the nodes reach it (else $SHPB_SERVER)")->type_name("URL");
  app.add_option("--token-file", f.token_file, "bearer token file the tasks read (shared file system)")
      ->type_name("FILE");
  app.add_option("--worker-data", f.worker_data,
                 "each task's scratch and packing cache on its node; $USER, $TMPDIR, $SLURM_JOB_ID ... expand there "
                 "(single-quote them)")
      ->type_name("DIR")
      ->default_str("${TMPDIR:-/tmp}/shpb-worker-USER-JOB");
  app.add_option("--dir", f.dir, "folder of the script and of the tasks' logs (shared file system)")
      ->type_name("DIR")
      ->capture_default_str();
  add_number(app, "--lease", f.lease_s, NumberKind::seconds, "lease of each claim (at most 3600)")->default_str("30");
  app.add_flag("--dry-run", f.dry_run, "print the script; check nothing on the server, submit nothing");
  app.footer(
      "Writes DIR/shpb-study-ID.sbatch and submits it (sbatch --parsable); prints\n"
      "{\"job_id\", \"array\", \"script\", \"server\", \"unfinished_runs\"}. shpb study status shows which\n"
      "host and Slurm task holds each running run.");
}

int slurm_command(const SlurmFlags& f, std::ostream& out, std::ostream& err, const runner::SceneOps& /*ops*/) {
  if (!f.token_file.empty()) check_token_file(f.token_file, err);
  const std::string exe = fs::canonical("/proc/self/exe").string();
  const std::string script = slurm_script(f, exe);
  if (f.dry_run) {
    out << script;
    return 0;
  }
  // The study must exist on the server the workers will talk to.
  const std::string url = server_url(f);
  std::string why;
  const runner::ServerUrl u = *runner::parse_server_url(url, why);
  httplib::Client client(u.scheme_host_port);
  client.set_connection_timeout(std::chrono::seconds(5));
  const std::string token = read_token(f.token_file);
  if (!token.empty()) client.set_bearer_token_auth(token);
  const auto res = client.Get(u.prefix + "/api/studies/" + std::to_string(f.study));
  if (!res) {
    err << "shpb slurm: cannot reach " << url << " (" << httplib::to_string(res.error()) << "); nothing submitted\n";
    return 1;
  }
  if (res->status != 200) {
    err << "shpb slurm: " << url << " answers HTTP " << res->status << " for study " << f.study << ": "
        << res->body.substr(0, 300) << "; nothing submitted\n";
    return 1;
  }
  const json status = json::parse(res->body);
  const int64_t unfinished = status["counts"]["queued"].get<int64_t>() + status["counts"]["running"].get<int64_t>();
  if (unfinished == 0) {
    err << "shpb slurm: study " << f.study << " has no queued or running runs (" << status["counts"].dump()
        << "); nothing submitted (shpb study retry " << f.study << " queues its failed runs again)\n";
    out << json{{"job_id", nullptr}, {"array", nullptr}, {"script", nullptr}, {"server", url}, {"unfinished_runs", 0}}
               .dump()
        << "\n";
    return 0;
  }

  const fs::path dir = fs::absolute(f.dir).lexically_normal();
  fs::create_directories(dir);
  const fs::path file = dir / ("shpb-study-" + std::to_string(f.study) + ".sbatch");
  {
    std::ofstream o(file);
    o << script;
    if (!o) throw std::runtime_error("cannot write " + file.string());
  }
  FILE* p = popen(("sbatch --parsable " + shell_quote(file.string()) + " 2>&1").c_str(), "r");
  if (!p) throw std::runtime_error("cannot start sbatch");
  std::string text;
  std::array<char, 512> buf{};
  while (fgets(buf.data(), buf.size(), p)) text += buf.data();
  const int st = pclose(p);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) {
    const bool missing = WIFEXITED(st) && WEXITSTATUS(st) == 127;
    err << "shpb slurm: "
        << (missing ? std::string("sbatch not found on PATH (is Slurm installed here? --dry-run prints the script)")
                    : "sbatch refused " + file.string() + ": " + text)
        << "\n";
    return 1;
  }
  const std::string job = text.substr(0, text.find(';'));  // "JOB" or "JOB;CLUSTER"
  out << json{{"job_id", job},
              {"array", "0-" + std::to_string(f.workers - 1)},
              {"script", file.string()},
              {"server", url},
              {"unfinished_runs", unfinished}}
             .dump()
      << "\n";
  return 0;
}

}  // namespace shpb::api
