// api/queue_routes: the cpp-httplib side of the HDF5 upload (PUT /api/queue/runs/{id}/h5?token=T),
// streamed to a file in bounded memory between queue_upload_begin and queue_upload_end
// (api/queue_handlers.hpp), and the guard that keeps every other request within --max-body.
//
// Why a guard: httplib has one payload limit per server, and it has to be the upload's (the larger);
// the guard answers any other request whose Content-Length exceeds --max-body with 413 before its body
// is read, and refuses chunked bodies there (411), so no request but the upload can make the server
// hold more than --max-body bytes, and the upload never holds more than one 64 KiB buffer.
#include "api/queue_routes.hpp"

#include <fstream>

#include "api/queue_handlers.hpp"
#include "api/routes.hpp"

namespace shpb::api {

namespace {

void send(httplib::Response& res, const HttpResponse& r) {
  res.status = r.status;
  for (const auto& [name, value] : r.headers) res.set_header(name, value);
  res.set_content(r.body, r.content_type.c_str());
}

}  // namespace

HttpRequest transport_request(const httplib::Request& req) {
  HttpRequest r;
  r.method = req.method;
  r.path = req.path;
  for (const auto& [k, v] : req.params) r.query[k] = v;
  r.authorization = req.get_header_value("Authorization");
  r.host = req.get_header_value("Host");
  r.origin = req.get_header_value("Origin");
  r.content_type = req.get_header_value("Content-Type");
  return r;
}

void add_queue_routes(httplib::Server& svr, ServiceContext& ctx, std::mutex& mu) {
  svr.set_payload_max_length(std::max(ctx.max_body, ctx.max_upload));
  svr.set_pre_routing_handler([&ctx](const httplib::Request& req, httplib::Response& res) {
    const bool has_body = (req.has_header("Content-Length") && req.get_header_value("Content-Length") != "0") ||
                          req.has_header("Transfer-Encoding");
    if (auto refused = screen_request(ctx, transport_request(req), has_body)) {
      res.set_header("Connection", "close");  // its body was not read
      send(res, *refused);
      return httplib::Server::HandlerResponse::Handled;
    }
    const Route& upload = streamed_upload_route();
    if (req.method == upload.method && match_route(upload.pattern, req.path))
      return httplib::Server::HandlerResponse::Unhandled;
    HttpResponse refusal;
    if (req.has_header("Content-Length")) {
      const std::string v = req.get_header_value("Content-Length");
      unsigned long long n = 0;
      try {
        n = std::stoull(v);
      } catch (const std::exception&) {
        n = ~0ull;
      }
      if (n <= ctx.max_body) return httplib::Server::HandlerResponse::Unhandled;
      refusal = error_response(
          413, "body",
          "request body of " + v + " bytes exceeds the limit of " + std::to_string(ctx.max_body) + " bytes");
    } else if (req.get_header_value("Transfer-Encoding").find("chunked") != std::string::npos) {
      refusal =
          error_response(411, "Content-Length", "send a Content-Length header (chunked request bodies are refused)");
    } else if (req.method == "POST" || req.method == "PUT" || req.method == "PATCH") {
      // No body declared (curl -X POST without data): httplib would refuse it (400); it is an empty body.
      send(res, dispatch(ctx, transport_request(req)));
      return httplib::Server::HandlerResponse::Handled;
    } else {
      return httplib::Server::HandlerResponse::Unhandled;
    }
    res.set_header("Connection", "close");  // its body was not read
    send(res, refusal);
    return httplib::Server::HandlerResponse::Handled;
  });

  svr.Put(route_regex(streamed_upload_route().pattern),
          [&ctx, &mu](const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& read_body) {
            QueueUpload up;
            up.id = req.matches[1];
            for (const auto& [k, v] : req.params) up.query[k] = v;
            up.authorization = req.get_header_value("Authorization");
            if (req.has_header("Content-Length")) {
              try {
                up.content_length = std::stoull(req.get_header_value("Content-Length"));
              } catch (const std::exception&) {}
            }
            std::filesystem::path part;
            {
              std::lock_guard<std::mutex> lock(mu);
              if (const auto refusal = queue_upload_begin(ctx, up, part)) {
                res.set_header("Connection", "close");
                send(res, *refusal);
                return;
              }
            }
            std::ofstream out(part, std::ios::binary);
            std::uint64_t received = 0;
            const bool whole = read_body([&](const char* data, size_t n) {
              received += n;
              if (received > *up.content_length) return false;
              out.write(data, static_cast<std::streamsize>(n));
              return static_cast<bool>(out);
            });
            out.close();
            if (whole && out.fail()) {  // the server's disk, not the upload: 5xx, so the worker tries again
              std::error_code ec;
              std::filesystem::remove(part, ec);
              send(res, internal_error("cannot write the upload to " + part.parent_path().string() + " (disk full?)"));
              return;
            }
            std::lock_guard<std::mutex> lock(mu);
            send(res, queue_upload_end(ctx, up, part, received, whole));
          });
}

}  // namespace shpb::api
