// api/web_handlers: the web page of `shpb serve` and the figure routes it shows, as plain functions like
// api/handlers.hpp (their routes are in api/routes.cpp).
//
// Page (no token needed: it asks for one and sends it as "Authorization: Bearer ..." on every API call;
// the token is kept in the tab's sessionStorage, never in a URL):
//   GET /                         index.html (the whole page: study list, study, run, submit views)
//   GET /web/app.js, /web/style.css
// Its files are embedded in the binary at configure time (api/web/, cmake/embed_files.cmake). Every
// page response carries a Content-Security-Policy that allows scripts, styles, images and fetches from
// the same origin only (images also from blob: URLs, which the page makes from authenticated fetches).
//
// Figures (token as for the API; gnuplot SVG, runner/figures/):
//   GET /api/studies/{id}/figure  ?rate=1|2|3 (default 2) &paper=auto|on|off &literature=0|1
//                                 the DIF against strain rate; 404 no study, 400 bad parameter,
//                                 409 nothing to plot yet
//   GET /api/runs/{id}/figures    200 {"figures": [{"name", "caption"}], "error"}: the run's figures
//                                 ([] and an error while it has no readable run.h5)
//   GET /api/runs/{id}/figures/{name}   the figure (image/svg+xml); 404 unknown run, figure or no run.h5
#pragma once

#include <map>
#include <string>

#include "api/handlers.hpp"

namespace shpb::api {

// One of the page's embedded files (api/web/) with the page's headers.
HttpResponse web_page(const char* file, const char* content_type);

HttpResponse handle_study_figure(ServiceContext& ctx, const std::string& id, const std::map<std::string, std::string>& query);
HttpResponse handle_run_figures(ServiceContext& ctx, const std::string& id, const std::map<std::string, std::string>& query);
HttpResponse handle_run_figure(ServiceContext& ctx, const std::string& id, const std::string& name,
                               const std::map<std::string, std::string>& query);

// The policy every page response carries.
extern const char* const kContentSecurityPolicy;

}  // namespace shpb::api
