// api/handlers: see handlers.hpp.
#include "api/handlers.hpp"

#include <arpa/inet.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "runner/store_schema.hpp"
#include "runner/table_writer.hpp"
#include "runner/study.hpp"

namespace shpb::api {

using nlohmann::json;

HttpResponse error_response(int status, const std::string& path, const std::string& message) {
  HttpResponse r;
  r.status = status;
  // replace: a message quoting a client's bytes (a path, a header) need not be UTF-8.
  r.body = json{{"errors", json::array({json{{"path", path}, {"message", message}}})}}.dump(
               -1, ' ', false, json::error_handler_t::replace) +
           "\n";
  return r;
}

HttpResponse internal_error(const std::string& what, int status) {
  static std::atomic<unsigned long> next{1};
  const unsigned long id = next++;
  std::cerr << "shpb serve: internal error " << id << ": " << what << std::endl;
  return error_response(status, "",
                        std::string(status == 503 ? "server busy, try again" : "internal error") + " (id " +
                            std::to_string(id) + " in the server's log)");
}

bool constant_time_equal(const std::string& a, const std::string& b) {
  const std::size_t n = std::max(a.size(), b.size());
  unsigned diff = a.size() == b.size() ? 0u : 1u;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned>(x ^ y);
  }
  return diff == 0;
}

namespace {

HttpResponse json_response(int status, const json& j) {
  HttpResponse r;
  r.status = status;
  r.body = j.dump(2) + "\n";
  return r;
}

// Ids are positive decimal integers; anything else is a 404 naming the id.
std::optional<int64_t> parse_id(const std::string& s) {
  if (s.empty() || s.size() > 18) return std::nullopt;
  for (char c : s)
    if (c < '0' || c > '9') return std::nullopt;
  return std::stoll(s);
}

// Holds ctx.store_lock, when there is one, for its lifetime.
struct StoreLock {
  std::unique_lock<std::mutex> lock;
  explicit StoreLock(const ServiceContext& ctx) {
    if (ctx.store_lock) lock = std::unique_lock<std::mutex>(*ctx.store_lock);
  }
};

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// A short, printable prefix of a client's header for an error message.
std::string quoted(const std::string& s) {
  std::string out;
  for (char c : s.substr(0, 80)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  return "'" + out + (s.size() > 80 ? "...'" : "'");
}

bool valid_utf8(const std::string& s) {
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    const int n = c < 0x80 ? 0 : (c >> 5) == 6 ? 1 : (c >> 4) == 14 ? 2 : (c >> 3) == 30 ? 3 : -1;
    if (n < 0 || (n == 1 && c < 0xc2) || (n == 3 && c > 0xf4) || i + n >= s.size()) return false;
    for (int k = 1; k <= n; ++k)
      if ((static_cast<unsigned char>(s[i + k]) >> 6) != 2) return false;
    i += n + 1;
  }
  return true;
}

// The name of a Host value ("name", "name:port", "[v6]:port"), lower case; nothing when malformed.
std::optional<std::string> host_name(const std::string& host) {
  if (host.empty()) return std::nullopt;
  std::string name;
  if (host[0] == '[') {
    const auto close = host.find(']');
    if (close == std::string::npos) return std::nullopt;
    name = host.substr(1, close - 1);
    const std::string rest = host.substr(close + 1);
    if (!rest.empty() && rest[0] != ':') return std::nullopt;
  } else {
    name = host.substr(0, host.find(':'));
  }
  if (name.empty()) return std::nullopt;
  return lower(name);
}

bool ip_literal(const std::string& name) {
  unsigned char buf[16];
  return inet_pton(AF_INET, name.c_str(), buf) == 1 || inet_pton(AF_INET6, name.c_str(), buf) == 1;
}

}  // namespace

