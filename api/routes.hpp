// api/routes: the one table of the HTTP routes (method, pattern, handler, lock). dispatch(), the 405
// answers and their Allow header, and the transport's streamed upload route all come from it.
//
// A pattern is a path whose {name} segments match one non-empty segment (no '/'); the handler gets
// those segments in order. The table's order is the matching order (the patterns do not overlap).
// HEAD is GET without the body: a route of GET takes HEAD too (dispatch() maps it), and Allow says so.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "api/handlers.hpp"

namespace shpb::api {

// What dispatch() holds around a route's handler.
enum class RouteLock {
  store,  // ctx.store_lock for the whole handler
  none,   // nothing: the handler reads no store (health) or takes the lock itself for its insert
};

// Who may call a route.
enum class RouteAuth {
  token,  // the bearer token (when one is configured) and the body-size limit
  open,   // nobody's token: the web page, which asks for one
};

using RouteParams = std::vector<std::string>;
using RouteHandler = HttpResponse (*)(ServiceContext& ctx, const HttpRequest& request, const RouteParams& params);

struct Route {
  const char* method;    // "GET", "POST", "PUT"
  const char* pattern;   // "/api/studies/{id}/export/{format}"
  RouteHandler handler;  // nullptr: served by the transport alone (the streamed HDF5 upload, api/queue_routes.cpp)
  RouteLock lock = RouteLock::store;
  RouteAuth auth = RouteAuth::token;
};

// Every route of `shpb serve`, in matching order.
const std::vector<Route>& routes();

// The {name} segments of `path` when it matches `pattern`, in order; nothing otherwise.
std::optional<RouteParams> match_route(const std::string& pattern, const std::string& path);

// The regular expression of a pattern for cpp-httplib: each {name} a group "([^/]+)", anchored.
std::string route_regex(const std::string& pattern);

// The methods a known path takes ("GET, HEAD, POST"), "" for an unknown path: 405 answers carry it as Allow.
std::string allowed_methods(const std::string& path);

// The route the transport streams itself (PUT /api/queue/runs/{id}/h5).
const Route& streamed_upload_route();

}  // namespace shpb::api
