// api/queue_handlers: see queue_handlers.hpp. Body readers first (each field checked, every error named
// with its JSON pointer, the value and what was expected), then the handlers, then the upload halves.
#include "api/queue_handlers.hpp"
#include "runner/bounded_json.hpp"

#include <atomic>
#include <cmath>
#include <set>
#include <system_error>
#include <unistd.h>

#include "runner/run_queue.hpp"

namespace shpb::api {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

constexpr double kMaxLease_s = runner::kMaxLease_s;
constexpr std::size_t kMaxOwner = 200, kMaxError = 8000;

HttpResponse ok_response(const json& j = {{"ok", true}}) {
  HttpResponse r;
  r.body = j.dump() + "\n";
  return r;
}

HttpResponse errors_response(int status, const json& errors) {
  HttpResponse r;
  r.status = status;
  r.body = json{{"errors", errors}}.dump() + "\n";
  return r;
}

std::optional<int64_t> parse_positive(const std::string& s) {
  if (s.empty() || s.size() > 18) return std::nullopt;
  for (char c : s)
    if (c < '0' || c > '9') return std::nullopt;
  const int64_t v = std::stoll(s);
  return v > 0 ? std::optional<int64_t>(v) : std::nullopt;
}

// A JSON object body with known keys; fields are read by the typed getters, which record errors.
class Body {
 public:
  Body(const std::string& text, std::set<std::string> keys) {
    try {
      j_ = runner::parse_bounded_json(text);
    } catch (const json::parse_error& e) {
      add("", std::string("body is not JSON: ") + e.what());
      return;
    } catch (const runner::JsonTooDeep& e) {
      add("", std::string("body refused: ") + e.what());
      return;
    }
    if (!j_.is_object()) {
      add("", "expected a JSON object, got " + shorten(j_.dump()));
      return;
    }
    for (const auto& [k, v] : j_.items())
      if (!keys.count(k)) {
        std::string expected;
        for (const auto& n : keys) expected += (expected.empty() ? "" : ", ") + n;
        add("/" + k, "unknown key (expected " + expected + ")");
      }
  }
  bool ok() const { return errors_.empty(); }
  const json& errors() const { return errors_; }
  void add(const std::string& path, const std::string& message) {
    errors_.push_back({{"path", path}, {"message", message}});
  }

  std::string token() {
    const json* v = field("token");
    if (v && v->is_string() && runner::looks_like_lease_token(v->get<std::string>())) return v->get<std::string>();
    if (v) add("/token", "expected the claim's lease token (a string of 32 hex digits), got " + type_of(*v));
    return "";
  }
  double lease_s() {
    const json* v = field("lease_s");
    if (v && v->is_number() && v->get<double>() > 0 && v->get<double>() <= kMaxLease_s) return v->get<double>();
    if (v) add("/lease_s", "expected a lease in seconds in (0, 3600], got " + shorten(v->dump()));
    return 0;
  }
  std::string text(const std::string& key, std::size_t max_chars) {
    const json* v = field(key);
    if (v && v->is_string()) {
      const std::string s = v->get<std::string>();
      if (s.size() <= max_chars) return s;
      add("/" + key,
          "expected a string of at most " + std::to_string(max_chars) + " bytes, got " + std::to_string(s.size()));
      return "";
    }
    if (v) add("/" + key, "expected a string, got " + shorten(v->dump()));
    return "";
  }
  json object(const std::string& key) {
    const json* v = field(key);
    if (v && v->is_object()) return *v;
    if (v) add("/" + key, "expected a JSON object, got " + shorten(v->dump()));
    return json::object();
  }
  bool flag(const std::string& key) {
    if (!j_.is_object() || !j_.contains(key)) return false;  // optional
    if (j_[key].is_boolean()) return j_[key].get<bool>();
    add("/" + key, "expected true or false, got " + shorten(j_[key].dump()));
    return false;
  }
  std::optional<int> exit_status() {
    const json* v = field("exit_status");
    if (!v || v->is_null()) return std::nullopt;
    if (v->is_number_integer() && v->get<int64_t>() >= 0 && v->get<int64_t>() <= 255)
      return static_cast<int>(v->get<int64_t>());
    add("/exit_status", "expected null or an exit status in [0, 255], got " + shorten(v->dump()));
    return std::nullopt;
  }

