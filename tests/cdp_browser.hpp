// tests/cdp_browser: headless Chromium driven over the DevTools protocol on a pipe
// (--remote-debugging-pipe: commands on the child's fd 3, answers and events on its fd 4, each a JSON
// message ended by '\0'), so the page tests run a real browser with no driver package and no network.
// One Browser = one Chromium process with a fresh profile; open() gives a page (a CDP session).
//
//   Browser b(*find_chromium());
//   Page p = b.open("http://127.0.0.1:PORT/#/");
//   ASSERT_TRUE(p.wait_for("document.querySelector('#studies tr') !== null", 10));
//   json v = p.eval("document.title");
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

extern char** environ;

namespace shpb::testing {

// $SHPB_CHROMIUM, else chromium / chromium-browser / google-chrome on PATH; nullopt when none.
inline std::optional<std::string> find_chromium() {
  if (const char* env = std::getenv("SHPB_CHROMIUM"); env && *env) return std::string(env);
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  for (const char* name : {"chromium", "chromium-browser", "google-chrome"}) {
    size_t start = 0;
    while (start <= dirs.size()) {
      const size_t end = dirs.find(':', start);
      const std::filesystem::path p = std::filesystem::path(dirs.substr(start, end - start)) / name;
      if (access(p.c_str(), X_OK) == 0) return p.string();
      if (end == std::string::npos) break;
      start = end + 1;
    }
  }
  return std::nullopt;
}

inline std::string base64_decode(const std::string& in) {
  std::string out;
  int val = 0, bits = -8;
  for (unsigned char c : in) {
    int d;
    if (c >= 'A' && c <= 'Z') d = c - 'A';
    else if (c >= 'a' && c <= 'z') d = c - 'a' + 26;
    else if (c >= '0' && c <= '9') d = c - '0' + 52;
    else if (c == '+') d = 62;
    else if (c == '/') d = 63;
    else continue;
    val = (val << 6) + d;
    bits += 6;
    if (bits >= 0) {
      out.push_back(static_cast<char>((val >> bits) & 0xff));
      bits -= 8;
    }
  }
  return out;
}

class Browser;

class Page {
 public:
  Page(Browser& b, std::string session) : b_(&b), session_(std::move(session)) {}
  nlohmann::json call(const std::string& method, const nlohmann::json& params = nlohmann::json::object());
  // The value of a JavaScript expression (promises awaited); throws with the page's exception text.
  nlohmann::json eval(const std::string& expression);
  // Polls `predicate` (a JavaScript expression) until it is true; false after timeout_s.
  bool wait_for(const std::string& predicate, double timeout_s);
  void navigate(const std::string& url) { call("Page.navigate", {{"url", url}}); }
  void screenshot(const std::filesystem::path& png, int width = 1200, int height = 800);

 private:
  Browser* b_;
  std::string session_;
};

class Browser {
 public:
  explicit Browser(const std::string& executable) {
    char tmpl[] = "/tmp/shpb-chromium-XXXXXX";
    if (!mkdtemp(tmpl)) throw std::runtime_error("cannot create a Chromium profile folder");
    profile_ = tmpl;
    int to_chrome[2], from_chrome[2];
    if (pipe(to_chrome) != 0 || pipe(from_chrome) != 0) throw std::runtime_error("pipe failed");
    std::vector<std::string> args = {executable,
                                     "--headless",
                                     "--no-sandbox",
                                     "--disable-gpu",
                                     "--disable-dev-shm-usage",
                                     "--no-first-run",
                                     "--no-default-browser-check",
                                     "--disable-extensions",
                                     "--disable-background-networking",
                                     "--remote-debugging-pipe",
                                     "--user-data-dir=" + profile_.string(),
                                     "about:blank"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, to_chrome[0], 3);
    posix_spawn_file_actions_adddup2(&fa, from_chrome[1], 4);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, (profile_ / "chromium.log").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int rc = posix_spawn(&pid_, executable.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    close(to_chrome[0]);
    close(from_chrome[1]);
    write_fd_ = to_chrome[1];
    read_fd_ = from_chrome[0];
    if (rc != 0) throw std::runtime_error("cannot start " + executable);
  }
  ~Browser() {
    close(write_fd_);
    close(read_fd_);
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      int st = 0;
      waitpid(pid_, &st, 0);
    }
    std::error_code ec;
    std::filesystem::remove_all(profile_, ec);
  }
  Browser(const Browser&) = delete;
  Browser& operator=(const Browser&) = delete;

