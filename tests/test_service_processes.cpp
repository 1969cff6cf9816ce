// Queue fault tests with real processes (the `shpb_fake` binary: the real service CLI over the fake
// solver) and a real SQLite file: kill -9, SIGSTOP, concurrent claimers, poison runs, dedup, cancel.
#include <gtest/gtest.h>

#include <map>
#include <set>
#include <sstream>

#include "runner/store.hpp"
#include "runner/store_schema.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"

using nlohmann::json;
using namespace shpb::testing;
using shpb::runner::Store;

namespace {

using Env = FakeEnv;

// The JSON answer of the last command (out.txt gathers every command's stdout).
json last_answer(const Env& e) {
  const auto lines = lines_of(e.out());
  return lines.empty() ? json() : json::parse(lines.back());
}

}  // namespace

TEST(Reliability, KilledWorkerRunIsRequeuedAfterLeaseExpiryAndFinishesOnce) {
  Env e;
  ASSERT_EQ(e.run({"study", "submit", e.study(fake_study({{{"sleep_s", 1.5}}})).string()}), 0);
  Store store(e.data(), fake_result_schema());
  const pid_t w1 = e.worker("1");
  ASSERT_TRUE(wait_until([&] { return store.reports().count_runs({"running"}) == 1; }, 10));
  // Wait for the dynamic run (run 2; the static reference is run 1 and takes no time) to be in flight.
  ASSERT_TRUE(wait_until([&] { return store.reports().run_state(2) == "running"; }, 10));
  ASSERT_TRUE(wait_until([&] { return e.executions()[2] == 1; }, 10));  // its child is computing
  kill_and_reap(w1);
  EXPECT_EQ(store.reports().run_state(2), "running");  // still leased to the dead worker
  const pid_t w2 = e.worker("1");
  ASSERT_TRUE(wait_until([&] { return store.reports().count_runs({"done"}) == 2; }, 15));
  kill(w2, SIGTERM);
  EXPECT_EQ(wait_exit(w2, 5), 0);
  const json info = *store.reports().run_info(2);
  EXPECT_EQ(info["state"], "done");
  EXPECT_EQ(info["attempts"], 2);
  EXPECT_EQ(info["result"]["attempt"], 2);
  EXPECT_EQ(e.executions()[2], 2);  // the killed attempt (whose child died with its worker) and the one that finished
  EXPECT_EQ(store.reports().count_runs({"running", "queued"}), 0);
  EXPECT_TRUE(fs::exists(store.files().h5_path(info["hash"])));
}

// SIGTERM to the worker and its child at once (what Slurm's scancel, time limit and preemption do to
// every process of a task): the run is handed back uncounted, however the two signals interleave,
// and the next worker's attempt is attempt 1. Twice, so that a counted attempt would show as 2.
TEST(Reliability, SigtermToTheWorkerAndItsChildTogetherHandsTheRunBackUncounted) {
  Env e;
  ASSERT_EQ(e.run({"study", "submit", e.study(fake_study({{{"sleep_s", 30.0}}})).string()}), 0);
  Store store(e.data(), fake_result_schema());
  for (int round = 1; round <= 2; ++round) {
    const pid_t w = e.worker("30");
    ASSERT_TRUE(wait_until([&] { return e.executions()[2] == round; }, 20));  // run 2's child is computing
    pid_t child = 0;
    for (const auto& l : lines_of(e.log())) {
      std::istringstream in(l);
      int64_t run = 0, attempt = 0;
      std::string token;
      in >> run >> token >> attempt >> child;
      EXPECT_EQ(attempt, 1) << l;
    }
    ASSERT_GT(child, 0);
    kill(child, SIGTERM);  // the child first, as when the task's signal reaches it before the worker's
    kill(w, SIGTERM);
    EXPECT_EQ(wait_exit(w, 15), 0) << slurp(e.err());
    const json info = *store.reports().run_info(2);
    EXPECT_EQ(info["state"], "queued") << round;
    EXPECT_EQ(info["attempts"], 0) << round;
    EXPECT_EQ(slurp(e.err()).find("killed by signal"), std::string::npos) << slurp(e.err());
  }
}

