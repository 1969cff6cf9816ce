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
// Figures (token as for the API; gnuplot, runner/figures/), each drawn after the store lock is released
// (HttpResponse::unlocked): the run.h5 read and gnuplot hold up no other request. Errors name a run's
// file as "run ID's run.h5", never a path of the server; a gnuplot failure is a 500 with an id.
//   GET /api/studies/{id}/figure  ?rate=1|2|3 (default 2) &paper=auto|on|off &literature=0|1
//                                 the DIF against strain rate (SVG); 404 no study, 400 bad parameter,
//                                 409 nothing to plot yet (as /export/svg)
//   GET /api/runs/{id}/figures    200 {"figures": [{"name", "caption", "format"}], "error"}: the run's
//                                 figures and the format the page shows each in (png for a crack map of
//                                 more than 3000 breaks, else svg); [] and the reason while it has no
//                                 readable run.h5 (runner/figures/run_data.hpp says what is refused)
//   GET /api/runs/{id}/figures/{name}  ?format=svg|png (default svg)
//                                 the figure; 404 unknown run, figure or no readable run.h5
#pragma once

#include <map>
#include <string>

#include "api/handlers.hpp"

namespace shpb::api {

// One of the page's embedded files (api/web/) with the page's headers.
HttpResponse web_page(const char* file, const char* content_type);

HttpResponse handle_study_figure(ServiceContext& ctx, const std::string& id,
                                 const std::map<std::string, std::string>& query);
HttpResponse handle_run_figures(ServiceContext& ctx, const std::string& id,
                                const std::map<std::string, std::string>& query);
HttpResponse handle_run_figure(ServiceContext& ctx, const std::string& id, const std::string& name,
                               const std::map<std::string, std::string>& query);

// The policy every page response carries.
extern const char* const kContentSecurityPolicy;

}  // namespace shpb::api