  // One command; its result (throws with CDP's error message, or after timeout_s).
  nlohmann::json call(const std::string& method, const nlohmann::json& params, const std::string& session = "",
                      double timeout_s = 30) {
    const int id = ++next_id_;
    nlohmann::json msg = {{"id", id}, {"method", method}, {"params", params}};
    if (!session.empty()) msg["sessionId"] = session;
    const std::string text = msg.dump() + std::string(1, '\0');
    for (size_t done = 0; done < text.size();) {
      const ssize_t n = ::write(write_fd_, text.data() + done, text.size() - done);
      if (n <= 0)
        throw std::runtime_error("Chromium closed its pipe (see " + (profile_ / "chromium.log").string() + ")");
      done += static_cast<size_t>(n);
    }
    const auto deadline =
        std::chrono::steady_clock::now() +
        std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(timeout_s));
    while (true) {
      const nlohmann::json m = next_message(deadline);
      if (m.value("id", -1) != id) continue;  // events and other answers
      if (m.contains("error")) throw std::runtime_error(method + ": " + m["error"].dump());
      return m.value("result", nlohmann::json::object());
    }
  }

  Page open(const std::string& url) {
    const std::string target = call("Target.createTarget", {{"url", "about:blank"}})["targetId"];
    const std::string session = call("Target.attachToTarget", {{"targetId", target}, {"flatten", true}})["sessionId"];
    Page page(*this, session);
    page.call("Page.enable");
    page.call("Runtime.enable");
    page.navigate(url);
    return page;
  }

 private:
  nlohmann::json next_message(std::chrono::steady_clock::time_point deadline) {
    while (true) {
      const size_t end = buffer_.find('\0');
      if (end != std::string::npos) {
        const std::string text = buffer_.substr(0, end);
        buffer_.erase(0, end + 1);
        return nlohmann::json::parse(text);
      }
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) throw std::runtime_error("Chromium did not answer in time");
      pollfd p{read_fd_, POLLIN, 0};
      if (poll(&p, 1, static_cast<int>(left.count())) <= 0) continue;
      char chunk[65536];
      const ssize_t n = ::read(read_fd_, chunk, sizeof chunk);
      if (n <= 0) throw std::runtime_error("Chromium exited (see " + (profile_ / "chromium.log").string() + ")");
      buffer_.append(chunk, static_cast<size_t>(n));
    }
  }

  std::filesystem::path profile_;
  pid_t pid_ = -1;
  int write_fd_ = -1, read_fd_ = -1, next_id_ = 0;
  std::string buffer_;
};

inline nlohmann::json Page::call(const std::string& method, const nlohmann::json& params) {
  return b_->call(method, params, session_);
}

inline nlohmann::json Page::eval(const std::string& expression) {
  const nlohmann::json r =
      call("Runtime.evaluate", {{"expression", expression}, {"returnByValue", true}, {"awaitPromise", true}});
  if (r.contains("exceptionDetails")) throw std::runtime_error("page: " + r["exceptionDetails"].dump());
  return r["result"].value("value", nlohmann::json());
}

inline bool Page::wait_for(const std::string& predicate, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < deadline) {
    try {
      if (eval("!!(" + predicate + ")") == true) return true;
    } catch (const std::runtime_error&) {  // the page is between documents
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

inline void Page::screenshot(const std::filesystem::path& png, int width, int height) {
  call("Emulation.setDeviceMetricsOverride",
       {{"width", width}, {"height", height}, {"deviceScaleFactor", 1}, {"mobile", false}});
  const nlohmann::json r = call("Page.captureScreenshot", {{"format", "png"}, {"captureBeyondViewport", true}});
  std::ofstream(png, std::ios::binary) << base64_decode(r["data"].get<std::string>());
}

}  // namespace shpb::testing
