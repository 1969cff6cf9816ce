// api/study_actions: see study_actions.hpp.
#include "api/study_actions.hpp"

#include <optional>

#include "api/service_cli.hpp"
#include "runner/bounded_json.hpp"
#include "runner/table_writer.hpp"
#include "runner/figures/dif_figure.hpp"
#include <memory>

namespace shpb::api {

using nlohmann::json;

namespace {

std::optional<int64_t> parse_id(const std::string& s) {
  if (s.empty() || s.size() > 18) return std::nullopt;
  for (char c : s)
    if (c < '0' || c > '9') return std::nullopt;
  const int64_t v = std::stoll(s);
  return v > 0 ? std::optional<int64_t>(v) : std::nullopt;
}

std::string shorten(const std::string& s) { return s.size() > 60 ? s.substr(0, 60) + "..." : s; }

HttpResponse json_response(int status, const json& j) {
  HttpResponse r;
  r.status = status;
  r.body = j.dump(2) + "\n";
  return r;
}

HttpResponse no_study(const std::string& id) {
  return error_response(404, "id", "no study with id '" + shorten(id) + "'");
}

}  // namespace

HttpResponse handle_study_retry(ServiceContext& ctx, const std::string& id, const std::string& body) {
  const auto n = parse_id(id);
  if (!n || !ctx.store.catalog().exists(*n)) return no_study(id);
  std::optional<int64_t> run;
  if (body.find_first_not_of(" \t\r\n") != std::string::npos) {
    json j;
    try {
      j = runner::parse_bounded_json(body);
    } catch (const std::exception& e) {
      return error_response(400, "", std::string("body is not JSON: ") + e.what());
    }
    if (!j.is_object())
      return error_response(400, "", "expected a JSON object ({} or {\"run\": R}), got " + shorten(j.dump()));
    for (const auto& [k, v] : j.items())
      if (k != "run") return error_response(400, "/" + k, "unknown key (expected run)");
    if (j.contains("run")) {
      const json& r = j["run"];
      if (!r.is_number_integer() || r.get<int64_t>() < 1)
        return error_response(400, "/run", "expected a run id (an integer >= 1), got " + shorten(r.dump()));
      run = r.get<int64_t>();
    }
  }
  const runner::RetryResult r = ctx.store.catalog().retry(*n, run);
  using S = runner::RetryResult::Status;
  const std::string why = retry_refusal(r, *n, run);
  if (r.status == S::no_study) return no_study(id);
  if (r.status == S::not_in_study) return error_response(404, "/run", why);
  if (r.status != S::ok) return error_response(409, run ? "/run" : "id", why);
  return json_response(200, {{"id", *n}, {"requeued", r.runs.size()}, {"runs", r.runs}});
}

HttpResponse handle_study_exports(ServiceContext& ctx, const std::string& id) {
  const auto n = parse_id(id);
  if (!n || !ctx.store.catalog().exists(*n)) return no_study(id);
  json formats = json::array();
  for (const runner::TableWriter* w : runner::table_writers())
    formats.push_back({{"format", w->name()},
                       {"content_type", w->content_type()},
                       {"url", "/api/studies/" + std::to_string(*n) + "/export/" + w->name()}});
  return json_response(200, {{"id", *n}, {"formats", formats}});
}

HttpResponse handle_study_export(ServiceContext& ctx, const std::string& id, const std::string& format,
                                 const std::map<std::string, std::string>& query) {
  const auto n = parse_id(id);
  if (!n || !ctx.store.catalog().exists(*n)) return no_study(id);
  const runner::TableWriter* writer = runner::find_table_writer(format);
  if (!writer)
    return error_response(400, "format",
                          "unknown format '" + shorten(format) + "' (expected " +
                              runner::table_writer_names(/*with_figures=*/true) + ")");
  runner::ExportOptions options;
  for (const auto& [key, value] : query) {
    if (key == "summary" && (value == "0" || value == "1" || value == "true" || value == "false")) {
      options.summary = value == "1" || value == "true";
    } else if (key == "rate" && (value == "1" || value == "2" || value == "3")) {
      options.rate_method = value[0] - '0';
    } else if (key == "summary" || key == "rate") {
      return error_response(400, key,
                            (key == "summary" ? "expected 0, 1, true or false, got '" : "expected 1, 2 or 3, got '") +
                                shorten(value) + "'");
    } else {
      return error_response(400, key, "unknown query parameter (expected summary, rate)");
    }
  }
  HttpResponse r;
  if (writer->is_figure()) {  // the page's DIF figure, drawn after the store lock is released
    auto table = std::make_shared<runner::Table>(
        runner::Table{*n, "study " + std::to_string(*n), ctx.store.reports().table_rows(*n)});
    r.unlocked = [table, options, n = *n, ext = writer->extension()] {
      runner::figures::DifFigureOptions o;
      o.rate_method = options.rate_method;
      HttpResponse out;
      try {
        out.body = runner::figures::render_dif_figure(*table, o, runner::figures::Format::svg);
      } catch (const runner::NothingToPlot& e) {
        return error_response(409, "figure", e.what());
      } catch (const std::exception& e) {
        return internal_error(std::string("svg export: ") + e.what());  // gnuplot's text names server files
      }
      out.content_type = "image/svg+xml";
      out.headers["Content-Disposition"] = "attachment; filename=\"study-" + std::to_string(n) + "." + ext + "\"";
      return out;
    };
    return r;
  }
  try {
    r.body = runner::render(*writer, {*n, "study " + std::to_string(*n), ctx.store.reports().table_rows(*n)}, options);
  } catch (const std::runtime_error& e) {
    return error_response(500, "format", "cannot write the " + writer->name() + " export: " + e.what());
  }
  r.content_type = writer->content_type();
  r.headers["Content-Disposition"] = "attachment; filename=\"study-" + std::to_string(*n) +
                                     (options.summary ? "-summary." : ".") + writer->extension() + "\"";
  return r;
}

}  // namespace shpb::api
