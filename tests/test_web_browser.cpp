// The web page of `shpb serve` in a real browser: headless Chromium (tests/cdp_browser.hpp) on the
// `shpb_fake` binary's server (the real service over the fake solver) and its real worker processes.
// Every wait is for a state of the page or the store, never a fixed sleep. Without Chromium the tests
// skip, saying so. With SHPB_SCREENSHOTS=DIR each test leaves a screenshot of its page there (the
// the docs/*.png are made that way).
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include "tests/cdp_browser.hpp"
#include "tests/service_test_util.hpp"

using nlohmann::json;
using namespace shpb::testing;

namespace {

// A `shpb_fake serve --workers 0` on a fresh data folder; runs are computed by the workers a test starts.
struct Server {
  TempDir dir;
  int port = free_port();
  std::string token;
  pid_t pid = -1;
  explicit Server(std::string bearer = "") : token(std::move(bearer)) {
    std::vector<std::string> env;
    if (!token.empty()) env.push_back("SHPB_TOKEN=" + token);
    pid = spawn_fake({"serve", "--port", std::to_string(port), "--workers", "0", "--data", data().string()},
                     dir.path / "serve.out", dir.path / "serve.err", env);
    httplib::Client c("127.0.0.1", port);
    const bool up = wait_until([&] { return c.Get("/") != nullptr; }, 20);
    if (!up) throw std::runtime_error("shpb_fake serve did not start: " + slurp(dir.path / "serve.err"));
  }
  ~Server() {
    kill(pid, SIGTERM);
    if (wait_exit(pid, 5) < 0) kill_and_reap(pid);
  }
  fs::path data() const { return dir.path / "data"; }
  std::string url(const std::string& hash = "#/") const {
    return "http://127.0.0.1:" + std::to_string(port) + "/" + hash;
  }
  httplib::Result http(const std::string& method, const std::string& path, const std::string& body = "") const {
    httplib::Client c("127.0.0.1", port);
    httplib::Headers h;
    if (!token.empty()) h.emplace("Authorization", "Bearer " + token);
    return method == "POST" ? c.Post(path.c_str(), h, body, "application/json") : c.Get(path.c_str(), h);
  }
  int64_t submit(const json& study) const {
    const auto r = http("POST", "/api/studies", study.dump());
    if (!r || r->status != 201) throw std::runtime_error("submit failed: " + (r ? r->body : std::string("no answer")));
    return json::parse(r->body)["id"];
  }
  // A worker process: `--max-runs N` stops it after N attempts, else it exits when nothing is left.
  void work(int max_runs = 0) const {
    std::vector<std::string> args = {"worker", "--data", data().string(), "--poll", "0.05", "--lease", "5"};
    if (max_runs > 0) args.insert(args.end(), {"--max-runs", std::to_string(max_runs)});
    else args.push_back("--exit-when-idle");
    const pid_t w = spawn_fake(args, dir.path / "worker.out", dir.path / "worker.err");
    if (wait_exit(w, 60) != 0) throw std::runtime_error("worker failed: " + slurp(dir.path / "worker.err"));
  }
};

std::string js(const std::string& s) { return json(s).dump(); }  // a JavaScript string literal

void shot(Page& page, const std::string& name, int height = 800) {
  if (const char* dir = std::getenv("SHPB_SCREENSHOTS"); dir && *dir)
    page.screenshot(fs::path(dir) / name, 1200, height);
}

#define REQUIRE_CHROMIUM()                                                                                   \
  const auto chromium = find_chromium();                                                                     \
  if (!chromium)                                                                                             \
  GTEST_SKIP() << "Chromium not found (Debian: apt install chromium; or set SHPB_CHROMIUM): the web page's " \
                  "browser tests need a real browser"

const std::string kHostile = "<img src=x onerror=\"window.pwned=1\">'\"&amp; study";

json fake_study(int rows, bool h5 = false) {
  json r = json::array();
  for (int i = 0; i < rows; ++i)
    r.push_back({{"wave.preset", "wave" + std::to_string(i % 3 + 1)}, {"contact.beta_n", 1000 * i}});
  return {{"name", kHostile}, {"base", {{"type", "fake"}, {"fake", {{"h5", h5}, {"strength", 25}}}}}, {"rows", r}};
}

std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> out(1);
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted && c == '"' && i + 1 < line.size() && line[i + 1] == '"') out.back() += '"', ++i;
    else if (c == '"') quoted = !quoted;
    else if (c == ',' && !quoted) out.emplace_back();
    else out.back() += c;
  }
  return out;
}

}  // namespace

