// The HTTP queue's fault tests with real processes: a real `shpb_fake serve` on a loopback port over a
// real SQLite file, and remote `shpb_fake worker --server` processes over the fake solver. A worker
// killed with SIGKILL mid-run, the server killed and restarted under running workers, a worker that
// completes after its lease was given to another, a partial HDF5 upload, a wrong token, and 32
// concurrent HTTP workers. Every wait polls a state with a generous deadline.
#include <gtest/gtest.h>

#include <set>
#include <sstream>

#include <httplib.h>

#include <thread>

#include "runner/http_queue.hpp"
#include "tests/remote_test_util.hpp"

using nlohmann::json;
using namespace shpb::testing;
using shpb::runner::Store;

namespace {

bool alive(pid_t pid) {
  int st = 0;
  return waitpid(pid, &st, WNOHANG) == 0;
}

// (run, token) -> lines of the fake log, and whether any pair was held twice.
std::set<std::pair<int64_t, std::string>> holders(const Remote& r, bool& duplicate) {
  std::set<std::pair<int64_t, std::string>> out;
  duplicate = false;
  for (const auto& l : lines_of(r.log())) {
    std::istringstream in(l);
    int64_t run = 0;
    std::string token;
    in >> run >> token;
    if (!out.insert({run, token}).second) duplicate = true;
  }
  return out;
}

// The delays of a worker's "retrying in X s" lines, in order.
std::vector<double> retry_delays(const fs::path& err) {
  std::vector<double> out;
  for (const auto& l : lines_of(err)) {
    const auto at = l.find("retrying in ");
    if (at != std::string::npos) out.push_back(std::stod(l.substr(at + 12)));
  }
  return out;
}

}  // namespace

TEST(RemoteWorkers, KilledMidRunTheRunIsRequeuedAndFinishedByAnother) {
  Remote r;
  ASSERT_EQ(r.submit(fake_study({{{"sleep_s", 1.5}}})), 0);
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  Store store(r.data(), fake_result_schema());
  const pid_t w1 = r.worker(1, "1");
  ASSERT_TRUE(wait_until([&] { return r.executions()[2] == 1; }, 20));  // run 2's child is computing
  kill_and_reap(w1);
  r.forget(w1);
  EXPECT_EQ(store.reports().run_state(2), "running");  // still leased to the dead worker
  // Run 2, requeued, is then the only queued run: the server says so (queued_after 0) and the
  // worker gives it its tail threads.
  r.worker(2, "1", {"--tail-threads", std::to_string(TAIL_THREADS)});  // 1 in a build without threads
  ASSERT_TRUE(wait_until([&] { return store.reports().run_state(2) == "done"; }, 30)) << slurp(r.worker_err(2));
  const json info = *store.reports().run_info(2);
  EXPECT_EQ(info["attempts"], 2);
  EXPECT_EQ(info["result"]["attempt"], 2);
  EXPECT_EQ(info["result"]["threads"], TAIL_THREADS);
  EXPECT_EQ(r.executions()[2], 2);
  EXPECT_EQ(slurp(store.files().h5_path(info["hash"])),
            "token " + info["result"]["lease_token"].get<std::string>() + "\n");
}

TEST(RemoteWorkers, ServerRestartedUnderRunningWorkersTheyBackOffAndCarryOn) {
  Remote r;
  std::vector<json> fakes(6, json{{"sleep_s", 0.4}});
  ASSERT_EQ(r.submit(fake_study(fakes)), 0);  // 6 runs and their shared static reference
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  Store store(r.data(), fake_result_schema());
  const pid_t a = r.worker(1, "4"), b = r.worker(2, "4");
  ASSERT_TRUE(wait_until([&] { return store.reports().count_runs({"done"}) >= 2; }, 30));
  r.kill_server();
  // Both notice (a claim or a result that finds no server) and back off; the server stays down until
  // one of them has waited three times.
  ASSERT_TRUE(wait_until(
      [&] {
        return retry_delays(r.worker_err(1)).size() >= 1 && retry_delays(r.worker_err(2)).size() >= 1 &&
               std::max(retry_delays(r.worker_err(1)).size(), retry_delays(r.worker_err(2)).size()) >= 3;
      },
      30))
      << slurp(r.worker_err(1)) << slurp(r.worker_err(2));
  for (int i : {1, 2}) {
    const std::vector<double> d = retry_delays(r.worker_err(i));
    EXPECT_LE(d[0], 0.25 * 1.2 + 0.005) << slurp(r.worker_err(i));  // from 0.25 s, jitter +-20 %, printed to 0.01 s
    if (d.size() >= 3) {
      EXPECT_GE(d[2], 1.0 * 0.8 - 0.005) << slurp(r.worker_err(i));  // doubled twice
    }
  }
  EXPECT_TRUE(alive(a));
  EXPECT_TRUE(alive(b));
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  ASSERT_TRUE(wait_until([&] { return store.reports().count_runs({"done"}) == 7; }, 60))
      << slurp(r.worker_err(1)) << slurp(r.worker_err(2));
  EXPECT_TRUE(alive(a)) << slurp(r.worker_err(1));
  EXPECT_TRUE(alive(b)) << slurp(r.worker_err(2));
  EXPECT_EQ(store.reports().count_runs({"queued", "running", "failed"}), 0);
  bool duplicate = false;
  holders(r, duplicate);
  EXPECT_FALSE(duplicate) << "an attempt was held twice";
  for (const auto& [run, n] : r.executions()) EXPECT_LE(n, 2) << "run " << run;  // at most one lost to the restart
  kill(a, SIGTERM);
  kill(b, SIGTERM);
  EXPECT_EQ(wait_exit(a, 15), 0);
  EXPECT_EQ(wait_exit(b, 15), 0);
  r.forget(a);
  r.forget(b);
}

