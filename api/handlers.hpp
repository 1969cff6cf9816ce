// api/handlers: the HTTP API as plain functions (store + request -> status + body), testable without
// sockets. api/server.cpp only moves bytes between cpp-httplib and dispatch().
//
// Routes (JSON everywhere; every error body is {"errors": [{"path", "message"}]}):
//   POST /api/studies                 201 {"id", "runs", "new_runs", "requeued"}; 400 with the study's errors;
//                                     200 with "duplicate_of": ID when an identical study (the same runs, not
//                                     cancelled) is stored: that one is answered (?resubmit=1: a new row)
//   GET  /api/studies                 200 [status...]; ?name=, state=, limit= as `study list` (400 if bad)
//   GET  /api/studies/{id}            200 status (state counts, progress); 404
//   GET  /api/studies/{id}/table      ?format=csv|md|tex|json (default json; every non-figure writer)
//                                     [&summary=1]; 400 bad format
//   POST /api/studies/{id}/cancel     200 {"id", "cancelled_runs"}
//   POST /api/studies/{id}/retry, GET /api/studies/{id}/export[/{format}]: api/study_actions.hpp
//   GET  /api/runs/{id}               200 run (scene, state, attempts, result, error)
//   GET  /api/runs/{id}/h5            200 the HDF5 file (application/x-hdf5); 404 while absent
//   GET  /api/health                  200 {"status": "ok"|"degraded", "solver_version", "schema_version",
//                                     "workers": {...}} (no paths); "degraded" while local workers are
//                                     wanted and none is alive
//   /api/queue/...                    the run queue for remote workers (api/queue_handlers.hpp)
//   the web page (GET /, /web/*, before the token check) and its figure routes: api/web_handlers.hpp
// dispatch() (over the one route table, api/routes.hpp) also enforces the bearer token (401 when
// configured and missing or wrong) and the body size limit (413), and answers 404 (unknown path) and
// 405 with an Allow header (known path, wrong method; HEAD is GET without the body). A 500 names an
// id, never the exception (internal_error). The transport screens Host, Origin and Content-Type first
// (screen_request).
// No SQL here: everything goes through the store's catalog (runner/catalog.hpp) and reports
// (runner/reports.hpp); tables through the export registry (runner/table_writer.hpp).
#pragma once

#include <cstddef>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "runner/scene_ops.hpp"
#include "runner/store.hpp"

namespace shpb::api {

struct HttpRequest {
  std::string method;  // "GET", "POST"
  std::string path;    // "/api/studies/3"
  std::map<std::string, std::string> query;
  std::string body;
  std::string authorization;   // the Authorization header, "" when absent
  std::string host{};          // the Host header ("name" or "name:port"), "" when absent
  std::string origin{};        // the Origin header, "" when absent
  std::string content_type{};  // the Content-Type header, "" when absent
};

struct HttpResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::string file;                            // when set, the body is this file's content (served by the transport)
  std::map<std::string, std::string> headers;  // extra headers (the web page's Content-Security-Policy)
  // When set, dispatch() answers with what it returns, called after the store lock is released: work that
  // reads no store but its own arguments (a figure's file reads and gnuplot) holds up no other request.
  std::function<HttpResponse()> unlocked;
};

struct ServiceContext {
  runner::Store& store;
  runner::SceneOps ops;
  std::string token;                              // "" = no authentication (loopback only)
  std::size_t max_body = 1 << 20;                 // bytes
  std::size_t max_upload = std::size_t(1) << 30;  // bytes of one HDF5 upload (api/queue_handlers.hpp)
  // The lock that serializes the one Store between the server's threads (none without sockets). dispatch()
  // holds it for each route but health (no store) and a submission's parse, validation and expansion
  // (only its insert takes it).
  std::mutex* store_lock = nullptr;
  // Host names a request may name (without port; lower case). Loopback names are always allowed.
  std::vector<std::string> allowed_hosts{};
  bool any_ip_host = false;  // bound to a wildcard address: any IP literal in Host is the server itself
  std::function<nlohmann::json()> workers = {};  // the local workers' state for /api/health (unset: none)
};

// Refuses what a browser on another site could send (api/server.cpp calls it before a body is read):
// a path that is not UTF-8 once percent-decoded (400), a Host outside ctx's names (421, against DNS
// rebinding), an Origin other than the request's own host (403), and a POST with a body or a
// Content-Type that is not application/json (415; a form or text/plain POST needs no CORS preflight).
// `has_body`: the request declares a body (Content-Length > 0 or chunked).
std::optional<HttpResponse> screen_request(const ServiceContext& ctx, const HttpRequest& request, bool has_body);

// A 500 that tells the client only an id; the exception text goes to stderr with that id (it can hold
// SQL or file paths).
HttpResponse internal_error(const std::string& what, int status = 500);

// Compares the whole of both strings whatever their lengths differ in or where (no early exit).
bool constant_time_equal(const std::string& a, const std::string& b);

HttpResponse error_response(int status, const std::string& path, const std::string& message);
// The Authorization header carries the configured bearer token (always true when none is configured).
bool authorized(const ServiceContext& ctx, const std::string& authorization);

HttpResponse handle_submit(ServiceContext& ctx, const std::string& body,
                           const std::map<std::string, std::string>& query = {});
HttpResponse handle_list(ServiceContext& ctx, const std::map<std::string, std::string>& query = {});
HttpResponse handle_study(ServiceContext& ctx, const std::string& id);
HttpResponse handle_table(ServiceContext& ctx, const std::string& id, const std::map<std::string, std::string>& query);
HttpResponse handle_cancel(ServiceContext& ctx, const std::string& id);
HttpResponse handle_run(ServiceContext& ctx, const std::string& id);
HttpResponse handle_run_h5(ServiceContext& ctx, const std::string& id);
HttpResponse handle_health(ServiceContext& ctx);

// The request through the route table (api/routes.hpp): the token, the body limit, 404, 405 with
// Allow, the store lock, and a 500 for an exception.
HttpResponse dispatch(ServiceContext& ctx, const HttpRequest& request);

}  // namespace shpb::api