TEST(Browser, StudyListShowsTheStudyAndItsProgressAdvancesAsRunsFinishWithoutReload) {
  REQUIRE_CHROMIUM();
  Server server;
  server.submit(fake_study(3));  // 3 rows and their shared static reference: 4 runs
  Browser browser(*chromium);
  Page page = browser.open(server.url("#/"));
  const std::string row = "document.querySelector('#studies tr[data-study-id=\"1\"]')";
  const std::string bar = row + ".querySelector('progress')";
  ASSERT_TRUE(page.wait_for(row + " !== null", 20));
  EXPECT_EQ(page.eval(row + ".querySelector('td.name a').textContent"), kHostile);  // shown as text
  EXPECT_EQ(page.eval("typeof window.pwned"), "undefined");
  EXPECT_EQ(page.eval("document.querySelectorAll('#studies img').length"), 0);
  EXPECT_EQ(page.eval(bar + ".dataset.total"), "4");
  EXPECT_EQ(page.eval(bar + ".dataset.finished"), "0");
  EXPECT_EQ(page.eval(row + ".querySelector('[data-count=\"queued\"]').textContent"), "queued 4");
  page.eval("window.sameDocument = 1");

  server.work(1);  // one attempt, then the worker exits
  ASSERT_TRUE(page.wait_for(bar + ".dataset.finished === '1'", 20)) << page.eval(row + ".textContent");
  EXPECT_EQ(page.eval(bar + ".value"), 1);
  EXPECT_EQ(page.eval(row + ".querySelector('[data-count=\"done\"]').textContent"), "done 1");
  EXPECT_NE(page.eval(row + ".querySelector('[data-eta]').textContent").get<std::string>().find("ETA "),
            std::string::npos);
  shot(page, "studies.png", 420);

  server.work();
  ASSERT_TRUE(page.wait_for(bar + ".dataset.finished === '4'", 20));
  EXPECT_EQ(page.eval(row + ".dataset.finished"), "true");
  EXPECT_EQ(page.eval(row + ".querySelector('[data-eta]').textContent"), "finished");
  EXPECT_EQ(page.eval("window.sameDocument"), 1);  // refreshed in place, never reloaded
  EXPECT_GE(std::stoi(page.eval("document.body.dataset.refreshes").get<std::string>()), 3);
}