TEST(Reliability, KilledCoordinatorLeavesTheStudyFullyStoredOrAbsent) {
  Env e;
  json values = json::array();
  for (int i = 0; i < 3000; ++i) values.push_back(i);
  const json big = {{"base", {{"type", "fake"}}}, {"axes", {{{"path", "contact.beta_n"}, {"values", values}}}}};
  const fs::path file = e.study(big);
  // The kill times are fractions of this machine's own submit time (measured first, on a data
  // folder of its own), so kills land before, during and after the commit on a loaded machine too.
  Env calibration;
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(calibration.run({"study", "submit", calibration.study(big).string()}), 0);
  const double submit_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  int stored = 0, absent = 0, attempts = 0;
  for (double fraction : {0.0, 0.05, 0.15, 0.3, 0.5, 0.7, 0.85, 1.0, 1.3, -1.0}) {
    ++attempts;
    const pid_t pid = e.start({"study", "submit", file.string()});
    if (fraction < 0.0) {
      EXPECT_EQ(wait_exit(pid, 120), 0);  // the last one runs to its end: a stored study for sure
    } else {
      std::this_thread::sleep_for(std::chrono::duration<double>(fraction * submit_s));
      kill_and_reap(pid);
    }
    if (!fs::exists(e.data() / "shpb.sqlite")) {
      ++absent;
      continue;
    }
    Store store(e.data(), fake_result_schema());
    auto db = shpb::runner::open_store_db(store.files().db_path());  // a second connection, for raw checks
    auto st = db->prepare("SELECT s.id, (SELECT COUNT(*) FROM study_run WHERE study_id = s.id) FROM study s");
    int64_t studies = 0;
    while (st.step()) {
      ++studies;
      EXPECT_EQ(st.int64(1), 3001) << "study " << st.int64(0) << " is partially stored";  // 3000 runs + 1 reference
    }
    auto ic = db->prepare("PRAGMA integrity_check");
    ic.step();
    EXPECT_EQ(ic.text(0), "ok");
    EXPECT_EQ(store.reports().count_runs(), studies > 0 ? 3001 : 0);
    stored = static_cast<int>(studies);  // studies accumulate: the count so far
  }
  // Both outcomes must have been observed for the test to mean anything: the immediate kill
  // stores nothing, the last submit stores its study.
  EXPECT_GT(stored, 0);
  EXPECT_LT(stored, attempts);
  (void)absent;
}

TEST(Reliability, ManyConcurrentClaimersGiveEachAttemptExactlyOneHolder) {
  Env e;
  std::vector<json> fakes(60, json{{"sleep_s", 0.0}});
  ASSERT_EQ(e.run({"study", "submit", e.study(fake_study(fakes)).string()}), 0);
  std::vector<pid_t> workers;
  for (int i = 0; i < 12; ++i)
    workers.push_back(e.start({"worker", "--lease", "5", "--poll", "0.01", "--exit-when-idle"}));
  for (pid_t w : workers) EXPECT_EQ(wait_exit(w, 30), 0);
  Store store(e.data(), fake_result_schema());
  EXPECT_EQ(store.reports().count_runs({"done"}), 61);
  std::set<std::pair<int64_t, std::string>> holders;
  std::set<int64_t> pids;
  for (const auto& l : lines_of(e.log())) {
    std::istringstream in(l);
    int64_t run = 0, attempt = 0, pid = 0;
    std::string token;
    in >> run >> token >> attempt >> pid;
    EXPECT_TRUE(holders.insert({run, token}).second) << "two holders of run " << run << " token " << token;
    EXPECT_EQ(attempt, 1);
    pids.insert(pid);
  }
  EXPECT_EQ(holders.size(), 61u);  // every run executed exactly once
  const std::string err = slurp(e.err());
  EXPECT_EQ(err.find("busy"), std::string::npos) << err;
  EXPECT_EQ(err.find("locked"), std::string::npos) << err;
}

