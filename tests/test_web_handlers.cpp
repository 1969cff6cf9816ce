// The web page's routes through api::dispatch, without sockets: the page's files under a same-origin
// Content-Security-Policy and without a token (the page asks for it), the figure routes behind the
// token, their errors naming the parameter, and the study status's elapsed time and time left.
#include <gtest/gtest.h>

#include <chrono>
#include <future>
#include <mutex>
#include <regex>
#include <sstream>

#include "api/cli.hpp"
#include "api/handlers.hpp"
#include "api/web_handlers.hpp"
#include "runner/worker.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"
#include "tests/synthetic_run_h5.hpp"

using nlohmann::json;
using namespace shpb::api;
using shpb::testing::TempDir;
namespace fs = std::filesystem;

namespace {

struct Api {
  TempDir dir;
  shpb::runner::Store store{dir.path, shpb::testing::fake_result_schema()};
  ServiceContext ctx{store, shpb::testing::fake_scene_ops(), "", 1 << 20};
  HttpResponse call(const std::string& method, const std::string& path, std::map<std::string, std::string> query = {},
                    const std::string& body = "", const std::string& auth = "") {
    return dispatch(ctx, HttpRequest{method, path, std::move(query), body, auth});
  }
  // Submits a fake study and computes all its runs in this process (the worker forks a child per run).
  std::string run_study(const json& study) {
    const HttpResponse r = call("POST", "/api/studies", {}, study.dump());
    EXPECT_TRUE(r.status == 201 || r.status == 200) << r.body;  // 200: an identical study, answered
    shpb::runner::WorkerOptions o;
    o.exit_when_idle = true;
    o.poll_s = 0.01;
    std::ostringstream log;
    shpb::runner::run_worker(store.queue(), store.files(), ctx.ops, o, log);
    return std::to_string(json::parse(r.body)["id"].get<int64_t>());
  }
};

json fake_h5_study() {
  return {{"name", "web"},
          {"base", {{"type", "fake"}, {"fake", {{"h5", true}, {"strength", 25}}}}},
          {"rows", {{{"wave.preset", "wave1"}}, {{"wave.preset", "wave2"}, {"contact.beta_n", 1000}}}}};
}

std::string error_path(const HttpResponse& r) { return json::parse(r.body)["errors"][0]["path"]; }

}  // namespace

TEST(WebPage, FilesAreServedWithoutTokenUnderASameOriginPolicy) {
  Api api;
  api.ctx.token = "s3cret";
  const HttpResponse page = api.call("GET", "/");
  ASSERT_EQ(page.status, 200);
  EXPECT_EQ(page.content_type, "text/html; charset=utf-8");
  EXPECT_EQ(page.headers.at("Content-Security-Policy"), kContentSecurityPolicy);
  const std::string csp = kContentSecurityPolicy;
  EXPECT_NE(csp.find("script-src 'self'"), std::string::npos);
  EXPECT_EQ(csp.find("unsafe-inline"), std::string::npos);
  EXPECT_NE(page.body.find("<script src=\"/web/app.js\"></script>"), std::string::npos);
  EXPECT_FALSE(std::regex_search(page.body, std::regex("<script>|<script [^>]*>[^<]+</script>|style=|\\son[a-z]+=")))
      << "inline script, style or handler: the policy would block it";
  EXPECT_EQ(api.call("GET", "/web/app.js").content_type, "text/javascript; charset=utf-8");
  EXPECT_EQ(api.call("GET", "/web/style.css").content_type, "text/css; charset=utf-8");
  EXPECT_NE(api.call("GET", "/web/app.js").body.find("Authorization"), std::string::npos);
  EXPECT_EQ(api.call("GET", "/web/nothing.js").status, 401);  // not a page file: an API path like any other
  EXPECT_EQ(api.call("GET", "/api/studies").status, 401);
  EXPECT_EQ(api.call("GET", "/api/studies", {}, "", "Bearer s3cret").status, 200);
  EXPECT_EQ(api.call("GET", "/api/runs/1/figures").status, 401);
  EXPECT_EQ(api.call("POST", "/").status, 401);  // only GET serves the page
}