TEST(Browser, BadStudyShowsEachErrorBesideItsJsonPathAndNothingIsStored) {
  REQUIRE_CHROMIUM();
  Server server;
  const json bad = {
      {"name", "bad"},
      {"base", {{"type", "fake"}}},
      {"rows", {{{"contact.beta_n", -1}}, {{"wave.preset", "wave9"}}, {{"wave.preset", "wave2"}, {"bogus", 1}}}}};
  // What the server says about it (and stores nothing).
  const auto direct = server.http("POST", "/api/studies", bad.dump(2));
  ASSERT_EQ(direct->status, 400);
  const json errors = json::parse(direct->body)["errors"];
  ASSERT_GE(errors.size(), 3u) << errors.dump();

  Browser browser(*chromium);
  Page page = browser.open(server.url("#/submit"));
  ASSERT_TRUE(page.wait_for("document.getElementById('study-text') !== null", 20));
  page.eval("document.getElementById('study-text').value = " + js(bad.dump(2)) +
            "; document.getElementById('submit').click()");
  ASSERT_TRUE(page.wait_for("document.getElementById('submit-errors') !== null", 20));
  EXPECT_EQ(page.eval("document.querySelectorAll('#submit-errors li').length"), errors.size());
  for (const auto& e : errors) {
    const std::string path = e["path"], message = e["message"];
    const std::string find =
        "[...document.querySelectorAll('.error-note')].find(n => n.dataset.path === " + js(path) + ")";
    ASSERT_EQ(page.eval(find + " !== undefined"), true) << path;
    EXPECT_EQ(page.eval(find + ".textContent"), "\u2190 " + (path.empty() ? "/" : path) + ": " + message);
    // Beside the line of that path, or of its nearest existing parent (a key that is not there).
    const std::string line = page.eval(find + ".parentElement.dataset.pointer");
    EXPECT_EQ(path.rfind(line, 0), 0u) << path << " is shown at " << line;
    const std::string item =
        "[...document.querySelectorAll('#submit-errors li')].find(n => n.dataset.path === " + js(path) + ")";
    EXPECT_EQ(page.eval(item + ".textContent"), (path.empty() ? "/" : path) + " " + message);
  }
  // The wrong preset sits on its own line.
  EXPECT_EQ(page.eval("[...document.querySelectorAll('.error-note')].some(n => n.parentElement.dataset.pointer === "
                      "'/rows/1/wave.preset')"),
            true);
  shot(page, "submit-errors.png", 900);
  EXPECT_EQ(json::parse(server.http("GET", "/api/studies")->body).size(), 0u);
}

TEST(Browser, StudyPageTableMatchesTheCsvExportRowForRowAndSortsAndMarksFailingRows) {
  REQUIRE_CHROMIUM();
  Server server;
  const int64_t id = server.submit(fake_study(6));
  server.work();
  const std::string csv = server.http("GET", "/api/studies/" + std::to_string(id) + "/table?format=csv")->body;
  std::vector<std::vector<std::string>> expected;
  std::istringstream lines(csv);
  for (std::string l; std::getline(lines, l);)
    if (!l.empty()) expected.push_back(csv_fields(l));
  ASSERT_EQ(expected.size(), 7u);  // header and 6 rows

  Browser browser(*chromium);
  Page page = browser.open(server.url("#/study/" + std::to_string(id)));
  ASSERT_TRUE(page.wait_for("document.querySelectorAll('#dif-table tbody tr').length === 6", 20));
  const json header = page.eval("[...document.querySelectorAll('#dif-table thead th')].map(th => th.dataset.key)");
  const json cells = page.eval(
      "[...document.querySelectorAll('#dif-table tbody tr')].map(tr => [...tr.cells].map(td => td.dataset.value))");
  // The same columns; the page puts the run, the DIF and the figure's strain rate first.
  std::vector<std::string> shown_keys = header.get<std::vector<std::string>>(), csv_keys = expected[0];
  ASSERT_GE(shown_keys.size(), 3u);
  EXPECT_EQ(std::vector<std::string>(shown_keys.begin(), shown_keys.begin() + 3),
            (std::vector<std::string>{"run", "DIF", "strain_rate_2_per_s"}));
  std::sort(shown_keys.begin(), shown_keys.end());
  std::sort(csv_keys.begin(), csv_keys.end());
  EXPECT_EQ(shown_keys, csv_keys);
  for (size_t r = 0; r < 6; ++r) {
    ASSERT_EQ(cells[r].size(), expected[r + 1].size()) << "row " << r;
    for (size_t c = 0; c < cells[r].size(); ++c) {
      const size_t k = static_cast<size_t>(
          std::find(expected[0].begin(), expected[0].end(), header[c].get<std::string>()) - expected[0].begin());
      ASSERT_LT(k, expected[0].size());
      const std::string shown = cells[r][c], exported = expected[r + 1][k];
      char* end = nullptr;
      const double x = std::strtod(exported.c_str(), &end);
      if (!exported.empty() && *end == '\0')  // numbers: the CSV has 6 significant digits
        EXPECT_NEAR(std::stod(shown), x, 1e-5 * std::fabs(x)) << "row " << r << " " << expected[0][k];
      else EXPECT_EQ(shown, exported) << "row " << r << " " << expected[0][k];
    }
  }
  // Failing equilibrium (the fake's wave3 rows) is marked.
  EXPECT_EQ(page.eval("[...document.querySelectorAll('#dif-table tbody tr')].filter(tr => "
                      "tr.classList.contains('eq-fail')).length"),
            2);
  EXPECT_EQ(page.eval("[...document.querySelectorAll('#dif-table tbody tr.eq-fail td[data-key=\"wave\"]')].every(td => "
                      "td.dataset.value === 'wave3')"),
            true);
  // Sorting: DIF descending on the second click.
  page.eval("document.querySelector('#dif-table th[data-key=\"DIF\"] button').click()");
  page.eval("document.querySelector('#dif-table th[data-key=\"DIF\"] button').click()");
  const json difs = page.eval(
      "[...document.querySelectorAll('#dif-table tbody td[data-key=\"DIF\"]')].map(td => Number(td.dataset.value))");
  ASSERT_EQ(difs.size(), 6u);
  for (size_t i = 1; i < difs.size(); ++i) EXPECT_GE(difs[i - 1].get<double>(), difs[i].get<double>());
  EXPECT_EQ(page.eval("document.querySelector('#dif-table th[data-key=\"DIF\"]').getAttribute('aria-sort')"),
            "descending");
  // The figure and the export links.
  ASSERT_TRUE(page.wait_for(
      "document.getElementById('dif-figure') && document.getElementById('dif-figure').naturalWidth > 0", 20));
  EXPECT_EQ(page.eval("[...document.querySelectorAll('[data-download]')].map(a => a.dataset.download).filter(u => "
                      "u.includes('format=')).length"),
            7);
  EXPECT_EQ(page.eval("document.querySelector('h1').textContent"), kHostile);
  shot(page, "study.png", 1100);
}