TEST(Reliability, PausedWorkerCannotOverwriteTheNewerResult) {
  Env e;
  ASSERT_EQ(e.run({"study", "submit", e.study(fake_study({{{"sleep_s", 1.0}}})).string()}), 0);
  Store store(e.data(), fake_result_schema());
  const pid_t a = e.worker("1");
  ASSERT_TRUE(wait_until([&] { return store.reports().run_state(2) == "running"; }, 10));
  kill(a, SIGSTOP);  // its child keeps computing and finishes; the worker cannot record or heartbeat
  const pid_t b = e.worker("1");
  ASSERT_TRUE(wait_until([&] { return store.reports().run_state(2) == "done"; }, 15));
  const json newer = *store.reports().run_info(2);
  EXPECT_EQ(newer["attempts"], 2);
  kill(a, SIGCONT);
  // a reaps its child and tries to complete: wait for its refusal, not for a fixed time.
  EXPECT_TRUE(wait_until([&] { return slurp(e.err()).find("result refused") != std::string::npos; }, 30));
  kill(a, SIGTERM);
  kill(b, SIGTERM);
  EXPECT_EQ(wait_exit(a, 5), 0);
  EXPECT_EQ(wait_exit(b, 5), 0);
  const json after = *store.reports().run_info(2);
  EXPECT_EQ(after["state"], "done");
  EXPECT_EQ(after["result"]["lease_token"], newer["result"]["lease_token"]);
  EXPECT_EQ(after["result"]["attempt"], 2);
  EXPECT_EQ(slurp(store.files().h5_path(after["hash"])),
            "token " + after["result"]["lease_token"].get<std::string>() + "\n");
  EXPECT_NE(slurp(e.err()).find("result refused"), std::string::npos);
}

TEST(Reliability, PoisonRunsAreRetriedUpToTheCapThenParkedWhileOthersFinish) {
  Env e;
  const json study = fake_study({{{"crash", true}},
                                 {{"hang", true}},
                                 {{"nan", true}},
                                 {{"throw", true}},
                                 json::object(),
                                 json::object(),
                                 json::object()},
                                /*max_attempts=*/2, /*timeout_s=*/0.5);
  EXPECT_EQ(e.run({"study", "run", e.study(study).string(), "--workers", "2", "--lease", "2"}, 40), 1);
  Store store(e.data(), fake_result_schema());
  const auto rows = store.reports().table_rows(1);
  ASSERT_EQ(rows.size(), 7u);
  const char* expect_error[] = {"signal 6", "timed out after 0.5 s",
                                "non-finite number in the result at /dynamic_strength_MPa", "fake solver failure"};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(rows[i].state, "failed");
    EXPECT_NE(rows[i].error.find(expect_error[i]), std::string::npos) << rows[i].error;
    EXPECT_EQ((*store.reports().run_info(rows[i].run_id))["attempts"], 2);
    EXPECT_EQ(e.executions()[rows[i].run_id], 2);
  }
  EXPECT_EQ((*store.reports().run_info(rows[0].run_id))["exit_status"], 134);
  EXPECT_EQ((*store.reports().run_info(rows[1].run_id))["exit_status"], 137);
  for (int i = 4; i < 7; ++i) {
    EXPECT_EQ(rows[i].state, "done");
    ASSERT_TRUE(rows[i].dynamic_strength_MPa);
    EXPECT_GT(*rows[i].dynamic_strength_MPa, 0);
    EXPECT_EQ(e.executions()[rows[i].run_id], 1);
  }
  EXPECT_EQ(store.reports().count_runs({"running", "queued"}), 0);
  EXPECT_NE(slurp(e.err()).find("4 of 8 runs failed"), std::string::npos) << slurp(e.err());
}

TEST(Reliability, ResubmittedOrOverlappingStudiesComputeNothingTwice) {
  Env e;
  const json a = {{"base", {{"type", "fake"}}}, {"axes", {{{"path", "specimen.seed"}, {"values", {1, 2, 3}}}}}};
  json b = a;
  b["axes"][0]["values"] = {2, 3, 4};
  ASSERT_EQ(e.run({"study", "run", e.study(a, "a.json").string()}), 0);
  ASSERT_EQ(e.run({"study", "run", e.study(a, "a.json").string()}), 0);
  ASSERT_EQ(e.run({"study", "run", e.study(b, "b.json").string()}), 0);
  const auto n = e.executions();
  EXPECT_EQ(n.size(), 8u);  // seeds 1-4: 4 dynamic runs + 4 static references
  for (const auto& [run, times] : n) EXPECT_EQ(times, 1) << "run " << run;
  Store store(e.data(), fake_result_schema());
  EXPECT_EQ(store.reports().table_rows(2).size(), 3u);
  EXPECT_EQ(store.reports().table_rows(3)[2].state, "done");
  EXPECT_NE(slurp(e.err()).find("(0 new)"), std::string::npos);
}

