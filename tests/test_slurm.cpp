// `shpb slurm`: the batch script it writes (every run), and, where a Slurm controller answers (CI
// starts a single-node one with .ci/start-slurm; the tests start nothing themselves), a real job array
// of `shpb_fake worker --server` tasks against a real `shpb_fake serve`: every run done exactly once,
// and a task cancelled mid-run (scancel) whose run another task finishes. Without Slurm those two
// skip, saying why.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <set>
#include <sstream>

#include "api/cli.hpp"
#include "tests/remote_test_util.hpp"

using nlohmann::json;
using namespace shpb::testing;
using shpb::runner::Store;

namespace {

// Runs a shell command: its stdout, and its exit status in *rc.
std::string sh(const std::string& cmd, int* rc = nullptr) {
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  char buf[512];
  while (p && fgets(buf, sizeof buf, p)) out += buf;
  const int st = p ? pclose(p) : -1;
  if (rc) *rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return out;
}

// "" when a controller answers, else why not.
std::string slurm_missing() {
  int rc = 0;
  sh("command -v sbatch >/dev/null 2>&1 && command -v sinfo >/dev/null 2>&1 && command -v scancel >/dev/null 2>&1",
     &rc);
  if (rc != 0) return "sbatch, sinfo or scancel is not on PATH (install slurm-wlm; .ci/run does)";
  sh("timeout 15 sinfo -h >/dev/null 2>&1", &rc);
  if (rc != 0) return "no Slurm controller answers sinfo (start one with .ci/start-slurm)";
  return "";
}

struct Cli {
  std::ostringstream out, err;
  int run(const std::vector<std::string>& args) { return shpb::api::run_cli(args, out, err, fake_scene_ops()); }
};

// `shpb_fake slurm ...` against r's server; the job id it printed ("" on failure).
std::string submit_array(Remote& r, int workers, const std::string& lease, const std::vector<std::string>& extra = {}) {
  const fs::path out = r.dir.path / "slurm.out", err = r.dir.path / "slurm.err";
  std::vector<std::string> args = {"slurm",         "1",
                                   "--workers",     std::to_string(workers),
                                   "--server",      r.url(),
                                   "--token-file",  r.token_file().string(),
                                   "--dir",         (r.dir.path / "slurm").string(),
                                   "--worker-data", (r.dir.path / "node-scratch").string(),
                                   "--lease",       lease};
  args.insert(args.end(), extra.begin(), extra.end());
  const pid_t p = spawn_fake(args, out, err, r.env());
  if (wait_exit(p, 60) != 0) {
    ADD_FAILURE() << "shpb slurm failed: " << slurp(err);
    return "";
  }
  return json::parse(slurp(out))["job_id"].get<std::string>();
}

bool job_gone(const std::string& job) { return sh("squeue -h -j " + job + " 2>/dev/null").empty(); }

// The owner string ("HOST pid N slurm JOB_TASK") of the task holding `run`, once its child computes.
std::string holder_of(Remote& r, int64_t run, const std::string& job) {
  std::string owner;
  wait_until(
      [&] {
        const auto s = r.get("/api/studies/1");
        if (s.status != 200) return false;
        const json held = json::parse(s.body)["held"];
        for (const auto& h : held)
          if (h["run_id"] == run && h["owner"].get<std::string>().find(" slurm " + job + "_") != std::string::npos &&
              r.executions()[run] >= 1) {
            owner = h["owner"];
            return true;
          }
        return false;
      },
      120);
  return owner;
}

std::string task_logs(Remote& r) { return sh("cat " + (r.dir.path / "slurm").string() + "/*.out"); }

}  // namespace

TEST(Slurm, DryRunPrintsTheScriptWithEveryWordQuoted) {
  TempDir d;
  write_text(d.path / "tok", "SECRET-TOKEN-42\n");
  fs::permissions(d.path / "tok", fs::perms::owner_read | fs::perms::owner_write);
  Cli c;
  ASSERT_EQ(c.run({"slurm", "7", "--workers", "3", "--partition", "debug", "--time", "1-02:30", "--cpus-per-task", "2",
                   "--server", "http://login1:8080", "--token-file", (d.path / "tok").string(), "--worker-data",
                   "/tmp/it's here", "--dir", (d.path / "jobs").string(), "--dry-run"}),
            0)
      << c.err.str();
  const std::string s = c.out.str();
  for (const std::string& line : std::vector<std::string>{
           "#!/bin/bash\n", "#SBATCH --job-name=shpb-study-7\n", "#SBATCH --array=0-2\n", "#SBATCH --cpus-per-task=2\n",
           "#SBATCH --partition=debug\n", "#SBATCH --time=1-02:30\n",
           "#SBATCH --output=" + (d.path / "jobs" / "shpb-study-7-%A_%a.out").string() + "\n"})
    EXPECT_NE(s.find(line), std::string::npos) << line << " not in\n" << s;
  EXPECT_FALSE(fs::exists(d.path / "jobs"));  // a dry run writes nothing
  // The exec line gives the worker exactly these words back through a shell.
  const std::string exec = s.substr(s.find("\nexec ") + 6);
  write_text(d.path / "words.sh", "printf '%s\\n' " + exec);
  const std::string words = sh("bash " + d.path.string() + "/words.sh");
  EXPECT_NE(words.find("\nworker\n--server\nhttp://login1:8080\n--token-file\n" + (d.path / "tok").string() +
                       "\n--data\n/tmp/it's here\n--lease\n30\n--exit-when-idle\n"),
            std::string::npos)
      << words;
  EXPECT_EQ(s.find("SECRET-TOKEN-42"), std::string::npos);  // the token itself is never in the script
}