TEST(WebPage, RunFiguresAreListedAndDrawnFromTheRunsH5) {
  Api api;
  api.run_study(fake_h5_study());
  // Runs: 1 the static reference, 2 and 3 the rows.
  const HttpResponse list = api.call("GET", "/api/runs/2/figures");
  ASSERT_EQ(list.status, 200) << list.body;
  const json l = json::parse(list.body);
  EXPECT_TRUE(l["error"].is_null());
  std::vector<std::string> names;
  for (const auto& f : l["figures"]) names.push_back(f["name"]);
  EXPECT_EQ(names, (std::vector<std::string>{"gauges", "faces", "stress", "cracks_face"}));
  const HttpResponse svg = api.call("GET", "/api/runs/2/figures/stress");
  ASSERT_EQ(svg.status, 200) << svg.body;
  EXPECT_EQ(svg.content_type, "image/svg+xml");
  EXPECT_NE(svg.body.find("peak: 25 MPa at 450 us"), std::string::npos);
  EXPECT_EQ(svg.headers.at("Content-Security-Policy").find("script"), std::string::npos);

  EXPECT_EQ(error_path(api.call("GET", "/api/runs/2/figures/bogus")), "name");
  EXPECT_EQ(api.call("GET", "/api/runs/2/figures/stress_strain").status, 404);  // a static figure of an SHPB run
  EXPECT_EQ(error_path(api.call("GET", "/api/runs/99/figures")), "id");
  EXPECT_EQ(error_path(api.call("GET", "/api/runs/2/figures", {{"x", "1"}})), "x");
  EXPECT_EQ(api.call("POST", "/api/runs/2/figures/stress").status, 405);
}

TEST(WebPage, ARunWithoutReadableH5ListsNoFiguresAndSaysWhy) {
  Api api;
  api.run_study({{"name", "plain"}, {"base", {{"type", "fake"}}}, {"rows", {{{"wave.preset", "wave1"}}}}});
  const json l = json::parse(api.call("GET", "/api/runs/2/figures").body);
  EXPECT_TRUE(l["figures"].empty());
  EXPECT_NE(l["error"].get<std::string>().find("is not an HDF5 file"), std::string::npos) << l.dump();
  EXPECT_EQ(api.call("GET", "/api/runs/2/figures/stress").status, 404);
}

TEST(WebPage, StudyFigureTakesRatePaperAndLiteratureAndNamesABadParameter) {
  Api api;
  const std::string id = api.run_study(fake_h5_study());
  const HttpResponse svg = api.call("GET", "/api/studies/" + id + "/figure", {{"rate", "3"}, {"literature", "1"}});
  ASSERT_EQ(svg.status, 200) << svg.body;
  EXPECT_NE(svg.body.find("strain rate, method (3) [1/s]"), std::string::npos);
  EXPECT_NE(svg.body.find("fib Model Code 2010"), std::string::npos);
  EXPECT_EQ(svg.body.find("Table 7 (paper)"), std::string::npos);  // a fake study is not the paper's
  EXPECT_NE(api.call("GET", "/api/studies/" + id + "/figure", {{"paper", "on"}})
                .body.find("Table 7 (paper), beta' x1e4 beside"),
            std::string::npos);
  EXPECT_EQ(error_path(api.call("GET", "/api/studies/" + id + "/figure", {{"rate", "4"}})), "rate");
  EXPECT_EQ(error_path(api.call("GET", "/api/studies/" + id + "/figure", {{"paper", "yes"}})), "paper");
  EXPECT_EQ(error_path(api.call("GET", "/api/studies/" + id + "/figure", {{"literature", "true"}})), "literature");
  EXPECT_EQ(error_path(api.call("GET", "/api/studies/" + id + "/figure", {{"bogus", "1"}})), "bogus");
  EXPECT_EQ(api.call("GET", "/api/studies/77/figure").status, 404);
  // Nothing done yet: 409 with the reason.
  const HttpResponse queued =
      api.call("POST", "/api/studies", {}, json{{"base", {{"type", "fake"}, {"specimen", {{"seed", 9}}}}}}.dump());
  const std::string q = std::to_string(json::parse(queued.body)["id"].get<int64_t>());
  const HttpResponse none = api.call("GET", "/api/studies/" + q + "/figure");
  EXPECT_EQ(none.status, 409);
  EXPECT_EQ(error_path(none), "figure");
  // The export of the same figure says the same, in the same form.
  const HttpResponse export_none = api.call("GET", "/api/studies/" + q + "/export/svg");
  EXPECT_EQ(export_none.status, 409) << export_none.body;
  EXPECT_EQ(export_none.content_type, "application/json");
  EXPECT_EQ(export_none.body, none.body);
  const HttpResponse exported = api.call("GET", "/api/studies/" + id + "/export/svg", {{"rate", "3"}});
  ASSERT_EQ(exported.status, 200) << exported.body;
  EXPECT_EQ(exported.content_type, "image/svg+xml");
  EXPECT_NE(exported.body.find("strain rate, method (3) [1/s]"), std::string::npos);
}