TEST(Reliability, CancelStopsQueuedAndRunningRunsAndRefusesLateCompletion) {
  Env e;
  ASSERT_EQ(e.run({"study", "submit", e.study(fake_study({{{"sleep_s", 30.0}}, {{"sleep_s", 30.0}}})).string()}), 0);
  Store store(e.data(), fake_result_schema());
  const pid_t w = e.worker("0.6");
  // Runs are claimed by predicted cost: run 3 (the larger beta'_n) first, run 2 stays queued.
  ASSERT_TRUE(wait_until([&] { return store.reports().run_state(3) == "running"; }, 10));
  ASSERT_EQ(e.run({"study", "cancel", "1"}), 0);
  EXPECT_EQ(store.reports().run_state(2), "cancelled");
  EXPECT_EQ(store.reports().run_state(3), "cancelled");
  // The worker notices at its next heartbeat (lease/3), kills the child and goes idle.
  ASSERT_TRUE(wait_until([&] { return slurp(e.err()).find("lease lost") != std::string::npos; }, 5));
  EXPECT_EQ(store.reports().run_state(3), "cancelled");
  EXPECT_EQ(wait_exit(w, 0.1), -1);  // the worker is alive
  kill(w, SIGTERM);
  EXPECT_EQ(wait_exit(w, 5), 0);
  EXPECT_EQ(e.executions()[2], 0);  // the queued run never started
}

TEST(Cli, StudyRunPrintsTheTableAndWritesExports) {
  Env e;
  const json study = {{"name", "mini"},
                      {"base", {{"type", "fake"}}},
                      {"rows", {{{"wave.preset", "wave1"}}, {{"wave.preset", "wave2"}}}},
                      {"axes", {{{"path", "specimen.seed"}, {"values", {1, 2}}}}}};
  ASSERT_EQ(e.run({"study", "run", e.study(study).string(), "--workers", "2"}), 0) << slurp(e.err());
  const std::string out = slurp(e.out());
  EXPECT_NE(out.find("| run | wave | beta'_n |"), std::string::npos) << out;
  EXPECT_NE(out.find("| wave2 | 0 | 0 | 2 | 20 | 10 |"), std::string::npos) << out;
  EXPECT_NE(out.find("DIF mean"), std::string::npos);  // two seeds per point: the summary table too
  for (const char* ext : {"csv", "md", "tex", "json", "svg"})
    EXPECT_TRUE(fs::exists(e.data() / "exports" / (std::string("study-1.") + ext))) << ext;
  const json j = json::parse(slurp(e.data() / "exports" / "study-1.json"));
  EXPECT_DOUBLE_EQ(j["runs"][0]["DIF"].get<double>(), 2.0);
  EXPECT_EQ(e.run({"study", "export", "1", "--format", "csv", "--out", (e.dir.path / "t.csv").string()}), 0);
  EXPECT_EQ(slurp(e.dir.path / "t.csv"), slurp(e.data() / "exports" / "study-1.csv"));
}

TEST(Cli, ErrorsExitNonZeroWithAOneLineReason) {
  Env e;
  EXPECT_EQ(e.run({"study", "submit", "x.json", "--bogus"}), 2);
  EXPECT_NE(slurp(e.err()).find("unknown flag --bogus"), std::string::npos);
  EXPECT_EQ(e.run({"study", "status", "42"}), 1);
  EXPECT_NE(slurp(e.err()).find("no study with id 42"), std::string::npos);
  EXPECT_EQ(e.run({"study", "submit", e.study({{"base", {{"type", "nope"}}}}).string()}), 2);  // an input error
  EXPECT_NE(slurp(e.err()).find("/base/type: "), std::string::npos);
  EXPECT_NE(slurp(e.err()).find("nothing stored"), std::string::npos);
  EXPECT_EQ(e.run({"study", "export", "1", "--format", "xls"}), 2);
  EXPECT_EQ(e.run({"serve", "--bind", "0.0.0.0", "--workers", "0"}), 2);
  EXPECT_NE(slurp(e.err()).find("needs a token"), std::string::npos);
  EXPECT_EQ(e.run({"worker", "--help"}), 0);
  EXPECT_EQ(e.run({"study", "--help"}), 0);
  EXPECT_EQ(e.run({"serve", "--help"}), 0);
}