 private:
  static std::string shorten(const std::string& s) { return s.size() > 60 ? s.substr(0, 60) + "..." : s; }
  // A refused token is never echoed (it may be a real token of another run): its type and length only.
  static std::string type_of(const json& v) {
    return v.is_string() ? "a string of " + std::to_string(v.get<std::string>().size()) + " characters"
                         : std::string(v.type_name());
  }
  const json* field(const std::string& key) {
    if (!j_.is_object()) return nullptr;
    if (!j_.contains(key)) {
      add("/" + key, "missing");
      return nullptr;
    }
    return &j_[key];
  }
  json j_;
  json errors_ = json::array();
};

HttpResponse no_run(const std::string& id) { return error_response(404, "id", "no run with id '" + id + "'"); }

// The 409 of a token that is not (or no longer) the run's current lease.
HttpResponse stale(ServiceContext& ctx, int64_t run_id) {
  const auto info = ctx.store.reports().run_info(run_id);
  const std::string state = info ? (*info)["state"].get<std::string>() : "absent";
  return error_response(
      409, "/token",
      "the lease token is not the current lease of run " + std::to_string(run_id) + " (run state: " + state +
          "; the lease expired and was given to another worker, or the run finished or was cancelled)");
}

// The claim a request speaks for, or the response that refuses it.
struct Held {
  std::optional<runner::Claim> claim;
  HttpResponse refusal;
};
Held find_held(ServiceContext& ctx, const std::string& id, const std::string& token) {
  const auto n = parse_positive(id);
  if (!n || !ctx.store.reports().run_info(*n)) return {std::nullopt, no_run(id)};
  if (auto c = ctx.store.queue().held(*n, token)) return {c, {}};
  return {std::nullopt, stale(ctx, *n)};
}

void remove_quietly(const fs::path& p) {
  std::error_code ec;
  fs::remove(p, ec);
}

// A new claim makes every other token's staged upload of the run useless (a worker that uploaded,
// then died before its complete); parts still being received are left to their own end, which
// refuses them.
void remove_stale_uploads(const runner::DataDir& files, int64_t run_id, const std::string& token) {
  const std::string prefix = "upload-" + std::to_string(run_id) + "-";
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(files.tmp_dir(), ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind(prefix, 0) != 0 || name.size() < 3 || name.substr(name.size() - 3) != ".h5") continue;
    if (name.substr(prefix.size(), name.size() - 3 - prefix.size()) != token) remove_quietly(e.path());
  }
}

}  // namespace

fs::path staged_upload(const runner::DataDir& files, int64_t run_id, const std::string& token) {
  return files.tmp_dir() / ("upload-" + std::to_string(run_id) + "-" + token + ".h5");
}

HttpResponse handle_queue_claim(ServiceContext& ctx, const std::string& text) {
  Body b(text, {"owner", "lease_s"});
  const std::string owner = b.text("owner", kMaxOwner);
  const double lease = b.lease_s();
  if (b.ok() && owner.empty()) b.add("/owner", "expected a non-empty name of the worker (host, pid)");
  if (!b.ok()) return errors_response(400, b.errors());
  const std::optional<runner::Claim> c = ctx.store.queue().claim(owner, lease);
  if (!c) return ok_response({{"claim", nullptr}, {"unfinished", ctx.store.queue().has_unfinished()}});
  remove_stale_uploads(ctx.store.files(), c->run_id, c->token);
  const json claim = {
      {"run_id", c->run_id},
      {"token", c->token},
      {"attempt", c->attempt},
      {"hash", c->hash},
      {"scene", c->scene},
      {"timeout_s", c->timeout_s},
      {"lease_s", c->lease_s},
      {"static_strength_MPa", std::isfinite(c->static_strength_MPa) ? json(c->static_strength_MPa) : json()},
      {"kind", runner::run_kind_text(c->kind)},
      {"queued_after", c->queued_after},
      {"max_upload_bytes", static_cast<int64_t>(ctx.max_upload)}};
  return ok_response({{"claim", claim}, {"unfinished", true}});
}

HttpResponse handle_queue_heartbeat(ServiceContext& ctx, const std::string& id, const std::string& text) {
  Body b(text, {"token", "lease_s"});
  const std::string token = b.token();
  const double lease = b.lease_s();
  if (!b.ok()) return errors_response(400, b.errors());
  const Held h = find_held(ctx, id, token);
  if (!h.claim) return h.refusal;
  return ctx.store.queue().heartbeat(*h.claim, lease) ? ok_response() : stale(ctx, h.claim->run_id);
}

HttpResponse handle_queue_complete(ServiceContext& ctx, const std::string& id, const std::string& text) {
  Body b(text, {"token", "result", "h5"});
  const std::string token = b.token();
  const json result = b.object("result");
  const bool with_h5 = b.flag("h5");
  if (!b.ok()) return errors_response(400, b.errors());
  const Held h = find_held(ctx, id, token);
  const auto n = parse_positive(id);
  if (!h.claim) {
    if (n) remove_quietly(staged_upload(ctx.store.files(), *n, token));  // a stale attempt's file is never used
    return h.refusal;
  }
  const fs::path staged = staged_upload(ctx.store.files(), h.claim->run_id, token);
  if (with_h5 && !fs::exists(staged))
    return error_response(400, "/h5",
                          "no HDF5 upload for run " + id + " under this token (PUT /api/queue/runs/" + id +
                              "/h5?token=TOKEN first, or send \"h5\": false)");
  // The result schema under the run's kind (which strength it must report) before anything is stored: a
  // refused result stores nothing and keeps the lease (the worker then records the attempt as failed).
  if (const auto problems = runner::check_result(ctx.store.queue().schema(), result, h.claim->kind);
      !problems.empty()) {
    json errors = json::array();
    for (const auto& p : problems)
      errors.push_back({{"path", "/result" + (p.key.empty() ? std::string() : "/" + runner::pointer_token(p.key))},
                        {"message", p.message}});
    return errors_response(422, errors);
  }
  if (!with_h5) remove_quietly(staged);
  const bool done = ctx.store.queue().complete(*h.claim, result, with_h5 ? staged : fs::path());
  if (!done) {
    remove_quietly(staged);
    return stale(ctx, h.claim->run_id);
  }
  return ok_response();
}