TEST(Slurm, BadFlagsAreRefusedNamingTheFlagAndTheValue) {
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--time", "soon"}, "--time: 'soon' is not a Slurm time"},
      {{"--partition", "a b"}, "--partition: 'a b' is not a partition name"},
      {{"--server", "ftp://x"}, "--server: 'ftp://x' is not a server URL"},
      {{"--workers", "0"}, "--workers"},
      {{"--dir", "/tmp/a b"}, "--dir: '/tmp/a b' has characters an #SBATCH line cannot carry"},
      {{"--token-file", "/nonexistent/tok"}, "--token-file: cannot read '/nonexistent/tok'"},
      {{"--token-file", "/tmp"}, "--token-file: '/tmp' is not a regular file"},
      {{"--time", "10\n#SBATCH --mem=1"}, "--time: '10\\n#SBATCH --mem=1' is not a Slurm time"},
      {{"--partition", "a\tb"}, "--partition: 'a\\tb' is not a partition name"},
      {{"--mem", "4 GB"}, "--mem: '4 GB' is not a Slurm memory size"},
      {{"--lease", "7200"}, "--lease: 7200 s is longer than the 3600 s a server grants"},
  };
  for (const auto& [flags, message] : cases) {
    Cli c;
    std::vector<std::string> args = {"slurm", "1", "--workers", "2", "--server", "http://h:1", "--dry-run"};
    args.insert(args.end(), flags.begin(), flags.end());
    EXPECT_EQ(c.run(args), 2) << message;
    EXPECT_NE(c.err.str().find(message), std::string::npos) << c.err.str();
    const std::string err = c.err.str();
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << "one line: " << err;
    EXPECT_TRUE(c.out.str().empty());
  }
  Cli c;
  unsetenv("SHPB_SERVER");
  EXPECT_EQ(c.run({"slurm", "1", "--workers", "2", "--dry-run"}), 2);
  EXPECT_NE(c.err.str().find("--server URL is needed"), std::string::npos) << c.err.str();
}

TEST(Slurm, SubmitToAnUnreachableServerSubmitsNothing) {
  TempDir d;
  Cli c;
  EXPECT_EQ(c.run({"slurm", "1", "--workers", "2", "--server", "http://127.0.0.1:" + std::to_string(free_port()),
                   "--dir", (d.path / "jobs").string()}),
            1);
  EXPECT_NE(c.err.str().find("cannot reach"), std::string::npos) << c.err.str();
  EXPECT_FALSE(fs::exists(d.path / "jobs"));
}

TEST(Slurm, ArrayTasksDoEveryRunExactlyOnce) {
  if (const std::string why = slurm_missing(); !why.empty()) GTEST_SKIP() << why;
  Remote r;
  std::vector<json> fakes(8, json{{"sleep_s", 0.3}});
  ASSERT_EQ(r.submit(fake_study(fakes)), 0);  // 8 runs + 1 static reference
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  const std::string job = submit_array(r, 3, "5");
  ASSERT_FALSE(job.empty());
  Store store(r.data(), fake_result_schema());
  const bool done = wait_until([&] { return store.reports().count_runs({"done"}) == 9; }, 180);
  const bool drained = wait_until([&] { return job_gone(job); }, 120);  // --exit-when-idle: the tasks end
  if (!drained) sh("scancel " + job);
  ASSERT_TRUE(done) << sh("squeue; cat " + (r.dir.path / "slurm").string() + "/*.out");
  EXPECT_TRUE(drained);
  std::set<std::pair<int64_t, std::string>> held;
  for (const auto& l : lines_of(r.log())) {
    std::istringstream in(l);
    int64_t run = 0;
    std::string token;
    in >> run >> token;
    EXPECT_TRUE(held.insert({run, token}).second) << "two holders of run " << run << " token " << token;
  }
  EXPECT_EQ(held.size(), 9u);  // each run once
  for (const auto& [run, n] : r.executions()) EXPECT_EQ(n, 1) << "run " << run;
  int logs = 0;
  for (const auto& e : fs::directory_iterator(r.dir.path / "slurm")) logs += e.path().extension() == ".out";
  EXPECT_EQ(logs, 3);  // one per array task
}

