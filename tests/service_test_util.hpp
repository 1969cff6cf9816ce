// tests/service_test_util: temp data folders, child processes of the fake `shpb_fake` binary, and
// small file helpers for the runner/api tests.
#pragma once

#include <arpa/inet.h>
#include <sys/socket.h>
#include <netinet/in.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

extern char** environ;

namespace shpb::testing {

// A loopback TCP port that was free a moment ago (the kernel's choice for port 0).
inline int free_port() {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t n = sizeof a;
  getsockname(s, reinterpret_cast<sockaddr*>(&a), &n);
  close(s);
  return ntohs(a.sin_port);
}

namespace fs = std::filesystem;

struct TempDir {
  fs::path path;
  TempDir() {
    std::string t = (fs::temp_directory_path() / "shpb-test-XXXXXX").string();
    path = mkdtemp(t.data());
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

inline std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void write_text(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

inline std::vector<std::string> lines_of(const fs::path& p) {
  std::vector<std::string> out;
  std::ifstream in(p);
  for (std::string l; std::getline(in, l);)
    if (!l.empty()) out.push_back(l);
  return out;
}

#ifdef FAKE_SHPB
// Starts FAKE_SHPB with args; stdout/stderr go to files; extra env entries "K=V" are added.
inline pid_t spawn_fake(const std::vector<std::string>& args, const fs::path& out_file, const fs::path& err_file,
                        const std::vector<std::string>& extra_env = {}) {
  std::vector<std::string> a = {FAKE_SHPB};
  a.insert(a.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  std::vector<std::string> env_s;
  for (char** e = environ; *e; ++e) env_s.emplace_back(*e);
  env_s.insert(env_s.end(), extra_env.begin(), extra_env.end());
  std::vector<char*> envp;
  for (auto& s : env_s) envp.push_back(s.data());
  envp.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, out_file.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_addopen(&fa, 2, err_file.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  pid_t pid = -1;
  if (posix_spawn(&pid, FAKE_SHPB, &fa, nullptr, argv.data(), envp.data()) != 0) pid = -1;
  posix_spawn_file_actions_destroy(&fa);
  return pid;
}
#endif

// Exit code (128+signal when killed), or -1 on timeout.
inline int wait_exit(pid_t pid, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < deadline) {
    int st = 0;
    if (waitpid(pid, &st, WNOHANG) == pid) return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return -1;
}

inline void kill_and_reap(pid_t pid) {
  kill(pid, SIGKILL);
  int st = 0;
  waitpid(pid, &st, 0);
}

template <class Pred>
bool wait_until(Pred pred, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return pred();
}

// A fake study: one row per entry of `fakes` (the "fake" object of the scene), one seed.
inline nlohmann::json fake_study(const std::vector<nlohmann::json>& fakes, int max_attempts = 3,
                                 double timeout_s = 30) {
  nlohmann::json rows = nlohmann::json::array();
  int i = 0;
  for (const auto& f : fakes) rows.push_back({{"fake", f}, {"contact.beta_n", 1000 * i++}});
  return {{"name", "fake"},
          {"base", {{"type", "fake"}}},
          {"rows", rows},
          {"max_attempts", max_attempts},
          {"timeout_s", timeout_s}};
}

#ifdef FAKE_SHPB
// A folder for one service test: a data folder, the fake solver's log, and `shpb_fake` commands
// run in it with their stdout and stderr in files (appended to, or fresh for each command when
// fresh_output is set).
struct FakeEnv {
  TempDir dir;
  bool fresh_output = false;
  fs::path data() const { return dir.path / "data"; }
  fs::path log() const { return dir.path / "fake.log"; }
  fs::path out() const { return dir.path / "out.txt"; }
  fs::path err() const { return dir.path / "err.txt"; }
  std::vector<std::string> env() const { return {"SHPB_FAKE_LOG=" + log().string()}; }
  fs::path study(const nlohmann::json& j, const std::string& name = "study.json") const {
    write_text(dir.path / name, j.dump());
    return dir.path / name;
  }
  pid_t start(std::vector<std::string> args) const {
    if (fresh_output) {
      fs::remove(out());
      fs::remove(err());
    }
    args.push_back("--data");
    args.push_back(data().string());
    return spawn_fake(args, out(), err(), env());
  }
  // Exit code, -1 when it ran past timeout_s (then killed).
  int run(const std::vector<std::string>& args, double timeout_s = 30) const {
    const pid_t pid = start(args);
    const int code = wait_exit(pid, timeout_s);
    if (code < 0) kill_and_reap(pid);
    return code;
  }
  pid_t worker(const std::string& lease = "1") const { return start({"worker", "--lease", lease, "--poll", "0.05"}); }
  // Executions per run id, from the fake solver's log.
  std::map<int64_t, int> executions() const {
    std::map<int64_t, int> n;
    for (const auto& l : lines_of(log())) ++n[std::stoll(l.substr(0, l.find(' ')))];
    return n;
  }
  std::string stderr_text() const { return slurp(err()); }
  std::string stdout_text() const { return slurp(out()); }
};
#endif  // FAKE_SHPB

}  // namespace shpb::testing