TEST(Browser, RunPageShowsStateResultWithUnitsFiguresAndTheH5Download) {
  REQUIRE_CHROMIUM();
  Server server;
  server.submit(fake_study(1, /*h5=*/true));
  server.work();
  Browser browser(*chromium);
  Page page = browser.open(server.url("#/run/2"));
  ASSERT_TRUE(page.wait_for("document.querySelectorAll('#run-figures img').length === 4", 20));
  ASSERT_TRUE(page.wait_for(
      "[...document.querySelectorAll('#run-figures img')].every(i => i.complete && i.naturalWidth > 0)", 20));
  EXPECT_EQ(page.eval("document.querySelector('#run-info tr[data-field=\"state\"] td').textContent"), "done");
  EXPECT_EQ(page.eval("document.querySelector('#run-info tr[data-field=\"attempts\"] td').textContent"), "1 of 3");
  const auto unit = [&](const std::string& field) {
    return page.eval("document.querySelector('#run-result tr[data-field=\"" + field +
                     "\"] td:last-child').textContent");
  };
  EXPECT_EQ(unit("dynamic_strength_MPa"), "MPa");
  EXPECT_EQ(unit("strain_rate_1_per_s"), "1/s");
  EXPECT_EQ(unit("wall_s"), "s");
  EXPECT_EQ(
      page.eval(
          "Number(document.querySelector('#run-result tr[data-field=\"dynamic_strength_MPa\"] td.num').dataset.value)"),
      25);
  EXPECT_EQ(page.eval("document.querySelector('[data-download=\"/api/runs/2/h5\"]') !== null"), true);
  EXPECT_EQ(page.eval("JSON.parse(document.getElementById('run-scene').textContent).type"), "fake");
  shot(page, "run.png", 1400);
}