HttpResponse handle_queue_fail(ServiceContext& ctx, const std::string& id, const std::string& text) {
  Body b(text, {"token", "error", "exit_status"});
  const std::string token = b.token();
  const std::string error = b.text("error", kMaxError);
  const std::optional<int> status = b.exit_status();
  if (!b.ok()) return errors_response(400, b.errors());
  const Held h = find_held(ctx, id, token);
  if (!h.claim) return h.refusal;
  remove_quietly(staged_upload(ctx.store.files(), h.claim->run_id, token));
  return ctx.store.queue().fail(*h.claim, error, status) ? ok_response() : stale(ctx, h.claim->run_id);
}

HttpResponse handle_queue_release(ServiceContext& ctx, const std::string& id, const std::string& text) {
  Body b(text, {"token"});
  const std::string token = b.token();
  if (!b.ok()) return errors_response(400, b.errors());
  const Held h = find_held(ctx, id, token);
  if (!h.claim) return h.refusal;
  remove_quietly(staged_upload(ctx.store.files(), h.claim->run_id, token));
  return ctx.store.queue().release(*h.claim) ? ok_response() : stale(ctx, h.claim->run_id);
}

std::optional<HttpResponse> queue_upload_begin(ServiceContext& ctx, const QueueUpload& up, fs::path& part) {
  if (!authorized(ctx, up.authorization))
    return error_response(401, "Authorization", "missing or wrong bearer token (send 'Authorization: Bearer TOKEN')");
  for (const auto& [k, v] : up.query)
    if (k != "token") return error_response(400, k, "unknown query parameter (expected token)");
  const std::string given = up.query.count("token") ? up.query.at("token") : std::string();
  const auto token = runner::looks_like_lease_token(given) ? std::optional<std::string>(given) : std::nullopt;
  if (!token)
    return error_response(400, "token",
                          "expected ?token=T, the claim's lease token (32 hex digits), got " +
                              std::to_string(given.size()) + " characters");
  if (!up.content_length)
    return error_response(411, "Content-Length", "the HDF5 upload needs a Content-Length header (no chunked bodies)");
  if (*up.content_length > ctx.max_upload)
    return error_response(413, "body",
                          "HDF5 upload of " + std::to_string(*up.content_length) + " bytes exceeds the limit of " +
                              std::to_string(ctx.max_upload) + " bytes (shpb serve --max-upload)");
  try {
    const Held h = find_held(ctx, up.id, *token);
    if (!h.claim) return h.refusal;
    static std::atomic<unsigned> counter{0};
    part = staged_upload(ctx.store.files(), h.claim->run_id, *token);
    part += ".part" + std::to_string(getpid()) + "-" + std::to_string(counter++);
  } catch (const runner::QueueUnavailable& e) {
    return internal_error(std::string("queue busy: ") + e.what(), 503);
  }
  return std::nullopt;
}

HttpResponse queue_upload_end(ServiceContext& ctx, const QueueUpload& up, const fs::path& part, std::uint64_t received,
                              bool whole) {
  const std::uint64_t declared = up.content_length.value_or(0);
  if (!whole || received != declared) {
    remove_quietly(part);
    return error_response(400, "body",
                          "partial HDF5 upload: received " + std::to_string(received) + " of " +
                              std::to_string(declared) + " bytes; nothing stored");
  }
  const std::string token = up.query.at("token");  // checked by queue_upload_begin
  try {
    const Held h = find_held(ctx, up.id, token);  // the lease may have been lost during the transfer
    if (!h.claim) {
      remove_quietly(part);
      return h.refusal;
    }
    fs::rename(part, staged_upload(ctx.store.files(), h.claim->run_id, token));
  } catch (const runner::QueueUnavailable& e) {
    remove_quietly(part);
    return internal_error(std::string("queue busy: ") + e.what(), 503);
  } catch (const fs::filesystem_error& e) {
    remove_quietly(part);
    return internal_error(std::string("cannot stage the upload: ") + e.what());
  }
  return ok_response({{"bytes", received}});
}

}  // namespace shpb::api
