// runner/http_queue: see http_queue.hpp. The URL, then the transport (one reply per request and its
// classification: answer, transient, fatal), then the RunQueue calls.
#include "runner/http_queue.hpp"

#include <httplib.h>

#include <chrono>
#include <csignal>
#include <cmath>
#include <fstream>
#include <ostream>
#include <random>
#include <regex>
#include <thread>
#include <vector>

namespace shpb::runner {

using nlohmann::json;
namespace fs = std::filesystem;

std::optional<ServerUrl> parse_server_url(const std::string& url, std::string& why) {
  static const std::regex re(
      R"(^(https?)://([A-Za-z0-9.-]+|\[[0-9A-Fa-f:.]+\])(:([0-9]{1,5}))?(/[A-Za-z0-9._~/-]*)?$)");
  std::smatch m;
  if (!std::regex_match(url, m, re)) {
    why = "'" + url + "' is not a server URL (expected http://HOST:PORT or https://HOST[:PORT][/PREFIX])";
    return std::nullopt;
  }
  if (m[4].matched) {
    const int port = std::stoi(m[4]);
    if (port < 1 || port > 65535) {
      why = "'" + url + "': port " + m[4].str() + " is not in [1, 65535]";
      return std::nullopt;
    }
  }
  ServerUrl u;
  u.scheme_host_port = m[1].str() + "://" + m[2].str() + (m[3].matched ? m[3].str() : "");
  u.prefix = m[5].matched ? m[5].str() : "";
  while (!u.prefix.empty() && u.prefix.back() == '/') u.prefix.pop_back();
  return u;
}

namespace {

// No answer worth acting on yet: the caller backs off and tries again.
class Transient : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The server's error body as one line: "PATH: MESSAGE; ...".
std::string server_message(const std::string& body) {
  try {
    const json j = json::parse(body);
    std::string out;
    for (const auto& e : j.at("errors"))
      out += (out.empty() ? "" : "; ") + e.value("path", std::string()) + ": " + e.value("message", std::string());
    return out;
  } catch (const std::exception&) {
    return body.substr(0, 200);
  }
}

// Whether an error body of the server names the field `path` (its "errors": [{"path", "message"}]).
bool names_path(const std::string& body, const std::string& path) {
  try {
    const json j = json::parse(body);
    for (const auto& e : j.at("errors"))
      if (e.value("path", std::string()) == path) return true;
  } catch (const std::exception&) {}
  return false;
}

}  // namespace

struct HttpQueue::Reply {
  int status = 0;  // 0: no answer (connection refused, reset, timeout)
  std::string body;
  std::string error;  // the transport's reason when status is 0
};

HttpQueue::HttpQueue(const std::string& url, HttpQueueOptions options, std::ostream& log)
    : options_(std::move(options)), log_(log) {
  // A server that closes the connection while a request is being sent (a 413 before an upload's
  // body is read, a server killed mid-request) makes the write fail with EPIPE: a transient answer
  // the worker retries or records. Debian's cpp-httplib library sends without MSG_NOSIGNAL, so
  // without this the kernel's SIGPIPE would end the worker silently instead.
  std::signal(SIGPIPE, SIG_IGN);
  std::string why;
  const auto u = parse_server_url(url, why);
  if (!u) throw std::invalid_argument(why);
  url_ = *u;
  client_ = std::make_unique<httplib::Client>(url_.scheme_host_port);
  const auto us = [](double s) { return std::chrono::microseconds(static_cast<int64_t>(s * 1e6)); };
  client_->set_connection_timeout(us(options_.connect_timeout_s));
  client_->set_read_timeout(us(options_.read_timeout_s));
  client_->set_write_timeout(us(options_.read_timeout_s));
  if (!options_.token.empty()) client_->set_bearer_token_auth(options_.token);
}

HttpQueue::~HttpQueue() = default;

HttpQueue::Reply HttpQueue::post(const std::string& path, const json& body) {
  const auto res = client_->Post(url_.prefix + path, body.dump(), "application/json");
  if (!res) return {0, "", httplib::to_string(res.error())};
  return {res->status, res->body, ""};
}

HttpQueue::Reply HttpQueue::put_file(const std::string& path, const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + file.string());
  const std::uintmax_t size = fs::file_size(file);
  std::vector<char> buf(64 * 1024);
  const auto provide = [&](size_t offset, size_t length, httplib::DataSink& sink) {
    in.clear();
    in.seekg(static_cast<std::streamoff>(offset));
    in.read(buf.data(), static_cast<std::streamsize>(std::min(length, buf.size())));
    const std::streamsize n = in.gcount();
    if (n <= 0) return false;  // the file shrank: the upload ends short and the server refuses it
    return sink.write(buf.data(), static_cast<size_t>(n));
  };
  const auto res = client_->Put(url_.prefix + path, static_cast<size_t>(size), provide, "application/x-hdf5");
  if (!res) return {0, "", httplib::to_string(res.error())};
  return {res->status, res->body, ""};
}

