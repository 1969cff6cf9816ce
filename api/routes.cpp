// api/routes: see routes.hpp. The table, its matcher, and dispatch() over it.
#include "api/routes.hpp"

#include <exception>
#include <mutex>

#include "api/queue_handlers.hpp"
#include "api/study_actions.hpp"
#include "api/web_handlers.hpp"
#include "runner/run_queue.hpp"

namespace shpb::api {

namespace {

// A queue route: a busy queue (runner::QueueUnavailable) is a 503 the worker retries, not a 500.
template <typename F>
HttpResponse queue_call(F&& f) {
  try {
    return f();
  } catch (const runner::QueueUnavailable& e) {
    return internal_error(std::string("queue busy: ") + e.what(), 503);
  }
}

HttpResponse not_served_here(ServiceContext&, const HttpRequest& req, const RouteParams&) {
  // The transport streams the upload before dispatch() sees it; a request that reaches dispatch() is
  // answered as one of a wrong method (this route takes PUT only through the transport).
  return error_response(405, "method", req.method + " is not allowed on " + req.path + " (use PUT)");
}

const std::vector<Route> kRoutes = {
    // The web page (api/web_handlers.hpp).
    {"GET", "/",
     [](ServiceContext&, const HttpRequest&, const RouteParams&) {
       return web_page("index.html", "text/html; charset=utf-8");
     },
     RouteLock::none, RouteAuth::open},
    {"GET", "/index.html",
     [](ServiceContext&, const HttpRequest&, const RouteParams&) {
       return web_page("index.html", "text/html; charset=utf-8");
     },
     RouteLock::none, RouteAuth::open},
    {"GET", "/web/app.js",
     [](ServiceContext&, const HttpRequest&, const RouteParams&) {
       return web_page("app.js", "text/javascript; charset=utf-8");
     },
     RouteLock::none, RouteAuth::open},
    {"GET", "/web/style.css",
     [](ServiceContext&, const HttpRequest&, const RouteParams&) {
       return web_page("style.css", "text/css; charset=utf-8");
     },
     RouteLock::none, RouteAuth::open},
    // Health reads no store and the submission takes the lock for its insert only: neither waits
    // behind another request's store work (api/handlers.hpp).
    {"GET", "/api/health",
     [](ServiceContext& ctx, const HttpRequest&, const RouteParams&) { return handle_health(ctx); }, RouteLock::none},
    {"POST", "/api/studies",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams&) {
       return handle_submit(ctx, req.body, req.query);
     },
     RouteLock::none},
    {"GET", "/api/studies",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams&) { return handle_list(ctx, req.query); }},
    {"GET", "/api/studies/{id}",
     [](ServiceContext& ctx, const HttpRequest&, const RouteParams& p) { return handle_study(ctx, p[0]); }},
    {"GET", "/api/studies/{id}/table",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams& p) {
       return handle_table(ctx, p[0], req.query);
     }},
    {"POST", "/api/studies/{id}/cancel",
     [](ServiceContext& ctx, const HttpRequest&, const RouteParams& p) { return handle_cancel(ctx, p[0]); }},
    // api/study_actions.hpp
    {"POST", "/api/studies/{id}/retry",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams& p) {
       return handle_study_retry(ctx, p[0], req.body);
     }},
    {"GET", "/api/studies/{id}/export",
     [](ServiceContext& ctx, const HttpRequest&, const RouteParams& p) { return handle_study_exports(ctx, p[0]); }},
    {"GET", "/api/studies/{id}/export/{format}",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams& p) {
       return handle_study_export(ctx, p[0], p[1], req.query);
     }},
    // api/web_handlers.hpp
    {"GET", "/api/studies/{id}/figure",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams& p) {
       return handle_study_figure(ctx, p[0], req.query);
     }},
    {"GET", "/api/runs/{id}",
     [](ServiceContext& ctx, const HttpRequest&, const RouteParams& p) { return handle_run(ctx, p[0]); }},
    {"GET", "/api/runs/{id}/h5",
     [](ServiceContext& ctx, const HttpRequest&, const RouteParams& p) { return handle_run_h5(ctx, p[0]); }},
    {"GET", "/api/runs/{id}/figures",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams& p) {
       return handle_run_figures(ctx, p[0], req.query);
     }},
    {"GET", "/api/runs/{id}/figures/{name}",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams& p) {
       return handle_run_figure(ctx, p[0], p[1], req.query);
     }},
    // The run queue of remote workers (api/queue_handlers.hpp).
    {"POST", "/api/queue/claim",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams&) {
       return queue_call([&] { return handle_queue_claim(ctx, req.body); });
     }},
    {"POST", "/api/queue/runs/{id}/heartbeat",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams& p) {
       return queue_call([&] { return handle_queue_heartbeat(ctx, p[0], req.body); });
     }},
    {"POST", "/api/queue/runs/{id}/complete",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams& p) {
       return queue_call([&] { return handle_queue_complete(ctx, p[0], req.body); });
     }},
    {"POST", "/api/queue/runs/{id}/fail",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams& p) {
       return queue_call([&] { return handle_queue_fail(ctx, p[0], req.body); });
     }},
    {"POST", "/api/queue/runs/{id}/release",
     [](ServiceContext& ctx, const HttpRequest& req, const RouteParams& p) {
       return queue_call([&] { return handle_queue_release(ctx, p[0], req.body); });
     }},
    {"PUT", "/api/queue/runs/{id}/h5", nullptr},
};