TEST(Browser, WithATokenThePageAsksForItAndSendsItAsBearerNeverInTheUrl) {
  REQUIRE_CHROMIUM();
  const std::string token = "tok-5e3f9a";
  Server server(token);
  server.submit(fake_study(1));
  Browser browser(*chromium);
  Page page = browser.open(server.url("#/"));
  ASSERT_TRUE(
      page.wait_for("document.getElementById('token-form') && !document.getElementById('token-form').hidden", 20));
  page.eval("document.getElementById('token').value = 'wrong'; document.getElementById('token-entry').requestSubmit()");
  ASSERT_TRUE(page.wait_for("document.getElementById('token-error').textContent === 'The token was refused.'", 20));
  page.eval("document.getElementById('token').value = " + js(token) +
            "; document.getElementById('token-entry').requestSubmit()");
  ASSERT_TRUE(page.wait_for("document.querySelector('#studies tr[data-study-id=\"1\"]') !== null", 20));
  EXPECT_EQ(page.eval("document.getElementById('token-form').hidden"), true);
  EXPECT_EQ(page.eval("location.href.includes(" + js(token) + ")"), false);
  EXPECT_EQ(page.eval("performance.getEntriesByType('resource').some(e => e.name.includes(" + js(token) + "))"), false);
  EXPECT_EQ(slurp(server.dir.path / "serve.out").find(token), std::string::npos);
  EXPECT_EQ(slurp(server.dir.path / "serve.err").find(token), std::string::npos);
}

// At 1400 px the columns the figure plots (the DIF and its strain rate) are in view without scrolling,
// and follow the figure's rate when it changes.
TEST(Browser, AtFourteenHundredPixelsTheDifAndTheFiguresStrainRateAreInView) {
  REQUIRE_CHROMIUM();
  Server server;
  const int64_t id = server.submit(fake_study(3));
  server.work();
  Browser browser(*chromium);
  Page page = browser.open("about:blank");
  page.call("Emulation.setDeviceMetricsOverride",
            {{"width", 1400}, {"height", 900}, {"deviceScaleFactor", 1}, {"mobile", false}});
  page.navigate(server.url("#/study/" + std::to_string(id)));
  ASSERT_TRUE(page.wait_for("document.querySelectorAll('#dif-table tbody tr').length === 3", 20));
  EXPECT_EQ(page.eval("window.innerWidth"), 1400);
  // Whole inside the window and inside the scrolling box that holds the table.
  const auto in_view = [&](const std::string& key) {
    return "(() => { const th = document.querySelector('#dif-table th[data-key=\"" + key +
           "\"]');"
           " const box = document.getElementById('dif-table-box').getBoundingClientRect();"
           " const r = th.getBoundingClientRect();"
           " return r.left >= Math.max(0, box.left) - 0.5 && r.right <= Math.min(window.innerWidth, box.right) + 0.5; "
           "})()";
  };
  EXPECT_EQ(page.eval(in_view("DIF")), true)
      << page.eval("document.querySelector('#dif-table th[data-key=\"DIF\"]').getBoundingClientRect().right");
  EXPECT_EQ(page.eval(in_view("strain_rate_2_per_s")), true);
  page.eval("const s = document.getElementById('rate'); s.value = '3'; s.dispatchEvent(new Event('change'))");
  ASSERT_TRUE(page.wait_for(
      "document.querySelector('#dif-table thead th:nth-child(3)').dataset.key === 'strain_rate_3_per_s'", 20));
  EXPECT_EQ(page.eval(in_view("strain_rate_3_per_s")), true);
  EXPECT_EQ(page.eval(in_view("DIF")), true);
}

// No studies: the note says so, and no table header stands over nothing; the first study shows the table.
TEST(Browser, NoStudiesShowsTheNoteAndNoEmptyTableHeader) {
  REQUIRE_CHROMIUM();
  Server server;
  Browser browser(*chromium);
  Page page = browser.open(server.url("#/"));
  ASSERT_TRUE(page.wait_for("Number(document.body.dataset.refreshes) >= 1", 20));
  const std::string note =
      "[...document.querySelectorAll('main p')].find(p => p.textContent.startsWith('No studies yet'))";
  EXPECT_EQ(page.eval(note + ".offsetParent !== null"), true);
  EXPECT_EQ(page.eval("document.getElementById('studies').offsetParent === null"), true) << "a header over no rows";
  EXPECT_EQ(page.eval("document.getElementById('studies').getBoundingClientRect().height"), 0);
  server.submit(fake_study(1));
  ASSERT_TRUE(page.wait_for("document.querySelector('#studies tr[data-study-id=\"1\"]') !== null", 20));
  EXPECT_EQ(page.eval("document.getElementById('studies').offsetParent !== null"), true);
  EXPECT_EQ(page.eval(note + ".offsetParent === null"), true);
}