TEST(Slurm, ACancelledTasksRunIsFinishedByAnother) {
  if (const std::string why = slurm_missing(); !why.empty()) GTEST_SKIP() << why;
  Remote r;
  ASSERT_EQ(r.submit(fake_study({{{"sleep_s", 6.0}}, {{"sleep_s", 0.2}}})), 0);  // run 2 long, run 3 short
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  const std::string job = submit_array(r, 2, "3");
  ASSERT_FALSE(job.empty());
  // Who holds run 2, by `study status`: "HOST pid N slurm JOB_TASK".
  const std::string owner = holder_of(r, 2, job);
  ASSERT_FALSE(owner.empty()) << sh("squeue");
  const std::string task = owner.substr(owner.find(" slurm ") + 7);
  int rc = 0;
  sh("scancel " + task, &rc);
  ASSERT_EQ(rc, 0);
  Store store(r.data(), fake_result_schema());
  const bool done = wait_until([&] { return store.reports().run_state(2) == "done"; }, 120);
  const bool drained = wait_until([&] { return job_gone(job); }, 120);
  if (!drained) sh("scancel " + job);
  ASSERT_TRUE(done) << sh("squeue; cat " + (r.dir.path / "slurm").string() + "/*.out");
  EXPECT_TRUE(drained);
  // Two executions of run 2 by two processes under two tokens; the stored result is the second's. The
  // cancelled task handed its run back uncounted: both executions were attempt 1, and so is the result.
  std::vector<std::pair<std::string, int64_t>> run2;  // (token, pid)
  for (const auto& l : lines_of(r.log())) {
    std::istringstream in(l);
    int64_t run = 0, attempt = 0, pid = 0;
    std::string token;
    in >> run >> token >> attempt >> pid;
    if (run == 2) run2.push_back({token, pid});
    EXPECT_EQ(attempt, 1) << l;
  }
  ASSERT_EQ(run2.size(), 2u);
  EXPECT_NE(run2[0].first, run2[1].first);
  EXPECT_NE(run2[0].second, run2[1].second);
  const json info = *store.reports().run_info(2);
  EXPECT_EQ(info["result"]["lease_token"], run2[1].first);
  EXPECT_EQ(info["attempts"], 1);
  EXPECT_EQ(info["result"]["attempt"], 1);
  EXPECT_EQ(task_logs(r).find("failed"), std::string::npos) << task_logs(r);
  EXPECT_EQ(store.reports().count_runs({"done"}), 3);
}

// A token file every user can read is refused (its token lets them drive the server); one its group
// can read is submitted with a warning; the script never holds the token.
TEST(Slurm, ATokenFileOthersCanReadIsRefused) {
  TempDir d;
  write_text(d.path / "tok", "SECRET\n");
  const auto run_with = [&](fs::perms mode, Cli& c) {
    fs::permissions(d.path / "tok", mode);
    return c.run({"slurm", "1", "--workers", "1", "--server", "http://h:1", "--token-file", (d.path / "tok").string(),
                  "--dry-run"});
  };
  using P = fs::perms;
  Cli world;
  EXPECT_EQ(run_with(P::owner_read | P::owner_write | P::group_read | P::others_read, world), 2);
  EXPECT_NE(world.err.str().find("can be read by every user (mode 0644)"), std::string::npos) << world.err.str();
  EXPECT_TRUE(world.out.str().empty());
  Cli group;
  EXPECT_EQ(run_with(P::owner_read | P::owner_write | P::group_read, group), 0) << group.err.str();
  EXPECT_NE(group.err.str().find("warning: --token-file '" + (d.path / "tok").string() +
                                 "' can be read by its group (mode 0640)"),
            std::string::npos)
      << group.err.str();
  Cli own;
  EXPECT_EQ(run_with(P::owner_read | P::owner_write, own), 0);
  EXPECT_TRUE(own.err.str().empty()) << own.err.str();
  EXPECT_EQ(own.out.str().find("SECRET"), std::string::npos);
}

