// api/server: see server.hpp. The routes are one catch-all per method handing over to dispatch().
#include "api/server.hpp"

#include <httplib.h>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <csignal>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include <unistd.h>

#include "api/handlers.hpp"
#include "api/queue_routes.hpp"
#include "runner/pool.hpp"

namespace shpb::api {

namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

constexpr std::size_t kDownloadChunk = 64 * 1024;  // bytes read from a file per write to the socket

void send(httplib::Response& res, const HttpResponse& out) {
  res.status = out.status;
  for (const auto& [name, value] : out.headers) res.set_header(name, value);
  res.set_content(out.body, out.content_type.c_str());
}

// A file answer streamed in chunks from one open descriptor (a rename during the download cannot mix
// two files), so a large run.h5 never sits in memory.
void send_file(httplib::Response& res, const HttpResponse& out) {
  auto in = std::make_shared<std::ifstream>(out.file, std::ios::binary);
  if (in->is_open()) in->seekg(0, std::ios::end);
  const std::streamoff size = in->is_open() ? static_cast<std::streamoff>(in->tellg()) : -1;
  if (size < 0) {
    send(res, error_response(404, "h5", "the file is gone (removed while answering)"));
    return;
  }
  res.status = out.status;
  for (const auto& [name, value] : out.headers) res.set_header(name, value);
  res.set_content_provider(static_cast<std::size_t>(size), out.content_type.c_str(),
                           [in](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
                             std::vector<char> buf(std::min(length, kDownloadChunk));
                             in->clear();
                             in->seekg(static_cast<std::streamoff>(offset));
                             in->read(buf.data(), static_cast<std::streamsize>(buf.size()));
                             const std::streamsize got = in->gcount();
                             if (got <= 0) return false;  // shortened under us: the client sees a short body
                             return sink.write(buf.data(), static_cast<std::size_t>(got));
                           });
}

void answer(ServiceContext& ctx, const httplib::Request& req, httplib::Response& res) {
  HttpRequest r = transport_request(req);
  r.body = req.body;
  const HttpResponse out = dispatch(ctx, r);  // takes the store lock for what needs it
  if (!out.file.empty()) return send_file(res, out);
  send(res, out);
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// The Host names served: the bind address, this machine's name (long and short) where it listens
// beyond loopback, and --allow-host; loopback names are always accepted (screen_request).
std::vector<std::string> served_hosts(const ServeOptions& o, bool loopback) {
  std::vector<std::string> names;
  std::string bind = o.bind;
  if (bind.size() > 2 && bind.front() == '[' && bind.back() == ']') bind = bind.substr(1, bind.size() - 2);
  names.push_back(lower(bind));
  if (!loopback) {
    char host[256] = {};
    if (gethostname(host, sizeof host - 1) == 0 && host[0]) {
      const std::string h = lower(host);
      names.push_back(h);
      names.push_back(h.substr(0, h.find('.')));
    }
  }
  for (const auto& a : o.allow_hosts) names.push_back(lower(a));
  return names;
}

}  // namespace

int run_server(const ServeOptions& o, const runner::SceneOps& ops, std::ostream& out, std::ostream& err) {
  const bool loopback = o.bind == "127.0.0.1" || o.bind == "localhost" || o.bind == "::1";
  if (!loopback && o.token.empty()) {
    err << "shpb serve: binding " << o.bind << " needs a token (--token-file FILE or SHPB_TOKEN)\n";
    return 2;
  }
  const std::filesystem::path data = runner::resolve_data_dir(o.data_dir);
  runner::Store store(data, ops.results);
  ServiceContext ctx{store, ops, o.token, o.max_body, o.max_upload};
  std::mutex mu;
  ctx.store_lock = &mu;
  ctx.allowed_hosts = served_hosts(o, loopback);
  ctx.any_ip_host = o.bind == "0.0.0.0" || o.bind == "::" || o.bind == "[::]";

  httplib::Server svr;
  // Each connection holds a pool thread while it is open: enough threads that idle or slow clients
  // leave some free, and timeouts that drop them (a request line trickled a byte at a time still
  // holds its thread: the pool size is the bound on those).
  const auto threads = static_cast<std::size_t>(std::max(1, o.http_threads));
  svr.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  const auto usec = [](double s) { return std::chrono::microseconds(static_cast<long long>(s * 1e6)); };
  svr.set_read_timeout(usec(o.read_timeout_s));
  svr.set_write_timeout(usec(o.write_timeout_s));
  svr.set_keep_alive_timeout(std::max<time_t>(1, static_cast<time_t>(o.keep_alive_s + 0.5)));
  svr.set_keep_alive_max_count(100);
  add_queue_routes(svr, ctx, mu);  // the streamed HDF5 upload, the request screen and the body-size guard
  const auto handler = [&](const httplib::Request& req, httplib::Response& res) { answer(ctx, req, res); };
  svr.Get(".*", handler);
  svr.Post(".*", handler);
  svr.Put(".*", handler);
  svr.Delete(".*", handler);
  svr.Patch(".*", handler);  // 405 with Allow on known paths, 404 elsewhere (dispatch)
  svr.Options(".*", handler);
  // No exception text to the client (it can hold SQL or paths): an id, and the text on stderr.
  svr.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
    std::string what = "unknown exception";
    try {
      std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {}
    send(res, internal_error(what));
  });
  // httplib answers oversized bodies (413) and unparsable requests itself: give them JSON bodies too.
  svr.set_error_handler([&](const httplib::Request&, httplib::Response& res) {
    if (!res.body.empty()) return;
    const HttpResponse e =
        res.status == 413
            ? error_response(413, "body", "request body exceeds the limit of " + std::to_string(o.max_body) + " bytes")
            : error_response(res.status, "", "HTTP error " + std::to_string(res.status));
    res.set_content(e.body, e.content_type.c_str());
  });

  if (!svr.bind_to_port(o.bind.c_str(), o.port)) {
    err << "shpb serve: cannot bind " << o.bind << ":" << o.port << "\n";
    return 1;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  // A client that hangs up while its answer is being written (a browser closing a download, a
  // worker killed mid-request) makes the write fail with EPIPE. Debian's cpp-httplib library sends
  // without MSG_NOSIGNAL, so without this the kernel's SIGPIPE would end the whole server instead.
  std::signal(SIGPIPE, SIG_IGN);

  std::vector<std::string> wargs = {"worker",
                                    "--data",
                                    std::filesystem::absolute(data).string(),
                                    "--lease",
                                    std::to_string(o.lease_s),
                                    "--parent",
                                    std::to_string(getpid())};
  runner::ProcessSpawner spawner("/proc/self/exe", wargs);
  // Keeps o.workers workers alive while serving, restarting exited ones with backoff (runner/pool.hpp).
  runner::WorkerSupervisor supervisor(spawner, o.workers);
  ctx.workers = [&supervisor] { return runner::worker_health_json(supervisor.health()); };
  supervisor.start();
  std::thread watcher([&] {
    while (!g_stop) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    svr.stop();
  });
  out << "shpb serve: listening on http://" << o.bind << ":" << o.port << " (data " << data.string() << ", "
      << o.workers << " workers)" << std::endl;
  svr.listen_after_bind();
  g_stop = 1;
  watcher.join();
  supervisor.stop();
  return 0;
}

}  // namespace shpb::api
