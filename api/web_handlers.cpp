// api/web_handlers: see web_handlers.hpp.
#include "api/web_handlers.hpp"

#include <filesystem>
#include <memory>
#include <algorithm>
#include <variant>
#include <string_view>

#include "runner/figures/dif_figure.hpp"
#include "runner/figures/run_figures.hpp"

namespace shpb::api {

std::string_view web_file(std::string_view name);  // generated from api/web/ (api/CMakeLists.txt)

namespace figs = runner::figures;
using nlohmann::json;

const char* const kContentSecurityPolicy =
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob:; connect-src 'self'; "
    "base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

namespace {

// An SVG opened on its own is a document: no scripts, its inline styles only.
const char* const kSvgPolicy = "default-src 'none'; style-src 'unsafe-inline'; img-src data:";

HttpResponse page_file(const char* name, const char* type) {
  HttpResponse r;
  r.content_type = type;
  r.body = std::string(web_file(name));
  r.headers = {{"Content-Security-Policy", kContentSecurityPolicy},
               {"X-Content-Type-Options", "nosniff"},
               {"Referrer-Policy", "no-referrer"},
               {"Cache-Control", "no-cache"}};
  return r;
}

HttpResponse svg(std::string body) {
  HttpResponse r;
  r.content_type = "image/svg+xml";
  r.body = std::move(body);
  r.headers = {
      {"Content-Security-Policy", kSvgPolicy}, {"X-Content-Type-Options", "nosniff"}, {"Cache-Control", "no-cache"}};
  return r;
}

HttpResponse image(std::string body, figs::Format format) {
  HttpResponse r = svg(std::move(body));
  r.content_type = figs::format_content_type(format);
  return r;
}

// A drawn figure, 409 when there is nothing to plot; any other failure (gnuplot's text names the
// server's temporary files) is logged and answered by an id (internal_error).
template <class Draw>
HttpResponse figure_answer(Draw draw, figs::Format format) {
  try {
    return image(draw(), format);
  } catch (const runner::NothingToPlot& e) {
    return error_response(409, "figure", e.what());
  } catch (const std::exception& e) {
    return internal_error(std::string("figure: ") + e.what());
  }
}

std::optional<int64_t> parse_id(const std::string& s) {
  if (s.empty() || s.size() > 18 || s.find_first_not_of("0123456789") != std::string::npos) return std::nullopt;
  return std::stoll(s);
}

std::optional<HttpResponse> bad_query(const std::map<std::string, std::string>& query,
                                      const std::vector<std::string>& known) {
  for (const auto& [key, value] : query)
    if (std::find(known.begin(), known.end(), key) == known.end()) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      return error_response(400, key, "unknown query parameter (expected " + (list.empty() ? "none" : list) + ")");
    }
  return std::nullopt;
}

HttpResponse study_figure(ServiceContext& ctx, const std::string& id, const std::map<std::string, std::string>& q) {
  if (auto bad = bad_query(q, {"rate", "paper", "literature"})) return *bad;
  const auto n = parse_id(id);
  const auto status = n ? ctx.store.catalog().status(*n) : std::nullopt;
  if (!status) return error_response(404, "id", "no study with id '" + id + "'");
  figs::DifFigureOptions o;
  if (q.count("rate")) {
    const std::string& r = q.at("rate");
    if (r != "1" && r != "2" && r != "3") return error_response(400, "rate", "expected 1, 2 or 3, got '" + r + "'");
    o.rate_method = r[0] - '0';
  }
  if (q.count("paper")) {
    const std::string& p = q.at("paper");
    if (p != "auto" && p != "on" && p != "off")
      return error_response(400, "paper", "expected auto, on or off, got '" + p + "'");
    o.paper = p == "on" ? figs::PaperOverlay::on : p == "off" ? figs::PaperOverlay::off : figs::PaperOverlay::automatic;
  }
  if (q.count("literature")) {
    const std::string& l = q.at("literature");
    if (l != "0" && l != "1") return error_response(400, "literature", "expected 0 or 1, got '" + l + "'");
    o.literature = l == "1";
  }
  // The rows are read under the store lock; gnuplot runs after dispatch() has released it.
  auto table = std::make_shared<runner::Table>(
      runner::Table{*n, (*status)["name"].get<std::string>(), ctx.store.reports().table_rows(*n)});
  HttpResponse r;
  r.unlocked = [table, o] {
    return figure_answer([&] { return figs::render_dif_figure(*table, o, figs::Format::svg); }, figs::Format::svg);
  };
  return r;
}

// The run's run.h5 path (under the store lock), or the error response saying why there is none.
std::variant<std::string, HttpResponse> run_h5(ServiceContext& ctx, const std::string& id) {
  const auto n = parse_id(id);
  const auto info = n ? ctx.store.reports().run_info(*n) : std::nullopt;
  if (!info) return error_response(404, "id", "no run with id '" + id + "'");
  const json& h5 = (*info)["h5_path"];
  if (!h5.is_string() || !std::filesystem::exists(h5.get<std::string>()))
    return error_response(404, "h5",
                          "run " + id + " has no run.h5 (state: " + (*info)["state"].get<std::string>() + ")");
  return h5.get<std::string>();
}

// Reads the run file (outside the store lock: the caller runs in HttpResponse::unlocked). Its errors
// name the file as "run ID's run.h5", never by its path on the server.
std::variant<figs::RunData, HttpResponse> read_run_file(const std::string& path, const std::string& id) {
  try {
    return figs::read_run(path, "run " + id + "'s run.h5");
  } catch (const figs::RunFileError& e) {
    return error_response(404, "h5", e.what());
  }
}

// Crack maps of more points than this are served as PNG on the page: an SVG of 10^5 markers takes
// Chromium seconds to lay out.
constexpr size_t kSvgPointsAtMost = 3000;

figs::Format page_format(const figs::RunFigure& f, const figs::RunData& run) {
  return f.name.rfind("cracks", 0) == 0 && run.cracks.time.size() > kSvgPointsAtMost ? figs::Format::png
                                                                                     : figs::Format::svg;
}

HttpResponse run_figure_list(ServiceContext& ctx, const std::string& id) {
  auto h5 = run_h5(ctx, id);
  if (auto* err = std::get_if<HttpResponse>(&h5)) {
    if (err->status == 404 && json::parse(err->body)["errors"][0]["path"] == "id") return *err;
    HttpResponse r;
    r.body = json{{"figures", json::array()}, {"error", json::parse(err->body)["errors"][0]["message"]}}.dump(2) + "\n";
    return r;
  }
  HttpResponse r;
  r.unlocked = [path = std::get<std::string>(h5), id] {
    auto data = read_run_file(path, id);
    json list = json::array();
    HttpResponse out;
    if (auto* err = std::get_if<HttpResponse>(&data)) {
      out.body = json{{"figures", list}, {"error", json::parse(err->body)["errors"][0]["message"]}}.dump(2) + "\n";
      return out;
    }
    const auto& run = std::get<figs::RunData>(data);
    for (const figs::RunFigure* f : figs::figures_for(run))
      list.push_back({{"name", f->name}, {"caption", f->caption}, {"format", figs::format_name(page_format(*f, run))}});
    out.body = json{{"figures", list}, {"error", nullptr}}.dump(2) + "\n";
    return out;
  };
  return r;
}

HttpResponse run_figure(ServiceContext& ctx, const std::string& id, const std::string& name,
                        const std::map<std::string, std::string>& q) {
  const figs::RunFigure* figure = figs::find_run_figure(name);
  if (!figure) return error_response(404, "name", "no run figure named '" + name + "'");
  figs::Format format = figs::Format::svg;
  if (q.count("format")) {
    const std::string& f = q.at("format");
    if (f != "svg" && f != "png")
      return error_response(400, "format", "expected svg or png, got '" + f.substr(0, 40) + "'");
    format = figs::parse_format(f);
  }
  auto h5 = run_h5(ctx, id);
  if (auto* err = std::get_if<HttpResponse>(&h5)) return *err;
  HttpResponse r;
  r.unlocked = [path = std::get<std::string>(h5), id, name, figure, format] {
    auto data = read_run_file(path, id);
    if (auto* err = std::get_if<HttpResponse>(&data)) return *err;
    const auto& run = std::get<figs::RunData>(data);
    if (!figure->applies(run))
      return error_response(404, "name", "figure '" + name + "' does not apply to a " + run.scene_type + " run");
    return figure_answer([&] { return figs::render_run_figure(*figure, run, format); }, format);
  };
  return r;
}

}  // namespace

HttpResponse web_page(const char* file, const char* content_type) { return page_file(file, content_type); }

HttpResponse handle_study_figure(ServiceContext& ctx, const std::string& id,
                                 const std::map<std::string, std::string>& query) {
  return study_figure(ctx, id, query);
}

HttpResponse handle_run_figures(ServiceContext& ctx, const std::string& id,
                                const std::map<std::string, std::string>& query) {
  if (auto bad = bad_query(query, {})) return *bad;
  return run_figure_list(ctx, id);
}

HttpResponse handle_run_figure(ServiceContext& ctx, const std::string& id, const std::string& name,
                               const std::map<std::string, std::string>& query) {
  if (auto bad = bad_query(query, {"format"})) return *bad;
  return run_figure(ctx, id, name, query);
}

}  // namespace shpb::api