std::string h5_of(Api& api, const std::string& run) {
  return json::parse(api.call("GET", "/api/runs/" + run).body)["h5_path"];
}

// A hostile run.h5 (a worker uploads it) is refused before anything is read or drawn, by a message
// that names the run, never a path of the server.
TEST(WebPage, AHostileRunFileIsRefusedQuicklyNamingTheRunNotTheServersPath) {
  Api api;
  api.run_study(fake_h5_study());
  const std::string h5 = h5_of(api, "2");
  for (const auto what : {shpb::testing::Hostile::huge_contiguous, shpb::testing::Hostile::nan_sample,
                          shpb::testing::Hostile::string_dataset}) {
    shpb::testing::write_hostile_run_h5(h5, what);
    const auto t0 = std::chrono::steady_clock::now();
    const HttpResponse r = api.call("GET", "/api/runs/2/figures/stress");
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
    EXPECT_EQ(r.status, 404) << r.body;
    const std::string message = json::parse(r.body)["errors"][0]["message"];
    EXPECT_EQ(message.rfind("run 2's run.h5: dataset ", 0), 0u) << message;
    EXPECT_EQ(r.body.find(api.dir.path.string()), std::string::npos) << r.body;
    const json list = json::parse(api.call("GET", "/api/runs/2/figures").body);
    EXPECT_TRUE(list["figures"].empty());
    EXPECT_EQ(list["error"], message);
  }
}

// A figure is drawn after the store lock is released: with gnuplot held on purpose, the lock is free
// and another route answers; a gnuplot failure is answered by an id, its text (server paths) logged.
TEST(WebPage, FiguresAreDrawnOutsideTheStoreLockAndGnuplotFailuresNameNoPath) {
  Api api;
  std::mutex store_lock;
  api.ctx.store_lock = &store_lock;
  api.run_study(fake_h5_study());
  const fs::path bin = api.dir.path / "bin", started = api.dir.path / "started", go = api.dir.path / "go";
  fs::create_directories(bin);
  const std::string real = "/usr/bin/gnuplot";
  shpb::testing::write_text(bin / "gnuplot",
                            "#!/bin/sh\ntouch '" + started.string() + "'\nwhile [ ! -e '" + go.string() +
                                "' ]; do sleep 0.02; done\n[ -e '" + (api.dir.path / "fail").string() +
                                "' ] && { echo \"gnuplot: cannot open $1\" >&2; exit 1; }\nexec " + real + " \"$@\"\n");
  fs::permissions(bin / "gnuplot", fs::perms::owner_all);
  const std::string path = std::getenv("PATH") ? std::getenv("PATH") : "";
  setenv("PATH", (bin.string() + ":" + path).c_str(), 1);
  auto figure = std::async(std::launch::async, [&] { return api.call("GET", "/api/runs/2/figures/stress"); });
  struct LetGo {  // gnuplot let go whatever fails (destroyed before `figure`, which waits for it)
    fs::path go, bin_path;
    std::string path;
    ~LetGo() {
      shpb::testing::write_text(go, "");
      setenv("PATH", path.c_str(), 1);
    }
  } let_go{go, bin, path};
  ASSERT_TRUE(shpb::testing::wait_until([&] { return fs::exists(started); }, 30));
  // gnuplot is running: the lock is free and a store route answers.
  const bool free = store_lock.try_lock();
  if (free) store_lock.unlock();
  EXPECT_TRUE(free) << "the store lock is held while gnuplot draws";
  auto list = std::async(std::launch::async, [&] { return api.call("GET", "/api/studies").status; });
  ASSERT_EQ(list.wait_for(std::chrono::seconds(30)), std::future_status::ready);
  EXPECT_EQ(list.get(), 200);
  shpb::testing::write_text(go, "");
  const HttpResponse r = figure.get();
  EXPECT_EQ(r.status, 200) << r.body;
  // gnuplot fails: the client gets an id, not gnuplot's text with the temporary folder's path.
  shpb::testing::write_text(api.dir.path / "fail", "");
  const HttpResponse failed = api.call("GET", "/api/runs/2/figures/stress");
  setenv("PATH", path.c_str(), 1);
  EXPECT_EQ(failed.status, 500);
  EXPECT_EQ(failed.body.find("/tmp"), std::string::npos) << failed.body;
  EXPECT_NE(failed.body.find("internal error (id "), std::string::npos) << failed.body;
}