// The order Allow lists methods in.
const char* const kMethodOrder[] = {"GET", "HEAD", "POST", "PUT"};

// Holds ctx.store_lock, when there is one and the route asks for it, for its lifetime.
struct RouteStoreLock {
  std::unique_lock<std::mutex> lock;
  RouteStoreLock(const ServiceContext& ctx, RouteLock what) {
    if (what == RouteLock::store && ctx.store_lock) lock = std::unique_lock<std::mutex>(*ctx.store_lock);
  }
};

HttpResponse wrong_method(const HttpRequest& req) {
  return error_response(405, "method",
                        req.method + " is not allowed on " + req.path + " (use " + allowed_methods(req.path) + ")");
}

HttpResponse route(ServiceContext& ctx, const HttpRequest& req) {
  bool known = false;
  const Route* found = nullptr;
  RouteParams params;
  for (const Route& r : kRoutes) {
    auto p = match_route(r.pattern, req.path);
    if (!p) continue;
    known = true;
    if (req.method == r.method) {
      found = &r;
      params = std::move(*p);
      break;
    }
  }
  if (found && found->auth == RouteAuth::open) return found->handler(ctx, req, params);
  if (!authorized(ctx, req.authorization))
    return error_response(401, "Authorization", "missing or wrong bearer token (send 'Authorization: Bearer TOKEN')");
  if (req.body.size() > ctx.max_body)
    return error_response(413, "body",
                          "request body of " + std::to_string(req.body.size()) + " bytes exceeds the limit of " +
                              std::to_string(ctx.max_body) + " bytes");
  if (!known) return error_response(404, "path", "no route " + req.path);
  if (!found) return wrong_method(req);
  const RouteHandler handler = found->handler ? found->handler : not_served_here;
  try {
    RouteStoreLock lock(ctx, found->lock);
    return handler(ctx, req, params);
  } catch (const std::exception& e) {
    return internal_error(e.what());
  }
}

}  // namespace

const std::vector<Route>& routes() { return kRoutes; }

std::optional<RouteParams> match_route(const std::string& pattern, const std::string& path) {
  RouteParams params;
  std::size_t i = 0, j = 0;  // pattern, path
  while (i < pattern.size()) {
    if (pattern[i] == '{') {
      const std::size_t close = pattern.find('}', i);
      const std::size_t end = path.find('/', j);
      const std::size_t stop = end == std::string::npos ? path.size() : end;
      if (stop == j) return std::nullopt;  // an empty segment
      params.push_back(path.substr(j, stop - j));
      i = close + 1;
      j = stop;
    } else {
      if (j >= path.size() || path[j] != pattern[i]) return std::nullopt;
      ++i;
      ++j;
    }
  }
  if (j != path.size()) return std::nullopt;
  return params;
}

std::string route_regex(const std::string& pattern) {
  std::string re = "^";
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] == '{') {
      re += "([^/]+)";
      i = pattern.find('}', i);
    } else {
      if (std::string(".[]()*+?^$|\\").find(pattern[i]) != std::string::npos) re += '\\';
      re += pattern[i];
    }
  }
  return re + "$";
}

std::string allowed_methods(const std::string& path) {
  std::vector<std::string> methods;
  for (const Route& r : kRoutes)
    if (match_route(r.pattern, path)) {
      methods.push_back(r.method);
      if (methods.back() == "GET") methods.push_back("HEAD");
    }
  std::string allow;
  for (const char* m : kMethodOrder)
    for (const auto& have : methods)
      if (have == m) {
        allow += (allow.empty() ? "" : ", ") + have;
        break;
      }
  return allow;
}

const Route& streamed_upload_route() {
  for (const Route& r : kRoutes)
    if (!r.handler) return r;
  std::terminate();  // the table always holds it
}

HttpResponse dispatch(ServiceContext& ctx, const HttpRequest& request) {
  HttpRequest req = request;
  if (req.method == "HEAD") req.method = "GET";  // the transport sends the headers only
  HttpResponse out = route(ctx, req);
  if (out.unlocked) {  // route() has released the store lock
    try {
      out = out.unlocked();
    } catch (const std::exception& e) {
      out = internal_error(e.what());
    }
  }
  if (out.status == 405) out.headers["Allow"] = allowed_methods(req.path);
  return out;
}

}  // namespace shpb::api