// --worker-data: $NAME and ${NAME} expand on the node (single-quoted on the command line, as users
// write them), an unset one stops the task naming it, nothing else is evaluated; by default each user
// and job gets a folder of its own.
TEST(Slurm, WorkerDataExpandsItsVariablesOnTheNode) {
  TempDir d;
  const fs::path marker = d.path / "injected";
  const auto data_word = [&](const std::vector<std::string>& flags, const std::string& env, int* rc = nullptr) {
    Cli c;
    std::vector<std::string> args = {"slurm", "1", "--workers", "1", "--server", "http://h:1", "--dry-run"};
    args.insert(args.end(), flags.begin(), flags.end());
    EXPECT_EQ(c.run(args), 0) << c.err.str();
    const std::string s = c.out.str();
    write_text(d.path / "words.sh", "printf '%s\\n' " + s.substr(s.find("\nexec ") + 6));
    const std::string words = sh("env -i " + env + " bash " + d.path.string() + "/words.sh 2>&1", rc);
    const auto at = words.find("--data\n");
    return at == std::string::npos ? words : words.substr(at + 7, words.find('\n', at + 7) - at - 7);
  };
  EXPECT_EQ(data_word({"--worker-data", "/scratch/$USER/shpb-${SLURM_JOB_ID}_x"}, "USER=alice SLURM_JOB_ID=77"),
            "/scratch/alice/shpb-77_x");
  EXPECT_EQ(data_word({"--worker-data", "$TMPDIR/it's $ here"}, "TMPDIR=/local/job5"), "/local/job5/it's $ here");
  EXPECT_EQ(data_word({"--worker-data", "/s/$(touch " + marker.string() + ")`id`*"}, ""),
            "/s/$(touch " + marker.string() + ")`id`*");
  EXPECT_FALSE(fs::exists(marker));
  int rc = 0;
  const std::string unset = data_word({"--worker-data", "/scratch/$USER/shpb"}, "", &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(unset.find("USER: USER is not set on this node (shpb slurm --worker-data)"), std::string::npos) << unset;
  const std::string user = sh("id -un");
  EXPECT_EQ(data_word({}, "TMPDIR=/local SLURM_ARRAY_JOB_ID=41 SLURM_JOB_ID=42"),
            "/local/shpb-worker-" + user.substr(0, user.size() - 1) + "-41");
  EXPECT_EQ(data_word({}, "SLURM_JOB_ID=42"), "/tmp/shpb-worker-" + user.substr(0, user.size() - 1) + "-42");
}

// A study with nothing queued or running submits no array, and says so.
TEST(Slurm, AStudyWithNoUnfinishedRunSubmitsNothing) {
  Remote r;
  ASSERT_EQ(r.submit(fake_study({json::object()})), 0);
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  ASSERT_EQ(r.post("/api/studies/1/cancel", json::object()).status, 200);
  Cli c;
  EXPECT_EQ(c.run({"slurm", "1", "--workers", "2", "--server", r.url(), "--token-file", r.token_file().string(),
                   "--dir", (r.dir.path / "jobs").string()}),
            0)
      << c.err.str();
  EXPECT_NE(c.err.str().find("study 1 has no queued or running runs"), std::string::npos) << c.err.str();
  EXPECT_NE(c.err.str().find("nothing submitted"), std::string::npos) << c.err.str();
  const json out = json::parse(c.out.str());
  EXPECT_TRUE(out["job_id"].is_null());
  EXPECT_EQ(out["unfinished_runs"], 0);
  EXPECT_FALSE(fs::exists(r.dir.path / "jobs"));
}

// A task killed at its time limit (Slurm: SIGTERM to every process of the task, then SIGKILL) hands
// its run back uncounted, like a scancel: queued again with no attempt spent. About 75 s: Slurm's
// shortest limit is a minute, checked every 30 s.
TEST(Slurm, ATaskAtItsTimeLimitHandsItsRunBackUncounted) {
  if (const std::string why = slurm_missing(); !why.empty()) GTEST_SKIP() << why;
  Remote r;
  json study = fake_study({{{"sleep_s", 600.0}}});  // run 2 outlives the task's time limit
  study["timeout_s"] = 900;
  ASSERT_EQ(r.submit(study), 0);
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  const std::string job = submit_array(r, 1, "5", {"--time", "1"});
  ASSERT_FALSE(job.empty());
  ASSERT_FALSE(holder_of(r, 2, job).empty()) << sh("squeue");
  const bool ended = wait_until([&] { return job_gone(job); }, 180);
  if (!ended) sh("scancel " + job);
  ASSERT_TRUE(ended) << sh("squeue");
  const std::string logs = task_logs(r);
  EXPECT_NE(logs.find("DUE TO TIME LIMIT"), std::string::npos) << logs;
  EXPECT_EQ(logs.find("failed"), std::string::npos) << logs;
  Store store(r.data(), fake_result_schema());
  const json info = *store.reports().run_info(2);
  EXPECT_EQ(info["state"], "queued") << info.dump();
  EXPECT_EQ(info["attempts"], 0) << info.dump();
  EXPECT_EQ(r.executions()[2], 1);
}