TEST(RemoteWorkers, ACompletionAfterTheLeaseWentToAnotherIsRefused) {
  Remote r;
  ASSERT_EQ(r.submit(fake_study({{{"sleep_s", 1.0}}})), 0);
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  Store store(r.data(), fake_result_schema());
  const pid_t a = r.worker(1, "1");
  ASSERT_TRUE(wait_until([&] { return r.executions()[2] == 1; }, 20));
  kill(a, SIGSTOP);  // its child finishes; the worker can neither heartbeat nor record
  const pid_t b = r.worker(2, "1");
  ASSERT_TRUE(wait_until([&] { return store.reports().run_state(2) == "done"; }, 30)) << slurp(r.worker_err(2));
  const json newer = *store.reports().run_info(2);
  EXPECT_EQ(newer["attempts"], 2);
  kill(a, SIGCONT);
  ASSERT_TRUE(wait_until([&] { return slurp(r.worker_err(1)).find("result refused") != std::string::npos; }, 20))
      << slurp(r.worker_err(1));
  const json after = *store.reports().run_info(2);
  EXPECT_EQ(after["result"]["lease_token"], newer["result"]["lease_token"]);
  EXPECT_EQ(after["result"]["attempt"], 2);
  EXPECT_EQ(slurp(store.files().h5_path(after["hash"])),
            "token " + after["result"]["lease_token"].get<std::string>() + "\n");
  EXPECT_TRUE(fs::is_empty(store.files().tmp_dir()));  // the stale upload was not kept
  kill(a, SIGTERM);
  kill(b, SIGTERM);
  EXPECT_EQ(wait_exit(a, 15), 0);
  EXPECT_EQ(wait_exit(b, 15), 0);
  r.forget(a);
  r.forget(b);
}