void HttpQueue::backoff_sleep(const std::string& what, const std::string& why) {
  static thread_local std::mt19937 rng{std::random_device{}()};
  const double base = std::min(options_.backoff_max_s, options_.backoff_min_s * std::pow(2.0, std::min(failures_, 30)));
  const double delay = base * std::uniform_real_distribution<double>(0.8, 1.2)(rng);  // jitter: workers spread out
  ++failures_;
  log_ << "shpb worker: " << what << ": server unavailable (" << why << "); retrying in "
       << std::round(delay * 100) / 100 << " s" << std::endl;
  std::this_thread::sleep_for(std::chrono::duration<double>(delay));
}

// Calls `call` (which throws Transient for no usable answer) until it answers or window_s has passed.
template <class F>
auto HttpQueue::with_retry(const std::string& what, double window_s, F&& call) -> decltype(call()) {
  const auto start = std::chrono::steady_clock::now();
  while (true) {
    try {
      auto r = call();
      failures_ = 0;
      return r;
    } catch (const Transient& e) {
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (elapsed >= window_s) throw QueueUnavailable(what + ": " + e.what());
      backoff_sleep(what, e.what());
    }
  }
}

std::string HttpQueue::run_path(const Claim& c, const std::string& what) const {
  return "/api/queue/runs/" + std::to_string(c.run_id) + "/" + what;
}

namespace {

// The reply when it is an answer the caller handles (200, and the statuses listed); Transient for no
// answer, 5xx and 429; std::runtime_error naming the server's reason for anything else.
template <class R>
R checked(R r, const std::string& what, std::initializer_list<int> handled = {409, 404}) {
  if (r.status == 0) throw Transient(r.error);
  if (r.status >= 500 || r.status == 429)
    throw Transient("HTTP " + std::to_string(r.status) + " " + server_message(r.body));
  if (r.status == 200) return r;
  for (int s : handled)
    if (r.status == s) return r;
  if (r.status == 401)
    throw std::runtime_error(what +
                             ": the server refused the token (HTTP 401; --token-file or $SHPB_TOKEN must hold "
                             "the token of shpb serve)");
  throw std::runtime_error(what + ": HTTP " + std::to_string(r.status) + ": " + server_message(r.body));
}

}  // namespace

std::optional<Claim> HttpQueue::claim(const std::string& owner, double lease_s) {
  Reply r;
  try {
    r = checked(post("/api/queue/claim", {{"owner", owner}, {"lease_s", lease_s}}), "claim", {});
  } catch (const Transient& e) {
    backoff_sleep("claim", e.what());
    throw QueueUnavailable(std::string("claim: ") + e.what());
  }
  failures_ = 0;
  const json j = json::parse(r.body);
  unfinished_ = j.at("unfinished").get<bool>();
  if (j.at("claim").is_null()) return std::nullopt;
  const json& k = j["claim"];
  Claim c;
  c.run_id = k.at("run_id").get<int64_t>();
  c.token = k.at("token").get<std::string>();
  c.attempt = k.at("attempt").get<int>();
  c.hash = k.at("hash").get<std::string>();
  c.scene = k.at("scene");
  c.timeout_s = k.at("timeout_s").get<double>();
  c.lease_s = k.at("lease_s").get<double>();
  c.static_strength_MPa =
      k.at("static_strength_MPa").is_number() ? k["static_strength_MPa"].get<double>() : std::nan("");
  // A server that does not name the kind leaves the strength check to its own complete (422).
  c.kind =
      k.contains("kind") && k["kind"].is_string() ? run_kind_from_text(k["kind"].get<std::string>()) : RunKind::unknown;
  // A server that does not say how many runs are left gets no tail threads (-1).
  if (k.contains("queued_after") && k["queued_after"].is_number_integer())
    c.queued_after = std::max<int64_t>(-1, k["queued_after"].get<int64_t>());
  if (k.contains("max_upload_bytes") && k["max_upload_bytes"].is_number_integer())
    c.max_upload_bytes = std::max<int64_t>(-1, k["max_upload_bytes"].get<int64_t>());
  return c;
}