std::optional<HttpResponse> screen_request(const ServiceContext& ctx, const HttpRequest& req, bool has_body) {
  if (!valid_utf8(req.path)) return error_response(400, "path", "the path is not UTF-8 once percent-decoded");
  const auto name = host_name(req.host);
  if (!name) return error_response(400, "Host", "missing or malformed Host header " + quoted(req.host));
  const bool known = *name == "localhost" || *name == "127.0.0.1" || *name == "::1" ||
                     std::find(ctx.allowed_hosts.begin(), ctx.allowed_hosts.end(), *name) != ctx.allowed_hosts.end() ||
                     (ctx.any_ip_host && ip_literal(*name));
  if (!known)
    return error_response(
        421, "Host",
        "this server does not answer for host " + quoted(*name) + " (shpb serve --allow-host NAME adds a name)");
  if (!req.origin.empty()) {
    // Same origin: the Origin's authority is the Host the request was sent to (http or https, the
    // latter behind a TLS proxy); or its name was allowed by --allow-host (a proxy that rewrites Host).
    const std::string o = lower(req.origin);
    std::string authority;
    for (const char* scheme : {"http://", "https://"})
      if (o.rfind(scheme, 0) == 0) authority = o.substr(std::string(scheme).size());
    const auto origin_name = host_name(authority);
    const bool same =
        !authority.empty() && authority.find('/') == std::string::npos &&
        (authority == lower(req.host) || (origin_name && std::find(ctx.allowed_hosts.begin(), ctx.allowed_hosts.end(),
                                                                   *origin_name) != ctx.allowed_hosts.end()));
    if (!same)
      return error_response(
          403, "Origin",
          "requests from origin " + quoted(req.origin) + " are refused (only the server's own pages may call the API)");
  }
  if (req.method == "POST" && (has_body || !req.content_type.empty())) {
    const std::string type = lower(req.content_type.substr(0, req.content_type.find(';')));
    const auto b = type.find_first_not_of(" \t"), e = type.find_last_not_of(" \t");
    if (b == std::string::npos || type.substr(b, e - b + 1) != "application/json")
      return error_response(415, "Content-Type",
                            "POST bodies are JSON: send 'Content-Type: application/json' (got " +
                                (req.content_type.empty() ? std::string("none") : quoted(req.content_type)) +
                                "; with curl: -H 'Content-Type: application/json' --data-binary @study.json)");
  }
  return std::nullopt;
}

bool authorized(const ServiceContext& ctx, const std::string& authorization) {
  return ctx.token.empty() || constant_time_equal(authorization, "Bearer " + ctx.token);
}

HttpResponse handle_submit(ServiceContext& ctx, const std::string& body,
                           const std::map<std::string, std::string>& query) {
  bool resubmit = false;  // an identical study (not cancelled) is answered instead of stored again
  for (const auto& [key, value] : query) {
    if (key != "resubmit") return error_response(400, key, "unknown query parameter (expected resubmit)");
    if (value != "0" && value != "1" && value != "true" && value != "false")
      return error_response(400, "resubmit", "expected 0, 1, true or false, got '" + value.substr(0, 60) + "'");
    resubmit = value == "1" || value == "true";
  }
  // Parsing, scene validation and the expansion touch no store: they run outside the store lock, so
  // that a large study does not hold up every other request; only the insert takes it.
  const runner::StudyParse parsed = runner::plan_study_text(body, ctx.ops);
  if (!parsed.plan) {
    json errors = json::array();
    for (const auto& e : parsed.errors) errors.push_back({{"path", e.path}, {"message", e.message}});
    return json_response(400, {{"errors", errors}});
  }
  StoreLock lock(ctx);
  const runner::SubmitResult r = ctx.store.catalog().submit(*parsed.plan, /*reuse_identical=*/!resubmit);
  json answer = {{"id", r.study_id}, {"runs", r.runs}, {"new_runs", r.new_runs}, {"requeued", r.requeued}};
  if (r.duplicate_of) answer["duplicate_of"] = r.duplicate_of;
  return json_response(r.duplicate_of ? 200 : 201, answer);
}

// GET /api/studies[?name=TEXT&state=active|finished|failed|cancelled&limit=N]: the filters of `shpb study list`.
HttpResponse handle_list(ServiceContext& ctx, const std::map<std::string, std::string>& query) {
  runner::StudyFilter filter;
  for (const auto& [key, value] : query) {
    if (key == "name") {
      if (value.size() > 200) return error_response(400, "name", "expected at most 200 characters");
      filter.name = value;
    } else if (key == "state") {
      if (value != "active" && value != "finished" && value != "failed" && value != "cancelled")
        return error_response(400, "state",
                              "expected active, finished, failed or cancelled, got '" + value.substr(0, 40) + "'");
      filter.state = value;
    } else if (key == "limit") {
      char* end = nullptr;
      const long long n = value.empty() ? -1 : std::strtoll(value.c_str(), &end, 10);
      if (n < 1 || n > 1000000 || *end != '\0')
        return error_response(400, "limit", "expected an integer in [1, 1000000], got '" + value.substr(0, 40) + "'");
      filter.limit = n;
    } else {
      return error_response(400, key, "unknown query parameter (expected name, state or limit)");
    }
  }
  return json_response(200, ctx.store.catalog().list(filter));
}