TEST(Cli, AHostileStudyNameRunsNoCommandWhenItsFigureIsDrawn) {
  Env e;
  const fs::path marker = e.dir.path / "injected";
  const json study = {{"name", "x\" noenhanced; system(\"touch " + marker.string() + "\"); set title \"y"},
                      {"base", {{"type", "fake"}}}};
  ASSERT_EQ(e.run({"study", "run", e.study(study).string(), "--workers", "1"}), 0) << slurp(e.err());
  EXPECT_TRUE(fs::exists(e.data() / "exports" / "study-1.svg")) << slurp(e.err());
  EXPECT_FALSE(fs::exists(marker));
  EXPECT_NE(slurp(e.data() / "exports" / "study-1.svg").find("system(\"touch"), std::string::npos);  // shown as text
}

// A resubmitted study whose file changed is not a duplicate: the duplicate check compares what would
// run (the runs' hashes cover the file's content), so the new content runs and is what is read back.
TEST(Cli, AResubmittedStudyWhoseFileChangedIsNotADuplicate) {
  Env e;
  write_text(e.dir.path / "wave.csv", "0,0\n10,200\n");
  const json study = {{"name", "csv"}, {"base", {{"type", "fake"}, {"fake", {{"file", "wave.csv"}}}}}};
  const fs::path file = e.study(study);
  ASSERT_EQ(e.run({"study", "submit", file.string()}), 0) << slurp(e.err());
  EXPECT_EQ(last_answer(e), (json{{"id", 1}, {"runs", 2}, {"new_runs", 2}, {"requeued", 0}}));
  ASSERT_EQ(e.run({"study", "submit", file.string()}), 0);  // unchanged: the same study
  EXPECT_EQ(last_answer(e)["duplicate_of"], 1);
  write_text(e.dir.path / "wave.csv", "0,0\n10,600\n");
  ASSERT_EQ(e.run({"study", "submit", file.string()}), 0) << slurp(e.err());
  const json again = last_answer(e);
  EXPECT_FALSE(again.contains("duplicate_of")) << again;
  EXPECT_EQ(again["id"], 2);
  EXPECT_EQ(again["new_runs"], 1);  // the dynamic run; its static reference reads no file
  Store store(e.data(), fake_result_schema());
  const auto scene_of = [&](int64_t study_id) {
    for (const auto& row : store.reports().table_rows(study_id))
      return (*store.reports().run_info(row.run_id))["scene"];
    return json();
  };
  EXPECT_EQ(scene_of(1)["fake"]["file_text"], "0,0\n10,200\n");
  EXPECT_EQ(scene_of(2)["fake"]["file_text"], "0,0\n10,600\n");
  // Text that differs in spacing and key order only, for the same content: still a duplicate of 2.
  write_text(file, "{ \"base\": {\"fake\": {\"file\": \"wave.csv\"}, \"type\": \"fake\"},\n \"name\": \"csv\" }");
  ASSERT_EQ(e.run({"study", "submit", file.string()}), 0) << slurp(e.err());
  EXPECT_EQ(last_answer(e)["duplicate_of"], 2);
}

// A study nested 10^5 deep is an input error: exit 2, naming the path it was under.
TEST(Cli, ADeeplyNestedStudyExits2NamingItsPath) {
  Env e;
  write_text(e.dir.path / "deep.json", R"({"base": {"type": "fake"}, "max_attempts": )" + std::string(100000, '[') +
                                           std::string(100000, ']') + "}");
  EXPECT_EQ(e.run({"study", "submit", (e.dir.path / "deep.json").string()}), 2);
  const std::string err = slurp(e.err());
  EXPECT_NE(err.find("  /max_attempts/0/0/0/"), std::string::npos) << err;
  EXPECT_NE(err.find(": refused: nested deeper than 64 levels\n"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(e.data() / "shpb.sqlite"));
}