// A run of 4000 breaks (60000 with SHPB_TIMINGS): its crack map comes as PNG (an SVG of that many markers took Chromium tens of
// seconds to lay out), the line figures as SVG; the page shows them all. With SHPB_TIMINGS set, prints
// how long the page took until every figure was drawn.
TEST(Browser, ARunWithManyBreaksGetsItsCrackMapAsPngAndShowsEveryFigure) {
  REQUIRE_CHROMIUM();
  Server server;
  json study = fake_study(1, /*h5=*/true);
  study["base"]["fake"]["h5"] = std::getenv("SHPB_TIMINGS") ? 60000 : 4000;  // breaks in the synthetic run.h5
  server.submit(study);
  server.work();
  const auto list = server.http("GET", "/api/runs/2/figures");
  ASSERT_EQ(list->status, 200);
  std::map<std::string, std::string> formats;
  const json listed = json::parse(list->body);
  for (const auto& f : listed["figures"]) formats[f["name"].get<std::string>()] = f["format"].get<std::string>();
  EXPECT_EQ(formats["cracks_face"], "png");
  EXPECT_EQ(formats["stress"], "svg");
  const auto png = server.http("GET", "/api/runs/2/figures/cracks_face?format=png");
  ASSERT_EQ(png->status, 200);
  EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(png->body.substr(1, 3), "PNG");

  Browser browser(*chromium);
  const auto t0 = std::chrono::steady_clock::now();
  Page page = browser.open(server.url("#/run/2"));
  ASSERT_TRUE(page.wait_for("document.querySelectorAll('#run-figures img').length === 4", 60));
  ASSERT_TRUE(page.wait_for(
      "[...document.querySelectorAll('#run-figures img')].every(i => i.complete && i.naturalWidth > 0)", 60));
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (std::getenv("SHPB_TIMINGS")) std::cerr << "run page with 60000 breaks: every figure drawn after " << s << " s\n";
  if (std::getenv("SHPB_TIMINGS")) {  // the crack map as SVG, as the page showed it before: drawn and shown alone
    const auto t1 = std::chrono::steady_clock::now();
    page.eval(
        "fetch('/api/runs/2/figures/cracks_face').then(r => r.blob()).then(b => { const i = new Image(); "
        "i.id = 'svg-map'; i.src = URL.createObjectURL(b); document.body.append(i); })");
    ASSERT_TRUE(
        page.wait_for("document.getElementById('svg-map') && document.getElementById('svg-map').complete && "
                      "document.getElementById('svg-map').naturalWidth > 0",
                      300));
    std::cerr << "the crack map of 60000 breaks as SVG: fetched and shown after "
              << std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count() << " s\n";
    const auto t2 = std::chrono::steady_clock::now();
    page.eval(
        "fetch('/api/runs/2/figures/cracks_face?format=png').then(r => r.blob()).then(b => { const i = new Image(); "
        "i.id = 'png-map'; i.src = URL.createObjectURL(b); document.body.append(i); })");
    ASSERT_TRUE(
        page.wait_for("document.getElementById('png-map') && document.getElementById('png-map').complete && "
                      "document.getElementById('png-map').naturalWidth > 0",
                      300));
    std::cerr << "the crack map of 60000 breaks as PNG: fetched and shown after "
              << std::chrono::duration<double>(std::chrono::steady_clock::now() - t2).count() << " s\n";
  }
  EXPECT_EQ(page.eval("document.querySelector('#run-figures [data-figure=\"cracks_face\"]').dataset.format"), "png");
  EXPECT_EQ(page.eval("document.querySelector('#run-figures [data-figure=\"stress\"]').dataset.format"), "svg");
}
