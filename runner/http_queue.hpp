// runner/http_queue: the RunQueue of a remote worker: the queue endpoints of `shpb serve`
// (api/queue_handlers.hpp) over HTTP, so that `shpb worker --server URL` runs the same worker loop
// (runner/worker.hpp) wherever it can reach the server, and only the server touches SQLite.
//
// Each call is one request (two for complete with an HDF5 file: the streamed upload, then the
// result); a refusal of the server (409: the token is no longer current; 404: no such run) is `false`.
// Transient trouble (no connection, a timeout, 5xx, 429: the server down, restarting, or behind a
// proxy whose backend is) is retried with exponential backoff and jitter, from backoff_min_s doubling
// up to backoff_max_s, and the delay resets after any answer:
//   claim      one try; on trouble it sleeps the current backoff, then throws QueueUnavailable (the
//              worker logs it and claims again), so a worker rides out a restart without a busy loop
//              and still sees SIGTERM within backoff_max_s;
//   heartbeat  one try; throws QueueUnavailable (the worker keeps its child running and beats again
//              at the next lease/3);
//   complete, fail, release  retried for up to record_retry_s (release: at most 10 s, it runs when
//              the worker is being stopped), then QueueUnavailable: the result is lost, the lease
//              expires and the run is requeued. A server back within the window accepts the result
//              as long as no other worker has claimed the run since (the token is still current).
// Anything else (401 wrong token, 400 a refused body) is a std::runtime_error with the server's
// message: the worker stops, because trying again cannot help. A result the server's result schema
// refuses (422 on complete) is ResultRefused: the worker records that attempt as failed. An HDF5
// file over the server's upload limit (the claim's max_upload_bytes; 413 from a server that does not
// say it) fails the attempt with that reason instead, unsent, so the run is parked, not lost in a
// loop. A complete answered 400 at /h5 (the server lost the staged upload: killed after moving it,
// before its commit) sends the file once more. The process ignores SIGPIPE: a peer that hangs up
// mid-request is a failed write (EPIPE), retried as trouble, not the end of the worker.
#pragma once

#include <filesystem>
#include <iosfwd>
#include <memory>
#include <optional>
#include <string>

#include "runner/run_queue.hpp"

namespace httplib {
class Client;
}

namespace shpb::runner {

struct HttpQueueOptions {
  std::string token;  // bearer token ("" = none)
  double connect_timeout_s = 5;
  double read_timeout_s = 60;  // per request (an upload of a large file streams within it)
  double backoff_min_s = 0.25;
  double backoff_max_s = 8;
  double record_retry_s = 300;  // complete / fail keep trying this long
};

// "http://host:port" or "https://host[:port][/prefix]" (a prefix for a reverse proxy's location).
struct ServerUrl {
  std::string scheme_host_port;  // what httplib::Client takes
  std::string prefix;            // "" or "/prefix", no trailing slash
};
// The parsed URL, or the reason it is refused (naming the value and what was expected).
std::optional<ServerUrl> parse_server_url(const std::string& url, std::string& why);

class HttpQueue : public RunQueue {
 public:
  // Throws std::invalid_argument for a URL parse_server_url refuses. `log` gets one line per retry.
  HttpQueue(const std::string& url, HttpQueueOptions options, std::ostream& log);
  ~HttpQueue() override;

  std::optional<Claim> claim(const std::string& owner, double lease_s) override;
  bool heartbeat(const Claim& c, double lease_s) override;
  bool complete(const Claim& c, const nlohmann::json& result, const std::filesystem::path& h5) override;
  bool fail(const Claim& c, const std::string& error, std::optional<int> exit_status) override;
  bool release(const Claim& c) override;
  // From the last empty claim's answer (that is when the worker asks); one request otherwise.
  bool has_unfinished() override;

 private:
  struct Reply;
  Reply post(const std::string& path, const nlohmann::json& body);
  Reply put_file(const std::string& path, const std::filesystem::path& file);
  template <class F>
  auto with_retry(const std::string& what, double window_s, F&& call) -> decltype(call());
  void backoff_sleep(const std::string& what, const std::string& why);
  std::string run_path(const Claim& c, const std::string& what) const;

  ServerUrl url_;
  HttpQueueOptions options_;
  std::ostream& log_;
  std::unique_ptr<httplib::Client> client_;
  int failures_ = 0;  // consecutive transient failures (the backoff exponent)
  std::optional<bool> unfinished_;
};

}  // namespace shpb::runner