TEST(RemoteWorkers, APartialUploadIsRefusedAndStoresNothing) {
  Remote r;
  r.server_extra = {"--max-upload", "100000", "--max-body", "4096"};
  ASSERT_EQ(r.submit(fake_study({json::object()})), 0);
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  Store store(r.data(), fake_result_schema());
  const auto claim = r.post("/api/queue/claim", {{"owner", "test"}, {"lease_s", 60}});
  ASSERT_EQ(claim.status, 200) << claim.body;
  const json c = json::parse(claim.body)["claim"];
  const std::string run = "/api/queue/runs/" + std::to_string(c["run_id"].get<int64_t>());
  const std::string token = c["token"].get<std::string>();

  // 1000 of the 50000 bytes announced, then the connection is closed.
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(r.port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(connect(s, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  const std::string head = "PUT " + run + "/h5?token=" + token +
                           " HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " + r.token +
                           "\r\nContent-Length: 50000\r\n\r\n" + std::string(1000, 'h');
  ASSERT_EQ(send(s, head.data(), head.size(), 0), static_cast<ssize_t>(head.size()));
  ASSERT_TRUE(wait_until(
      [&] {  // the server is receiving it into a part file
        for (const auto& e : fs::directory_iterator(store.files().tmp_dir()))
          if (e.path().string().find(".part") != std::string::npos) return true;
        return false;
      },
      10));
  close(s);
  ASSERT_TRUE(wait_until([&] { return fs::is_empty(store.files().tmp_dir()); }, 10));  // deleted, not staged
  const auto complete = r.post(run + "/complete", {{"token", c["token"]}, {"result", json::object()}, {"h5", true}});
  EXPECT_EQ(complete.status, 400);
  EXPECT_NE(complete.body.find("no HDF5 upload"), std::string::npos) << complete.body;
  EXPECT_EQ(store.reports().run_state(c["run_id"]), "running");
  EXPECT_TRUE(fs::is_empty(store.files().root() / "runs"));

  // Over the limits: 413 before the body is read, nothing stored.
  EXPECT_EQ(r.put(run + "/h5?token=" + token, std::string(100001, 'x')).status, 413);
  EXPECT_EQ(r.post("/api/studies", json{{"name", std::string(5000, 'n')}}).status, 413);
  EXPECT_TRUE(fs::is_empty(store.files().tmp_dir()));
  // The run itself is unharmed: a whole upload and its complete are taken.
  EXPECT_EQ(r.put(run + "/h5?token=" + token, "whole").status, 200);
  EXPECT_EQ(
      r.post(run + "/complete", {{"token", c["token"]}, {"result", {{"peak_stress_MPa", 3}}}, {"h5", true}}).status,
      200);
  EXPECT_EQ(slurp(store.files().h5_path((*store.reports().run_info(c["run_id"]))["hash"])), "whole");
}

// The claim says the server's upload limit, so a worker does not send an HDF5 file the server would
// refuse (413) before reading it: it records the attempt as failed, saying why, and carries on.
TEST(RemoteWorkers, AnHdf5FileOverTheServersUploadLimitIsAFailedAttemptNotSent) {
  Remote r;
  r.server_extra = {"--max-upload", "100000"};
  ASSERT_EQ(r.submit(fake_study({{{"h5_bytes", 8000000}}}, 2)), 0);
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  Store store(r.data(), fake_result_schema());
  const pid_t a = r.worker(1, "30");
  ASSERT_TRUE(wait_until([&] { return store.reports().run_state(2) == "failed"; }, 60)) << slurp(r.worker_err(1));
  const json info = *store.reports().run_info(2);
  EXPECT_EQ(info["attempts"], 2);
  EXPECT_EQ(r.executions()[2], 2);
  const std::string why = "HDF5 file of 8000000 bytes exceeds the server's upload limit of 100000 bytes";
  EXPECT_NE(info.dump().find(why), std::string::npos) << info.dump();
  EXPECT_NE(slurp(r.worker_err(1)).find(why), std::string::npos) << slurp(r.worker_err(1));
  EXPECT_EQ(slurp(r.worker_err(1)).find("server unavailable"), std::string::npos) << slurp(r.worker_err(1));
  EXPECT_TRUE(alive(a)) << slurp(r.worker_err(1));
  EXPECT_EQ(store.reports().run_state(1), "done");  // the static reference's small file was taken
  EXPECT_TRUE(fs::is_empty(store.files().tmp_dir()));
  kill(a, SIGTERM);
  EXPECT_EQ(wait_exit(a, 15), 0);
  r.forget(a);
}

namespace {

// The bytes process `pid` has handed to write-like system calls (sockets included): /proc/PID/io.
long long written_bytes(pid_t pid) {
  for (const auto& l : lines_of("/proc/" + std::to_string(pid) + "/io"))
    if (l.rfind("wchar:", 0) == 0) return std::stoll(l.substr(6));
  return -1;
}

// Waits until worker 1 (pid a) says it retries run 2's upload, or has died.
bool upload_retried_or_dead(const Remote& r, pid_t a) {
  return wait_until(
      [&] {
        return slurp(r.worker_err(1)).find("upload of run 2's HDF5 file: server unavailable") != std::string::npos ||
               !alive(a);
      },
      30);
}

}  // namespace

// A server killed while a worker is sending it an HDF5 file: the send fails, the worker retries as
// for any server that is away, and sends the whole file again once the server is back.
TEST(RemoteWorkers, AServerKilledMidUploadGetsTheWholeFileOnceItIsBack) {
  Remote r;
  // The fake sleeps before it writes its 64 MB file: time to stop the server first.
  ASSERT_EQ(r.submit(fake_study({{{"h5_bytes", 64000000}, {"sleep_s", 3.0}}}, 2)), 0);
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  Store store(r.data(), fake_result_schema());
  const pid_t a = r.worker(1, "60");
  ASSERT_TRUE(wait_until([&] { return r.executions()[2] == 1; }, 30)) << slurp(r.worker_err(1));
  kill(r.server, SIGSTOP);  // it reads nothing more: the upload fills the socket buffers and waits
  const long long before = written_bytes(a);
  ASSERT_GE(before, 0);
  ASSERT_TRUE(wait_until([&] { return written_bytes(a) >= before + 1000000; }, 30)) << slurp(r.worker_err(1));
  r.kill_server();  // SIGKILL: its sockets close under the waiting send
  ASSERT_TRUE(upload_retried_or_dead(r, a)) << slurp(r.worker_err(1));
  ASSERT_TRUE(alive(a)) << "the worker died: " << slurp(r.worker_err(1));
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  ASSERT_TRUE(wait_until([&] { return store.reports().run_state(2) == "done"; }, 60)) << slurp(r.worker_err(1));
  EXPECT_TRUE(alive(a)) << slurp(r.worker_err(1));
  const json info = *store.reports().run_info(2);
  EXPECT_EQ(fs::file_size(store.files().h5_path(info["hash"])), 64000000u);
  kill(a, SIGTERM);
  EXPECT_EQ(wait_exit(a, 15), 0);
  r.forget(a);
}

// A server restarted with a lower upload limit under a running claim answers the upload 413 before
// reading it and closes the connection while the worker is still sending, whose next write then
// fails with EPIPE. The worker must live on (and retry), not die of the kernel's SIGPIPE: the HTTP
// library sends without MSG_NOSIGNAL, so the worker ignores SIGPIPE.
TEST(RemoteWorkers, AnUploadCutOffByTheServerDoesNotKillTheWorker) {
  Remote r;
  ASSERT_EQ(r.submit(fake_study({{{"h5_bytes", 64000000}, {"sleep_s", 3.0}}}, 2)), 0);
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  const pid_t a = r.worker(1, "60");
  ASSERT_TRUE(wait_until([&] { return r.executions()[2] == 1; }, 30)) << slurp(r.worker_err(1));
  r.kill_server();  // the claim said the old limit (1 GiB), so the worker sends its 64 MB
  r.server_extra = {"--max-upload", "100000"};
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  ASSERT_TRUE(upload_retried_or_dead(r, a)) << slurp(r.worker_err(1));
  ASSERT_TRUE(alive(a)) << "the worker died: " << slurp(r.worker_err(1));
  kill_and_reap(a);  // it would go on retrying its result for record_retry_s (300 s)
  r.forget(a);
}

// A client that hangs up in the middle of a large download: the server's next write fails with
// EPIPE, and the server must go on serving, not die of the kernel's SIGPIPE (the HTTP library sends
// without MSG_NOSIGNAL, so shpb serve ignores SIGPIPE).
TEST(RemoteWorkers, AClientThatHangsUpMidDownloadDoesNotKillTheServer) {
  Remote r;
  ASSERT_EQ(r.submit(fake_study({{{"h5_bytes", 64000000}}}, 1)), 0);
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  Store store(r.data(), fake_result_schema());
  const pid_t a = r.worker(1, "60");
  ASSERT_TRUE(wait_until([&] { return store.reports().run_state(2) == "done"; }, 60)) << slurp(r.worker_err(1));
  kill(a, SIGTERM);
  EXPECT_EQ(wait_exit(a, 15), 0);
  r.forget(a);
  for (int k = 0; k < 3; ++k) {
    const int s = socket(AF_INET, SOCK_STREAM, 0);
    const int small = 4096;
    setsockopt(s, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(r.port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(connect(s, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    const std::string get =
        "GET /api/runs/2/h5 HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " + r.token + "\r\n\r\n";
    ASSERT_EQ(send(s, get.data(), get.size(), 0), static_cast<ssize_t>(get.size()));
    char buf[4096];
    ASSERT_GT(recv(s, buf, sizeof buf, 0), 0);  // the answer has begun
    close(s);                                   // 64 MB still to come: the server writes into a closed connection
    ASSERT_TRUE(
        wait_until([&] { return r.get("/api/health").status == 200 || waitpid(r.server, nullptr, WNOHANG) != 0; }, 30));
    ASSERT_EQ(waitpid(r.server, nullptr, WNOHANG), 0) << "the server died: " << slurp(r.server_err());
  }
  const auto whole = r.get("/api/runs/2/h5");
  EXPECT_EQ(whole.status, 200);
  EXPECT_EQ(whole.body.size(), 64000000u);
}

// A server killed after its complete had moved the staged HDF5 file into place, but before its
// transaction committed, comes back without the upload and answers the complete 400 at /h5. The
// worker sends the file once more and completes (the server-restart test above meets this now and
// then); a second such answer is an error, not a loop. A scripted server in this process.
TEST(RemoteWorkers, ACompleteThatFindsNoUploadSendsTheFileOnceMore) {
  for (const int refusals : {1, 2}) {
    httplib::Server svr;
    int puts = 0, completes = 0;
    std::string uploaded;
    svr.Put("/api/queue/runs/7/h5", [&](const httplib::Request& req, httplib::Response& res) {
      ++puts;
      uploaded = req.body;
      res.set_content(json{{"bytes", req.body.size()}}.dump(), "application/json");
    });
    svr.Post("/api/queue/runs/7/complete", [&](const httplib::Request&, httplib::Response& res) {
      if (++completes <= refusals) {
        res.status = 400;
        res.set_content(R"({"errors": [{"path": "/h5", "message": "no HDF5 upload for run 7 under this token"}]})",
                        "application/json");
      } else {
        res.set_content(R"({"ok": true})", "application/json");
      }
    });
    const int port = svr.bind_to_any_port("127.0.0.1");
    ASSERT_GT(port, 0);
    struct Serving {  // stopped and joined however the test ends
      httplib::Server& svr;
      std::thread thread;
      ~Serving() {
        svr.stop();
        thread.join();
      }
    } serving{svr, std::thread([&] { svr.listen_after_bind(); })};
    TempDir dir;
    const fs::path h5 = dir.path / "run.h5";
    write_text(h5, "the run's HDF5 bytes");
    std::ostringstream log;
    shpb::runner::HttpQueue queue("http://127.0.0.1:" + std::to_string(port), {}, log);
    shpb::runner::Claim c;
    c.run_id = 7;
    c.token = std::string(32, 'a');
    const json result = {{"dynamic_strength_MPa", 20}};
    if (refusals == 1) {
      EXPECT_NO_THROW(EXPECT_TRUE(queue.complete(c, result, h5))) << log.str();
    } else {
      EXPECT_THROW(queue.complete(c, result, h5), std::runtime_error) << log.str();
    }
    EXPECT_EQ(puts, 2);
    EXPECT_EQ(completes, 2);
    EXPECT_EQ(uploaded, "the run's HDF5 bytes");
    EXPECT_NE(log.str().find("the server has no upload of its HDF5 file"), std::string::npos) << log.str();
  }
}

TEST(RemoteWorkers, AWrongTokenGets401AndChangesNothing) {
  Remote r;
  ASSERT_EQ(r.submit(fake_study({json::object()})), 0);
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  Store store(r.data(), fake_result_schema());
  EXPECT_EQ(r.post("/api/queue/claim", {{"owner", "x"}, {"lease_s", 5}}, "wrong").status, 401);
  EXPECT_EQ(r.post("/api/queue/claim", {{"owner", "x"}, {"lease_s", 5}}, "").status, 401);
  EXPECT_EQ(r.post("/api/queue/runs/1/fail", {{"token", 1}, {"error", "x"}, {"exit_status", 1}}, "wrong").status, 401);
  write_text(r.dir.path / "wrong", "wrong\n");
  const pid_t w = spawn_fake({"worker", "--server", r.url(), "--token-file", (r.dir.path / "wrong").string(), "--data",
                              (r.dir.path / "w").string(), "--exit-when-idle"},
                             r.dir.path / "w.out", r.worker_err(9), r.env());
  EXPECT_EQ(wait_exit(w, 20), 1);
  EXPECT_NE(slurp(r.worker_err(9)).find("refused the token (HTTP 401"), std::string::npos) << slurp(r.worker_err(9));
  EXPECT_EQ(store.reports().count_runs({"queued"}), 2);
  EXPECT_EQ((*store.reports().run_info(1))["attempts"], 0);
  EXPECT_FALSE(fs::exists(r.log()));  // nothing ran
}

TEST(RemoteWorkers, ThirtyTwoConcurrentHttpWorkersGiveEachAttemptExactlyOneHolder) {
  Remote r;
  std::vector<json> fakes(100, json{{"sleep_s", 0.0}});
  ASSERT_EQ(r.submit(fake_study(fakes)), 0);  // 100 runs + 1 static reference
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  std::vector<pid_t> ws;
  for (int i = 0; i < 32; ++i) ws.push_back(r.worker(i, "60", {"--exit-when-idle"}));
  for (size_t i = 0; i < ws.size(); ++i) {
    EXPECT_EQ(wait_exit(ws[i], 180), 0) << slurp(r.worker_err(static_cast<int>(i)));
    r.forget(ws[i]);
  }
  Store store(r.data(), fake_result_schema());
  EXPECT_EQ(store.reports().count_runs({"done"}), 101);
  bool duplicate = false;
  const auto held = holders(r, duplicate);
  EXPECT_FALSE(duplicate) << "an attempt was held twice";
  EXPECT_EQ(held.size(), 101u);  // every run once: a lease of 60 s never expires here
  for (const auto& l : lines_of(r.log())) {
    std::istringstream in(l);
    int64_t run = 0, attempt = 0;
    std::string token;
    in >> run >> token >> attempt;
    EXPECT_EQ(attempt, 1) << "run " << run;
  }
}

// A lease token is a random secret of one claim of one run: the token of run 1 names nothing on run
// 3 (every call 409, nothing stored), and the real holder of run 3 still completes it.
TEST(RemoteWorkers, ATokenIsValidOnItsOwnRunOnly) {
  Remote r;
  ASSERT_EQ(r.submit(fake_study({json::object(), {{"strength", 30.0}}})), 0);  // static 1, dynamic 2 and 3
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  Store store(r.data(), fake_result_schema());
  std::map<int64_t, json> claims;
  for (int i = 0; i < 3; ++i) {
    const auto c = r.post("/api/queue/claim", {{"owner", "test " + std::to_string(i)}, {"lease_s", 60}});
    ASSERT_EQ(c.status, 200) << c.body;
    const json k = json::parse(c.body)["claim"];
    claims[k["run_id"].get<int64_t>()] = k;
  }
  ASSERT_EQ(claims.size(), 3u);
  std::set<std::string> tokens;
  for (const auto& [id, k] : claims) {
    ASSERT_TRUE(k["token"].is_string());
    EXPECT_EQ(k["token"].get<std::string>().size(), 32u);
    EXPECT_EQ(k["token"].get<std::string>().find_first_not_of("0123456789abcdef"), std::string::npos);
    tokens.insert(k["token"]);
  }
  EXPECT_EQ(tokens.size(), 3u);
  const json one = claims[1]["token"];
  const std::string run3 = "/api/queue/runs/3";
  EXPECT_EQ(r.post(run3 + "/heartbeat", {{"token", one}, {"lease_s", 60}}).status, 409);
  EXPECT_EQ(r.put(run3 + "/h5?token=" + one.get<std::string>(), "wrong worker").status, 409);
  const auto forged =
      r.post(run3 + "/complete", {{"token", one}, {"result", {{"dynamic_strength_MPa", 1.0}}}, {"h5", false}});
  EXPECT_EQ(forged.status, 409);
  EXPECT_EQ(forged.body.find(one.get<std::string>()), std::string::npos) << "the refused token is not echoed";
  EXPECT_EQ(r.post(run3 + "/fail", {{"token", one}, {"error", "x"}, {"exit_status", 1}}).status, 409);
  EXPECT_EQ(r.post(run3 + "/release", {{"token", one}}).status, 409);
  json info = *store.reports().run_info(3);
  EXPECT_EQ(info["state"], "running");
  EXPECT_EQ(info["attempts"], 1);
  EXPECT_TRUE(info["result"].is_null());
  EXPECT_TRUE(fs::is_empty(store.files().tmp_dir()));
  // The holders: run 3's own token completes it, run 1's token still holds run 1.
  EXPECT_EQ(r.put(run3 + "/h5?token=" + claims[3]["token"].get<std::string>(), "holder").status, 200);
  EXPECT_EQ(r.post(run3 + "/complete",
                   {{"token", claims[3]["token"]}, {"result", {{"dynamic_strength_MPa", 30.0}}}, {"h5", true}})
                .status,
            200);
  info = *store.reports().run_info(3);
  EXPECT_EQ(info["state"], "done");
  EXPECT_EQ(info["result"]["dynamic_strength_MPa"], 30.0);
  EXPECT_EQ(slurp(store.files().h5_path(info["hash"])), "holder");
  EXPECT_EQ(r.post("/api/queue/runs/1/heartbeat", {{"token", one}, {"lease_s", 60}}).status, 200);
}

// A completed result is checked field by field against the result schema before anything is stored:
// 422 naming each field, its value and what was expected; the run stays held and its holder can
// still complete it properly (test_runner_worker.cpp: a worker whose solver writes such a result
// records a failed attempt).
TEST(RemoteWorkers, AResultOutsideTheSchemaIsRefusedAndStoresNothing) {
  Remote r;
  ASSERT_EQ(r.submit(fake_study({json::object()})), 0);
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  Store store(r.data(), fake_result_schema());
  const json c = json::parse(r.post("/api/queue/claim", {{"owner", "t"}, {"lease_s", 60}}).body)["claim"];
  const std::string run = "/api/queue/runs/" + std::to_string(c["run_id"].get<int64_t>());
  ASSERT_EQ(r.put(run + "/h5?token=" + c["token"].get<std::string>(), "bytes").status, 200);
  const json bad = {{"dynamic_strength_MPa", "NaN"},
                    {"strain_rate_2_per_s", "fast"},
                    {"equilibrium_ok", "yes"},
                    {"peak_stress_MPa", -5.0},
                    {"wall_s", nullptr},
                    {"energy_error", 0.01}};
  const auto refused = r.post(run + "/complete", {{"token", c["token"]}, {"result", bad}, {"h5", true}});
  ASSERT_EQ(refused.status, 422) << refused.body;
  std::map<std::string, std::string> errors;
  const json body = json::parse(refused.body);
  for (const auto& e : body["errors"]) errors[e["path"]] = e["message"];
  EXPECT_EQ(errors.size(), 5u) << refused.body;
  EXPECT_EQ(errors["/result/dynamic_strength_MPa"], "expected a finite number of MPa >= 0, got string \"NaN\"");
  EXPECT_EQ(errors["/result/strain_rate_2_per_s"], "expected a finite number of 1/s, got string \"fast\"");
  EXPECT_EQ(errors["/result/equilibrium_ok"], "expected true or false, got string \"yes\"");
  EXPECT_EQ(errors["/result/peak_stress_MPa"], "expected a finite number of MPa >= 0, got number -5.0");
  EXPECT_EQ(errors["/result/wall_s"], "expected a finite number of s >= 0, got null");
  json info = *store.reports().run_info(c["run_id"]);
  EXPECT_EQ(info["state"], "running");
  EXPECT_TRUE(info["result"].is_null());
  EXPECT_TRUE(fs::is_empty(store.files().root() / "runs"));
  EXPECT_EQ(
      r.post(run + "/complete", {{"token", c["token"]}, {"result", {{"peak_stress_MPa", 12.5}}}, {"h5", true}}).status,
      200);
  info = *store.reports().run_info(c["run_id"]);
  EXPECT_EQ(info["state"], "done");
  EXPECT_EQ(info["result"]["peak_stress_MPa"], 12.5);
  EXPECT_EQ(slurp(store.files().h5_path(info["hash"])), "bytes");
}

// The strength a run's kind exists for is required: over HTTP a static run's complete without
// peak_stress_MPa and a dynamic run's without dynamic_strength_MPa get 422 at that key (the claim says
// its kind), nothing stored, the lease kept. A remote worker whose solver leaves the strength out (the
// fake's "no_strength") records failed attempts naming the key; the run is never done.
TEST(RemoteWorkers, ARunWithoutTheStrengthOfItsKindIsRefusedAndNeverDone) {
  Remote r;
  ASSERT_EQ(r.submit(fake_study({json::object(), {{"no_strength", true}}}, /*max_attempts=*/2)), 0);
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  Store store(r.data(), fake_result_schema());
  const auto refuse = [&](const json& c, const std::string& key) {
    const std::string run = "/api/queue/runs/" + std::to_string(c["run_id"].get<int64_t>());
    const auto refused =
        r.post(run + "/complete",
               {{"token", c["token"]}, {"result", {{"wall_s", 0.5}, {"energy_error", 0.01}}}, {"h5", false}});
    ASSERT_EQ(refused.status, 422) << refused.body;
    const json errors = json::parse(refused.body)["errors"];
    ASSERT_EQ(errors.size(), 1u) << refused.body;
    EXPECT_EQ(errors[0]["path"], "/result/" + key);
    EXPECT_NE(errors[0]["message"].get<std::string>().find("missing: a " + c["kind"].get<std::string>() +
                                                           " run must report a finite number of MPa >= 0"),
              std::string::npos)
        << refused.body;
    const json info = *store.reports().run_info(c["run_id"]);
    EXPECT_EQ(info["state"], "running");
    EXPECT_TRUE(info["result"].is_null());
    EXPECT_EQ(r.post(run + "/heartbeat", {{"token", c["token"]}, {"lease_s", 60}}).status, 200);  // still held
    EXPECT_EQ(r.post(run + "/release", {{"token", c["token"]}}).status, 200);
  };
  const json st = json::parse(r.post("/api/queue/claim", {{"owner", "t"}, {"lease_s", 60}}).body)["claim"];
  const json dyn = json::parse(r.post("/api/queue/claim", {{"owner", "t"}, {"lease_s", 60}}).body)["claim"];
  ASSERT_EQ(st["kind"], "static") << st.dump();
  ASSERT_EQ(dyn["kind"], "dynamic") << dyn.dump();
  refuse(st, "peak_stress_MPa");
  refuse(dyn, "dynamic_strength_MPa");
  EXPECT_TRUE(fs::is_empty(store.files().root() / "runs"));
  EXPECT_EQ(store.reports().count_runs({"queued"}), 3);  // released, the attempts not counted

  // A remote worker computes all three; the static reference's and the first dynamic run's results
  // are stored, the one without its strength fails both its attempts.
  const pid_t w = r.worker(1, "10");
  ASSERT_TRUE(wait_until(
      [&] {
        return store.reports().count_runs({"queued", "running"}) == 0;
      },
      60))
      << slurp(r.worker_err(1));
  const auto rows = store.reports().table_rows(1);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].state, "done");
  ASSERT_TRUE(rows[0].dynamic_strength_MPa);
  EXPECT_EQ(*rows[0].dynamic_strength_MPa, 20.0);
  EXPECT_EQ(rows[1].state, "failed");
  EXPECT_FALSE(rows[1].dynamic_strength_MPa);
  EXPECT_EQ(rows[1].error,
            "attempt 2: result refused: dynamic_strength_MPa: missing: a dynamic run must report a finite number of "
            "MPa >= 0 here (its dynamic strength)");
  EXPECT_EQ((*store.reports().run_info(rows[1].run_id))["attempts"], 2);
  kill(w, SIGTERM);
  EXPECT_EQ(wait_exit(w, 15), 0);
  r.forget(w);
}

// `shpb fit --workers 0` on the server's data folder: the fit submits each iteration to the queue
// and waits for the study's state while the remote HTTP workers compute it; the answer equals the
// same fit's on local workers (the fake's DIF 2 (1 + beta_n / 1e6): 4.5e5 for DIF 2.9).
TEST(RemoteWorkers, AFitWithWorkersZeroIsComputedByRemoteWorkersWithTheLocalAnswer) {
  Remote r;
  ASSERT_TRUE(r.start_server()) << slurp(r.server_err());
  r.worker(1, "2");
  r.worker(2, "2");
  const nlohmann::json file = {
      {"name", "remote"},
      {"base", {{"type", "fake"}, {"fake", {{"sleep_s", 0.05}}}}},
      {"targets", {{{"wave", "wave1"}, {"dif", 2.9}}}},
      {"parameters", {{{"path", "contact.beta_n"}, {"min", 0}, {"max", 3e6}, {"start", {1e5, 2e5}}}}},
      {"seeds", {1, 2}}};
  write_text(r.dir.path / "fit.json", file.dump());
  const std::string path = (r.dir.path / "fit.json").string();
  ASSERT_EQ(r.run({"fit", path, "--workers", "0", "--json"}, 120), 0) << slurp(r.dir.path / "cmd.err");
  const nlohmann::json remote = nlohmann::json::parse(slurp(r.dir.path / "cmd.out"));
  // Every run was computed by a remote worker's child: the fit itself started none.
  shpb::runner::Store store(r.data(), fake_result_schema());
  const int64_t runs = store.reports().count_runs();
  EXPECT_EQ(store.reports().count_runs({"done"}), runs);
  EXPECT_EQ(static_cast<int64_t>(r.executions().size()), runs);
  EXPECT_EQ(remote["runs_computed"].get<int64_t>(), runs);

  const pid_t local = spawn_fake({"fit", path, "--workers", "2", "--json", "--data", (r.dir.path / "local").string()},
                                 r.dir.path / "local.out", r.dir.path / "local.err", {});
  ASSERT_EQ(wait_exit(local, 120), 0) << slurp(r.dir.path / "local.err");
  const nlohmann::json here = nlohmann::json::parse(slurp(r.dir.path / "local.out"));
  EXPECT_NEAR(remote["parameters"][0]["value"].get<double>(), 4.5e5, 1.0);
  EXPECT_EQ(remote["parameters"], here["parameters"]);
  EXPECT_EQ(remote["fitted"], here["fitted"]);
  EXPECT_EQ(remote["studies"], here["studies"]);
  EXPECT_EQ(remote["block"], here["block"]);
}
