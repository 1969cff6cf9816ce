// tests/remote_test_util: a real `shpb_fake serve` on a free loopback port over a temp data folder,
// remote `shpb_fake worker --server` processes, and HTTP calls to the server from the test, for the
// HTTP queue's process tests (test_remote_workers.cpp) and the Slurm tests (test_slurm.cpp).
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <httplib.h>

#include <map>
#include <string>
#include <vector>

#include "runner/store.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"

namespace shpb::testing {

struct Remote {
  TempDir dir;
  int port = free_port();
  std::string token = "t0ken-for-tests";
  pid_t server = -1;
  std::vector<std::string> server_extra;  // more `serve` flags (--max-upload N)

  fs::path data() const { return dir.path / "server-data"; }
  fs::path log() const { return dir.path / "fake.log"; }
  fs::path token_file() const { return dir.path / "token"; }
  fs::path server_err() const { return dir.path / "server.err"; }
  fs::path worker_err(int i) const { return dir.path / ("worker-" + std::to_string(i) + ".err"); }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port); }
  std::vector<std::string> env() const { return {"SHPB_FAKE_LOG=" + log().string()}; }

  Remote() {
    write_text(token_file(), token + "\n");
    fs::permissions(token_file(), fs::perms::owner_read | fs::perms::owner_write);  // `shpb slurm` refuses others'
  }
  ~Remote() {
    for (pid_t w : workers_)
      if (w > 0) kill_and_reap(w);
    if (server > 0) kill_and_reap(server);
  }

  // Runs `shpb_fake ARGS --data DATA` to its end (a study submit): its exit code.
  int run(std::vector<std::string> args, double timeout_s = 30) const {
    args.insert(args.end(), {"--data", data().string()});
    const pid_t pid = spawn_fake(args, dir.path / "cmd.out", dir.path / "cmd.err", env());
    const int code = wait_exit(pid, timeout_s);
    if (code < 0) kill_and_reap(pid);
    return code;
  }
  fs::path study(const nlohmann::json& j) const {
    write_text(dir.path / "study.json", j.dump());
    return dir.path / "study.json";
  }
  int submit(const nlohmann::json& study_json) const { return run({"study", "submit", study(study_json).string()}); }

  // Starts the server (no local workers) and waits until it answers /api/health.
  bool start_server() {
    std::vector<std::string> args = {
        "serve",  "--port",       std::to_string(port), "--workers", "0", "--token-file", token_file().string(),
        "--data", data().string()};
    args.insert(args.end(), server_extra.begin(), server_extra.end());
    server = spawn_fake(args, dir.path / "server.out", server_err(), env());
    return wait_until([&] { return get("/api/health").status == 200; }, 20);
  }
  void kill_server(int sig = SIGKILL) {
    kill(server, sig);
    int st = 0;
    waitpid(server, &st, 0);
    server = -1;
  }

  pid_t worker(int i, const std::string& lease, std::vector<std::string> extra = {}) {
    std::vector<std::string> args = {"worker",
                                     "--server",
                                     url(),
                                     "--token-file",
                                     token_file().string(),
                                     "--data",
                                     (dir.path / ("worker-" + std::to_string(i))).string(),
                                     "--lease",
                                     lease,
                                     "--poll",
                                     "0.05"};
    args.insert(args.end(), extra.begin(), extra.end());
    const pid_t pid = spawn_fake(args, dir.path / ("worker-" + std::to_string(i) + ".out"), worker_err(i), env());
    workers_.push_back(pid);
    return pid;
  }
  void forget(pid_t w) {
    for (pid_t& p : workers_)
      if (p == w) p = -1;
  }

  struct Reply {
    int status = 0;
    std::string body;
  };
  httplib::Client client(const std::string& bearer) const {
    httplib::Client c("127.0.0.1", port);
    c.set_connection_timeout(std::chrono::seconds(2));
    c.set_read_timeout(std::chrono::seconds(10));
    if (!bearer.empty()) c.set_bearer_token_auth(bearer);
    return c;
  }
  Reply get(const std::string& path) const {
    auto c = client(token);
    const auto r = c.Get(path.c_str());
    return r ? Reply{r->status, r->body} : Reply{};
  }
  Reply post(const std::string& path, const nlohmann::json& body, const std::string& bearer = "\x01") const {
    auto c = client(bearer == "\x01" ? token : bearer);
    const auto r = c.Post(path.c_str(), body.dump(), "application/json");
    return r ? Reply{r->status, r->body} : Reply{};
  }
  Reply put(const std::string& path, const std::string& bytes) const {
    auto c = client(token);
    const auto r = c.Put(path.c_str(), bytes, "application/x-hdf5");
    return r ? Reply{r->status, r->body} : Reply{};
  }

  // Executions per run id, from the fake solver's log ("RUN TOKEN ATTEMPT PID" per line).
  std::map<int64_t, int> executions() const {
    std::map<int64_t, int> n;
    for (const auto& l : lines_of(log())) ++n[std::stoll(l.substr(0, l.find(' ')))];
    return n;
  }

 private:
  std::vector<pid_t> workers_;
};

}  // namespace shpb::testing