HttpResponse handle_study(ServiceContext& ctx, const std::string& id) {
  const auto n = parse_id(id);
  const auto status = n ? ctx.store.catalog().status(*n) : std::nullopt;
  if (!status) return error_response(404, "id", "no study with id '" + id + "'");
  return json_response(200, *status);
}

HttpResponse handle_table(ServiceContext& ctx, const std::string& id, const std::map<std::string, std::string>& query) {
  const auto n = parse_id(id);
  if (!n || !ctx.store.catalog().exists(*n)) return error_response(404, "id", "no study with id '" + id + "'");
  for (const auto& [key, value] : query)
    if (key != "format" && key != "summary")
      return error_response(400, key, "unknown query parameter (expected format, summary)");
  const std::string name = query.count("format") ? query.at("format") : "json";
  const runner::TableWriter* writer = runner::find_table_writer(name);
  if (!writer || writer->is_figure())
    return error_response(
        400, "format",
        "unknown format '" + name + "' (expected " + runner::table_writer_names(/*with_figures=*/false) + ")");
  bool summary = false;
  if (query.count("summary")) {
    const std::string& s = query.at("summary");
    if (s != "0" && s != "1" && s != "true" && s != "false")
      return error_response(400, "summary", "expected 0, 1, true or false, got '" + s + "'");
    summary = s == "1" || s == "true";
  }
  HttpResponse r;
  runner::ExportOptions options;
  options.summary = summary;
  r.body = runner::render(*writer, {*n, "", ctx.store.reports().table_rows(*n)}, options);
  r.content_type = writer->content_type();
  return r;
}

HttpResponse handle_cancel(ServiceContext& ctx, const std::string& id) {
  const auto n = parse_id(id);
  const auto cancelled = n ? ctx.store.catalog().cancel(*n) : std::nullopt;
  if (!cancelled) return error_response(404, "id", "no study with id '" + id + "'");
  return json_response(200, {{"id", *n}, {"cancelled_runs", *cancelled}});
}

HttpResponse handle_run(ServiceContext& ctx, const std::string& id) {
  const auto n = parse_id(id);
  const auto info = n ? ctx.store.reports().run_info(*n) : std::nullopt;
  if (!info) return error_response(404, "id", "no run with id '" + id + "'");
  return json_response(200, *info);
}

HttpResponse handle_run_h5(ServiceContext& ctx, const std::string& id) {
  const auto n = parse_id(id);
  const auto info = n ? ctx.store.reports().run_info(*n) : std::nullopt;
  if (!info) return error_response(404, "id", "no run with id '" + id + "'");
  const json& h5 = (*info)["h5_path"];
  if (!h5.is_string() || !std::filesystem::exists(h5.get<std::string>()))
    return error_response(404, "h5",
                          "run " + id + " has no HDF5 file (state: " + (*info)["state"].get<std::string>() + ")");
  HttpResponse r;
  r.content_type = "application/x-hdf5";
  r.file = h5.get<std::string>();
  return r;
}

HttpResponse handle_health(ServiceContext& ctx) {
  // No paths of the server's file system: the data folder is named by `shpb serve` on its own stdout.
  json j = {{"status", "ok"}, {"solver_version", ctx.ops.solver_version}, {"schema_version", runner::kSchemaVersion}};
  if (ctx.workers) {
    j["workers"] = ctx.workers();
    // Nothing computes the queue while every local worker is down (remote workers are not seen here).
    if (j["workers"].value("wanted", 0) > 0 && j["workers"].value("alive", 0) == 0) j["status"] = "degraded";
  }
  return json_response(200, j);
}

}  // namespace shpb::api