bool HttpQueue::heartbeat(const Claim& c, double lease_s) {
  Reply r;
  try {
    r = checked(post(run_path(c, "heartbeat"), {{"token", c.token}, {"lease_s", lease_s}}), "heartbeat");
  } catch (const Transient& e) {
    throw QueueUnavailable(std::string("heartbeat: ") + e.what());
  }
  return r.status == 200;
}

bool HttpQueue::complete(const Claim& c, const json& result, const fs::path& h5) {
  const std::string run = "run " + std::to_string(c.run_id);
  std::error_code ec;
  const bool with_h5 = !h5.empty() && fs::exists(h5, ec);
  const std::uintmax_t h5_bytes = with_h5 ? fs::file_size(h5) : 0;
  if (with_h5 && c.max_upload_bytes >= 0 && h5_bytes > static_cast<std::uintmax_t>(c.max_upload_bytes)) {
    // Not sent: the server would answer 413 before reading it, and close the connection under a
    // sender that then sees a broken pipe, not the answer.
    const std::string why = "HDF5 file of " + std::to_string(h5_bytes) +
                            " bytes exceeds the server's upload limit of " + std::to_string(c.max_upload_bytes) +
                            " bytes (shpb serve --max-upload)";
    log_ << "shpb worker: " << run << ": " << why << "; recorded as a failed attempt" << std::endl;
    fail(c, why, std::nullopt);
    return false;
  }
  // The upload, then the complete that names it. A server killed between the two may have lost
  // the staged file (its complete had moved it into place when it died, and its transaction rolled
  // back): it answers the complete 400 at /h5, and the file is sent once more.
  for (int round = 0;; ++round) {
    if (with_h5) {
      const std::string what = "upload of " + run + "'s HDF5 file";
      const Reply up = with_retry(what, options_.record_retry_s, [&] {
        return checked(put_file(run_path(c, "h5") + "?token=" + c.token, h5), what, {409, 404, 413});
      });
      if (up.status == 413) {
        const std::string why = "HDF5 file of " + std::to_string(h5_bytes) + " bytes refused by the server (" +
                                server_message(up.body) + ")";
        log_ << "shpb worker: " << run << ": " << why << "; recorded as a failed attempt" << std::endl;
        fail(c, why, std::nullopt);
        return false;
      }
      if (up.status != 200) return false;
    }
    const std::string what = "complete of " + run;
    const Reply r = with_retry(what, options_.record_retry_s, [&] {
      return checked(post(run_path(c, "complete"), {{"token", c.token}, {"result", result}, {"h5", with_h5}}), what,
                     {409, 404, 422, 400});
    });
    if (r.status == 400) {
      if (with_h5 && round == 0 && names_path(r.body, "/h5")) {
        log_ << "shpb worker: " << run << ": the server has no upload of its HDF5 file (" << server_message(r.body)
             << "); sending it again" << std::endl;
        continue;
      }
      throw std::runtime_error(what + ": HTTP 400: " + server_message(r.body));
    }
    // 422: the server's result schema refuses the result (nothing stored, the lease still ours).
    if (r.status == 422) throw ResultRefused("result refused by the server: " + server_message(r.body));
    return r.status == 200;
  }
}

bool HttpQueue::fail(const Claim& c, const std::string& error, std::optional<int> exit_status) {
  const std::string what = "fail of run " + std::to_string(c.run_id);
  const Reply r = with_retry(what, options_.record_retry_s, [&] {
    return checked(post(run_path(c, "fail"), {{"token", c.token},
                                              {"error", error.substr(0, 8000)},
                                              {"exit_status", exit_status ? json(*exit_status) : json()}}),
                   what);
  });
  return r.status == 200;
}

bool HttpQueue::release(const Claim& c) {
  const std::string what = "release of run " + std::to_string(c.run_id);
  const Reply r = with_retry(what, std::min(10.0, options_.record_retry_s), [&] {
    return checked(post(run_path(c, "release"), {{"token", c.token}}), what);
  });
  return r.status == 200;
}

bool HttpQueue::has_unfinished() { return unfinished_.value_or(true); }

}  // namespace shpb::runner