TEST(WebPage, StudyStatusGivesElapsedTimeAndTimeLeft) {
  Api api;
  const HttpResponse r = api.call("POST", "/api/studies", {}, fake_h5_study().dump());
  const json before = json::parse(api.call("GET", "/api/studies/1").body);
  EXPECT_TRUE(before["eta_s"].is_null());  // nothing finished: no estimate
  EXPECT_GE(before["elapsed_s"].get<double>(), 0.0);
  api.run_study(fake_h5_study());  // the same runs: all done now
  const json after = json::parse(api.call("GET", "/api/studies/1").body);
  EXPECT_EQ(after["finished"], true);
  EXPECT_EQ(after["eta_s"], 0.0);
  EXPECT_GT(after["elapsed_s"].get<double>(), 0.0);
  EXPECT_LT(after["elapsed_s"].get<double>(), 60.0);
  (void)r;
}

// `shpb figures` on what it cannot use or write: a hostile run.h5 is an input error naming the file and
// the dataset (exit 2, no folder made); a study's DIF figure whose file cannot be written (a folder in
// its place, a full disk) is exit 1 naming the file, and nothing is listed as written.
TEST(FiguresCli, AHostileRunFileIsExit2AndAnUnwritableStudyFigureIsExit1) {
  Api api;
  const std::string id = api.run_study(fake_h5_study());
  const auto cli = [&](const shpb::api::Args& args, std::string* out_text = nullptr) {
    std::ostringstream out, err;
    const int code = run_cli(args, out, err, api.ctx.ops);
    if (out_text) *out_text = out.str() + err.str();
    return std::make_pair(code, err.str());
  };
  const fs::path h5 = api.dir.path / "hostile.h5", outs = api.dir.path / "figs";
  shpb::testing::write_hostile_run_h5(h5, shpb::testing::Hostile::huge_chunked);
  const auto hostile = cli({"figures", h5.string(), "--out", outs.string()});
  EXPECT_EQ(hostile.first, 2);
  EXPECT_EQ(hostile.second, "shpb figures: RUN: " + h5.string() +
                                ": dataset /specimen/stress declares 8589934592 rows (at most 8388608)\n");
  EXPECT_FALSE(fs::exists(outs));

  const fs::path study_out = api.dir.path / "study-figs";
  fs::create_directories(study_out / "dif_rate2.svg");  // a folder in the figure's place
  std::string all;
  const auto folder =
      cli({"figures", "--study", id, "--data", api.dir.path.string(), "--out", study_out.string()}, &all);
  EXPECT_EQ(folder.first, 1) << all;
  EXPECT_EQ(folder.second,
            "shpb figures: cannot write " + (study_out / "dif_rate2.svg").string() + " (a folder is in its place)\n");
  EXPECT_EQ(all.find("\"figures\""), std::string::npos) << all;  // nothing listed as written
  if (fs::exists("/dev/full")) {                                 // a full disk
    fs::remove(study_out / "dif_rate2.svg");
    fs::create_symlink("/dev/full", study_out / "dif_rate2.svg");
    const auto full = cli({"figures", "--study", id, "--data", api.dir.path.string(), "--out", study_out.string()});
    EXPECT_EQ(full.first, 1);
    EXPECT_EQ(full.second, "shpb figures: cannot write " + (study_out / "dif_rate2.svg").string() + "\n");
  }
  const auto ok =
      cli({"figures", "--study", id, "--data", api.dir.path.string(), "--out", (api.dir.path / "ok").string()});
  EXPECT_EQ(ok.first, 0) << ok.second;
  EXPECT_GT(fs::file_size(api.dir.path / "ok" / "dif_rate2.svg"), 1000u);
}
