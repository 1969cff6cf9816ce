// The HTTP server against hostile or careless clients: the request screen (Host, Origin, Content-Type,
// the path's encoding), 405 with Allow, 500s without the exception's text, the token compare, and
// against a real `shpb_fake serve`: idle and trickling connections and a large submission in flight
// do not hold up /api/health, a study over 8 KB goes in with the docs' curl headers, run.h5 is
// downloaded whole in several chunks.
#include <gtest/gtest.h>

#include <httplib.h>

#include <future>
#include <iostream>
#include <random>

#include "api/handlers.hpp"
#include "runner/sqlite_db.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"
#include "tests/synthetic_run_h5.hpp"

using nlohmann::json;
using namespace shpb::api;
using shpb::testing::TempDir;
using shpb::testing::wait_until;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

const std::string kStudy =
    R"({"name": "t", "base": {"type": "fake"}, "axes": [{"path": "specimen.seed", "values": [1, 2]}]})";

json first_error(const HttpResponse& r) { return json::parse(r.body)["errors"][0]; }

struct Api {
  TempDir dir;
  shpb::runner::Store store{dir.path, shpb::testing::fake_result_schema()};
  ServiceContext ctx{store, shpb::testing::fake_scene_ops(), "", 1 << 20};
  HttpRequest request(const std::string& method, const std::string& path, const std::string& body = "") {
    HttpRequest r;
    r.method = method;
    r.path = path;
    r.body = body;
    r.host = "127.0.0.1:8080";
    if (!body.empty()) r.content_type = "application/json";
    return r;
  }
  std::optional<HttpResponse> screen(const HttpRequest& r) { return screen_request(ctx, r, !r.body.empty()); }
  HttpResponse call(const std::string& method, const std::string& path, const std::string& body = "") {
    return dispatch(ctx, request(method, path, body));
  }
};

// ---- the request screen, without sockets ----

TEST(HttpScreen, HostMustBeOneTheServerAnswersFor) {
  Api api;
  auto r = api.request("GET", "/api/studies");
  for (const char* ok : {"127.0.0.1:8080", "localhost:8080", "LOCALHOST", "[::1]:8080", "127.0.0.1"}) {
    r.host = ok;
    EXPECT_FALSE(api.screen(r)) << ok;
  }
  r.host = "evil.example:8080";  // a DNS name rebound to 127.0.0.1
  const auto refused = api.screen(r);
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 421);
  EXPECT_EQ(first_error(*refused)["path"], "Host");
  EXPECT_NE(first_error(*refused)["message"].get<std::string>().find("'evil.example'"), std::string::npos);
  EXPECT_NE(first_error(*refused)["message"].get<std::string>().find("--allow-host"), std::string::npos);
  r.host = "10.1.2.3:8080";
  EXPECT_EQ(api.screen(r)->status, 421);  // an address the server is not bound to
  api.ctx.any_ip_host = true;             // bound to 0.0.0.0: any address literal names this server
  EXPECT_FALSE(api.screen(r));
  api.ctx.allowed_hosts = {"login1"};
  r.host = "LOGIN1:8080";
  EXPECT_FALSE(api.screen(r));
  r.host = "";
  EXPECT_EQ(api.screen(r)->status, 400);
  r.host = "[::1";
  EXPECT_EQ(api.screen(r)->status, 400);
}

TEST(HttpScreen, OriginMustBeAbsentOrTheRequestsOwn) {
  Api api;
  auto r = api.request("POST", "/api/studies/1/cancel");
  EXPECT_FALSE(api.screen(r));  // curl, the workers: no Origin
  r.origin = "http://127.0.0.1:8080";
  EXPECT_FALSE(api.screen(r));  // the page itself
  for (const char* foreign : {"http://evil.example", "http://127.0.0.1:9999", "null", "https://localhost:8080",
                              "http://127.0.0.1:8080/x", "file://"}) {
    r.origin = foreign;
    const auto refused = api.screen(r);
    ASSERT_TRUE(refused) << foreign;
    EXPECT_EQ(refused->status, 403) << foreign;
    EXPECT_EQ(first_error(*refused)["path"], "Origin");
    EXPECT_NE(first_error(*refused)["message"].get<std::string>().find(std::string("'") + foreign + "'"),
              std::string::npos);
  }
  api.ctx.allowed_hosts = {"proxy.example.org"};  // a TLS proxy that sends its own Host upstream
  r.origin = "https://proxy.example.org";
  EXPECT_FALSE(api.screen(r));
}

TEST(HttpScreen, PostBodiesMustBeDeclaredJson) {
  Api api;
  auto r = api.request("POST", "/api/studies", kStudy);
  EXPECT_FALSE(api.screen(r));
  r.content_type = "Application/JSON; charset=utf-8";
  EXPECT_FALSE(api.screen(r));
  for (const char* wrong : {"text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x", "",
                            "application/jsonx"}) {
    r.content_type = wrong;
    const auto refused = api.screen(r);
    ASSERT_TRUE(refused) << wrong;
    EXPECT_EQ(refused->status, 415) << wrong;
    EXPECT_EQ(first_error(*refused)["path"], "Content-Type");
    const std::string m = first_error(*refused)["message"];
    EXPECT_NE(m.find("Content-Type: application/json"), std::string::npos) << m;
    EXPECT_NE(m.find("--data-binary"), std::string::npos) << m;
  }
  auto cancel = api.request("POST", "/api/studies/1/cancel");  // the page's cancel: no body, no type
  EXPECT_FALSE(api.screen(cancel));
  cancel.content_type = "text/plain";  // an empty text/plain POST is still a form's
  EXPECT_EQ(api.screen(cancel)->status, 415);
  auto upload = api.request("PUT", "/api/queue/runs/1/h5");
  upload.content_type = "application/x-hdf5";
  EXPECT_FALSE(screen_request(api.ctx, upload, true));
}

TEST(HttpScreen, APathThatIsNotUtf8Gets400) {
  Api api;
  for (const std::string& bad :
       {std::string("/api/runs/\xff"), std::string("/api/\xc0\xaf"), std::string("/\xe2\x82")}) {
    const auto refused = api.screen(api.request("GET", bad));
    ASSERT_TRUE(refused);
    EXPECT_EQ(refused->status, 400);
    EXPECT_EQ(first_error(*refused)["path"], "path");
  }
  EXPECT_FALSE(api.screen(api.request("GET", "/api/studies/\xc3\xa9")));  // e-acute: valid, then 404 by dispatch
  EXPECT_EQ(api.call("GET", "/api/studies/\xc3\xa9").status, 404);
  const HttpResponse r = api.call("GET", "/api/x\xff");  // dispatch alone escapes, never throws
  EXPECT_EQ(r.status, 404);
  EXPECT_NO_THROW(json::parse(r.body));
}

// ---- dispatch ----

TEST(HttpDispatch, WrongMethodsOnKnownPathsGet405WithAllow) {
  Api api;
  const std::map<std::pair<std::string, std::string>, std::string> cases = {
      {{"PATCH", "/api/studies"}, "GET, HEAD, POST"}, {{"OPTIONS", "/api/health"}, "GET, HEAD"},
      {{"DELETE", "/api/studies/1"}, "GET, HEAD"},    {{"PATCH", "/api/studies/1/cancel"}, "POST"},
      {{"OPTIONS", "/api/runs/3/h5"}, "GET, HEAD"},   {{"PATCH", "/api/queue/claim"}, "POST"},
      {{"POST", "/api/queue/runs/3/h5"}, "PUT"},      {{"POST", "/"}, "GET, HEAD"},
      {{"PUT", "/web/app.js"}, "GET, HEAD"},          {{"OPTIONS", "/api/runs/3/figures/stress"}, "GET, HEAD"}};
  for (const auto& [request, allow] : cases) {
    const HttpResponse r = api.call(request.first, request.second);
    EXPECT_EQ(r.status, 405) << request.first << " " << request.second;
    ASSERT_TRUE(r.headers.count("Allow")) << request.second;
    EXPECT_EQ(r.headers.at("Allow"), allow) << request.second;
  }
  EXPECT_EQ(api.call("PATCH", "/api/nothing").status, 404);
  EXPECT_EQ(api.call("OPTIONS", "/api/studies/1/nothing").status, 404);
  EXPECT_EQ(api.call("HEAD", "/api/health").status, 200);  // HEAD is GET without the body (the transport drops it)
}

TEST(HttpDispatch, InternalErrorsNameAnIdAndLogTheTextInstead) {
  Api api;
  ASSERT_EQ(api.call("POST", "/api/studies", kStudy).status, 201);
  {
    shpb::runner::Db db(api.dir.path / "shpb.sqlite");
    db.exec("ALTER TABLE study RENAME TO study_gone");
  }
  std::stringstream log;
  std::streambuf* saved = std::cerr.rdbuf(log.rdbuf());
  const HttpResponse r = api.call("GET", "/api/studies");
  std::cerr.rdbuf(saved);
  ASSERT_EQ(r.status, 500) << r.body;
  const std::string message = first_error(r)["message"];
  EXPECT_EQ(message.rfind("internal error (id ", 0), 0u) << message;
  EXPECT_EQ(r.body.find("study"), std::string::npos) << r.body;  // no SQL, no table names
  EXPECT_EQ(r.body.find("SELECT"), std::string::npos) << r.body;
  const std::string id = message.substr(19, message.find(' ', 19) - 19);
  EXPECT_NE(log.str().find("internal error " + id + ": "), std::string::npos) << log.str();
  EXPECT_NE(log.str().find("study"), std::string::npos) << log.str();  // the text went to the log
}

TEST(HttpDispatch, HealthNamesNoPathOfTheServer) {
  Api api;
  const HttpResponse r = api.call("GET", "/api/health");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(json::parse(r.body)["status"], "ok");
  EXPECT_EQ(r.body.find(api.dir.path.string()), std::string::npos) << r.body;
  EXPECT_EQ(r.body.find(fs::temp_directory_path().string()), std::string::npos) << r.body;
}

TEST(HttpDispatch, TheTokenCompareTakesTheWholeOfBoth) {
  EXPECT_TRUE(constant_time_equal("Bearer s3cret", "Bearer s3cret"));
  EXPECT_TRUE(constant_time_equal("", ""));
  for (const char* wrong :
       {"", "Bearer", "Bearer s3cre", "Bearer s3cret ", "Bearer s3creT", "bearer s3cret", "Bearer s3cretBearer s3cret"})
    EXPECT_FALSE(constant_time_equal(wrong, "Bearer s3cret")) << wrong;
  EXPECT_FALSE(constant_time_equal(std::string("Bearer s3cret\0", 14), "Bearer s3cret"));  // a NUL is a byte too
  Api api;
  api.ctx.token = "s3cret";
  EXPECT_TRUE(authorized(api.ctx, "Bearer s3cret"));
  EXPECT_FALSE(authorized(api.ctx, "Bearer s3cret\n"));
  EXPECT_FALSE(authorized(api.ctx, "Bearer s"));
}

// A submission's parse and expansion do not hold the store lock: with the validation of the study
// held on purpose, a store read and the health answer go through; the insert comes after.
TEST(HttpDispatch, ASubmissionBeingValidatedHoldsNoLockThatReadsWaitFor) {
  Api api;
  std::mutex store_lock;
  api.ctx.store_lock = &store_lock;
  std::promise<void> entered, release;
  std::shared_future<void> go = release.get_future().share();
  std::atomic<bool> first{true};
  const auto plan = api.ctx.ops.plan;
  api.ctx.ops.plan = [&, plan](json scene, const shpb::runner::InputPolicy& policy) {
    if (first.exchange(false)) {
      entered.set_value();
      go.wait();
    }
    return plan(std::move(scene), policy);
  };
  auto submit = std::async(std::launch::async, [&] { return api.call("POST", "/api/studies", kStudy); });
  ASSERT_EQ(entered.get_future().wait_for(std::chrono::seconds(30)), std::future_status::ready);
  auto read = std::async(std::launch::async, [&] { return api.call("GET", "/api/studies").status; });
  auto health = std::async(std::launch::async, [&] { return api.call("GET", "/api/health").status; });
  ASSERT_EQ(read.wait_for(std::chrono::seconds(30)), std::future_status::ready) << "a read waited for the submission";
  ASSERT_EQ(health.wait_for(std::chrono::seconds(30)), std::future_status::ready);
  EXPECT_EQ(read.get(), 200);
  EXPECT_EQ(health.get(), 200);
  EXPECT_EQ(submit.wait_for(std::chrono::milliseconds(0)), std::future_status::timeout);  // still validating
  release.set_value();
  EXPECT_EQ(submit.get().status, 201);
  EXPECT_EQ(api.store.catalog().list().size(), 1u);
}

// ---- a real server ----

int connect_to(int port) {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<uint16_t>(port));
  if (connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(s);
    return -1;
  }
  return s;
}

struct Raw {
  int status = 0;
  std::string head, body;
};

// One request on its own connection (it should say "Connection: close"), read to the server's close.
Raw raw(int port, const std::string& request) {
  Raw r;
  const int s = connect_to(port);
  if (s < 0) return r;
  timeval tv{20, 0};
  setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  for (std::size_t off = 0; off < request.size();) {
    const ssize_t n = send(s, request.data() + off, request.size() - off, MSG_NOSIGNAL);
    if (n <= 0) break;  // the server may answer (and close) before the whole body is sent
    off += static_cast<std::size_t>(n);
  }
  std::string all;
  char buf[65536];
  for (ssize_t n; (n = recv(s, buf, sizeof buf, 0)) > 0;) all.append(buf, static_cast<std::size_t>(n));
  close(s);
  const auto end = all.find("\r\n\r\n");
  if (all.rfind("HTTP/1.1 ", 0) != 0 || end == std::string::npos) return r;
  r.status = std::stoi(all.substr(9, 3));
  r.head = all.substr(0, end);
  r.body = all.substr(end + 4);
  return r;
}

std::string post_request(int port, const std::string& path, const std::string& body, const std::string& headers) {
  return "POST " + path + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) + "\r\n" + headers +
         "Content-Length: " + std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" + body;
}

struct Serve {
  TempDir dir;
  int port = shpb::testing::free_port();
  pid_t pid = -1;
  std::string token;  // the bearer the test's client sends ("" = none)
  explicit Serve(std::vector<std::string> extra = {}, std::string bearer = "") : token(std::move(bearer)) {
    std::vector<std::string> args = {"serve", "--port", std::to_string(port),        "--workers",
                                     "0",     "--data", (dir.path / "data").string()};
    args.insert(args.end(), extra.begin(), extra.end());
    pid = shpb::testing::spawn_fake(args, dir.path / "serve.out", dir.path / "serve.err");
    up = wait_until([&] { return health_ms() >= 0; }, 30);
  }
  ~Serve() {
    if (pid > 0) shpb::testing::kill_and_reap(pid);
  }
  bool up = false;
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", port);
    c.set_connection_timeout(std::chrono::seconds(5));
    c.set_read_timeout(std::chrono::seconds(30));
    if (!token.empty()) c.set_bearer_token_auth(token);
    return c;
  }
  // The time /api/health took to answer 200, in ms; -1 when it did not.
  double health_ms() const {
    auto c = client();
    const auto t0 = Clock::now();
    const auto r = c.Get("/api/health");
    if (!r || r->status != 200) return -1;
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  }
  std::string err() const { return shpb::testing::slurp(dir.path / "serve.err"); }
};

// Generous against a shared CI machine; a starved server took 5 s and more (its read timeout).
constexpr double kHealthBound_ms = 2000;

TEST(HttpServer, IdleAndTricklingConnectionsDoNotStarveHealth) {
  Serve srv;
  ASSERT_TRUE(srv.up) << srv.err();
  std::vector<int> idle, slow;
  for (int i = 0; i < 8; ++i) idle.push_back(connect_to(srv.port));
  for (int i = 0; i < 8; ++i) slow.push_back(connect_to(srv.port));
  for (int s : idle) ASSERT_GE(s, 0);
  for (int s : slow) ASSERT_GE(s, 0);
  // A byte a second each: a request line that never ends, each byte within the read timeout.
  std::atomic<bool> stop{false};
  std::thread trickle([&] {
    const std::string line = "GET /api/studies?padding=" + std::string(200, 'x');
    for (std::size_t i = 0; !stop; ++i) {
      for (int s : slow) send(s, &line[i % line.size()], 1, MSG_NOSIGNAL);
      for (int k = 0; k < 10 && !stop; ++k) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  // Over more than a read timeout (5 s), health answers within the bound every time.
  std::vector<double> ms;
  const auto until = Clock::now() + std::chrono::seconds(7);
  while (Clock::now() < until) {
    ms.push_back(srv.health_ms());
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
  }
  stop = true;
  trickle.join();
  ASSERT_GE(ms.size(), 5u);
  for (double m : ms) {
    EXPECT_GE(m, 0) << "no answer";
    EXPECT_LT(m, kHealthBound_ms);
  }
  // The idle connections were dropped by the server (keep-alive timeout 2 s, read timeout 5 s).
  for (int s : idle) {
    timeval tv{20, 0};
    setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    char c;
    EXPECT_EQ(recv(s, &c, 1, 0), 0) << "an idle connection was kept open";
    close(s);
  }
  for (int s : slow) close(s);
}

TEST(HttpServer, ALargeSubmissionInFlightDoesNotHoldUpHealth) {
  Serve srv;
  ASSERT_TRUE(srv.up) << srv.err();
  // 100 x 100 runs (the cap is 10,000): seconds of parsing, validation and expansion on this fake.
  json seeds = json::array(), betas = json::array();
  for (int i = 1; i <= 100; ++i) seeds.push_back(i), betas.push_back(10 * i);
  const json study = {
      {"name", "large"},
      {"base", {{"type", "fake"}}},
      {"axes", {{{"path", "specimen.seed"}, {"values", seeds}}, {{"path", "contact.beta_n"}, {"values", betas}}}}};
  std::atomic<bool> done{false};
  Clock::time_point t_end;
  int submit_status = 0;
  json submitted;
  const auto t_start = Clock::now();
  std::thread submit([&] {
    auto c = srv.client();
    c.set_read_timeout(std::chrono::seconds(120));
    const auto r = c.Post("/api/studies", study.dump(), "application/json");
    submit_status = r ? r->status : -1;
    if (r && r->status == 201) submitted = json::parse(r->body);
    t_end = Clock::now();
    done = true;
  });
  std::vector<std::pair<Clock::time_point, double>> answers;
  while (!done) {
    const double m = srv.health_ms();
    answers.emplace_back(Clock::now(), m);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  submit.join();
  ASSERT_EQ(submit_status, 201) << srv.err();
  int during = 0;
  for (const auto& [t, m] : answers) {
    EXPECT_GE(m, 0) << "no answer";
    EXPECT_LT(m, kHealthBound_ms);
    if (t > t_start && t < t_end) ++during;
  }
  EXPECT_GE(during, 1) << "no health answer came while the submission was in flight";
  EXPECT_GE(submitted["runs"].get<int>(), 10000);  // the dynamic runs and their static references
}

TEST(HttpServer, ForeignPagesCannotCreateOrCancelStudies) {
  Serve srv;
  ASSERT_TRUE(srv.up) << srv.err();
  // What any web page can send without a preflight: a text/plain POST, with its Origin.
  const Raw create = raw(srv.port, post_request(srv.port, "/api/studies", kStudy,
                                                "Origin: http://evil.example\r\nContent-Type: text/plain\r\n"));
  EXPECT_EQ(create.status, 403) << create.body;
  EXPECT_NE(create.body.find("http://evil.example"), std::string::npos) << create.body;
  const Raw no_origin = raw(srv.port, post_request(srv.port, "/api/studies", kStudy, "Content-Type: text/plain\r\n"));
  EXPECT_EQ(no_origin.status, 415) << no_origin.body;
  auto c = srv.client();
  EXPECT_EQ(json::parse(c.Get("/api/studies")->body).size(), 0u);  // nothing stored

  ASSERT_EQ(c.Post("/api/studies", kStudy, "application/json")->status, 201);
  const Raw cancel = raw(srv.port, post_request(srv.port, "/api/studies/1/cancel", "",
                                                "Origin: http://evil.example\r\nContent-Type: text/plain\r\n"));
  EXPECT_EQ(cancel.status, 403) << cancel.body;
  const Raw cancel_no_type = raw(srv.port, post_request(srv.port, "/api/studies/1/cancel", "", "Origin: null\r\n"));
  EXPECT_EQ(cancel_no_type.status, 403) << cancel_no_type.body;
  EXPECT_EQ(json::parse(c.Get("/api/studies/1")->body)["counts"].value("cancelled", 0), 0);
  // The page's own cancel (same origin, no body) still works.
  const Raw own = raw(srv.port, post_request(srv.port, "/api/studies/1/cancel", "",
                                             "Origin: http://127.0.0.1:" + std::to_string(srv.port) + "\r\n"));
  EXPECT_EQ(own.status, 200) << own.body;
  EXPECT_EQ(json::parse(c.Get("/api/studies/1")->body)["counts"]["cancelled"], 4);
}

TEST(HttpServer, AForeignHostIsRefusedUnlessAllowed) {
  Serve srv({"--allow-host", "shpb.example.org"});
  ASSERT_TRUE(srv.up) << srv.err();
  const auto get = [&](const std::string& host) {
    return raw(srv.port, "GET /api/studies HTTP/1.1\r\nHost: " + host + "\r\nConnection: close\r\n\r\n");
  };
  const Raw rebound = get("evil.example:" + std::to_string(srv.port));
  EXPECT_EQ(rebound.status, 421) << rebound.body;
  EXPECT_NE(rebound.body.find("evil.example"), std::string::npos);
  EXPECT_EQ(get("evil.example").status, 421);
  EXPECT_EQ(raw(srv.port, "GET / HTTP/1.1\r\nHost: evil.example\r\nConnection: close\r\n\r\n").status,
            421);  // the page too
  EXPECT_EQ(get("localhost:" + std::to_string(srv.port)).status, 200);
  EXPECT_EQ(get("shpb.example.org").status, 200);
  EXPECT_EQ(get("127.0.0.1:" + std::to_string(srv.port)).status, 200);
}

// Bound beyond loopback, the machine's own name and any address literal name the server; others do not.
TEST(HttpServer, BoundToEveryAddressItAnswersForThisHostsNamesOnly) {
  TempDir tmp;
  shpb::testing::write_text(tmp.path / "token", "tok\n");
  Serve srv({"--bind", "0.0.0.0", "--token-file", (tmp.path / "token").string()}, "tok");
  ASSERT_TRUE(srv.up) << srv.err();
  char name[256] = {};
  ASSERT_EQ(gethostname(name, sizeof name - 1), 0);
  const auto get = [&](const std::string& host) {
    return raw(srv.port, "GET /api/health HTTP/1.1\r\nHost: " + host +
                             "\r\nAuthorization: Bearer tok\r\nConnection: close\r\n\r\n")
        .status;
  };
  EXPECT_EQ(get(std::string(name) + ":" + std::to_string(srv.port)), 200);
  EXPECT_EQ(get("10.1.2.3:" + std::to_string(srv.port)), 200);
  EXPECT_EQ(get("[fe80::1]"), 200);
  EXPECT_EQ(get("evil.example"), 421);
}

TEST(HttpServer, AMalformedAllowHostIsAUsageError) {
  TempDir tmp;
  for (const char* bad : {"a:80", "http://x", ""}) {
    const pid_t pid = shpb::testing::spawn_fake({"serve", "--allow-host", bad, "--data", (tmp.path / "d").string()},
                                                tmp.path / "out", tmp.path / "err");
    EXPECT_EQ(shpb::testing::wait_exit(pid, 30), 2) << bad;
  }
  EXPECT_NE(shpb::testing::slurp(tmp.path / "err").find("shpb serve: --allow-host expects a host name"),
            std::string::npos)
      << shpb::testing::slurp(tmp.path / "err");
}

// The docs' curl line: a study over 8 KB (where a form content type met a fixed 8 KB limit) and one
// near the 1 MiB body limit go in; a form content type gets a 415 that says what to send.
TEST(HttpServer, StudiesOverEightKilobytesGoInAsJsonAndAFormGets415) {
  Serve srv;
  ASSERT_TRUE(srv.up) << srv.err();
  json seeds = json::array();
  for (int i = 1; i <= 2500; ++i) seeds.push_back(i);
  const std::string big =
      json{{"name", "big"}, {"base", {{"type", "fake"}}}, {"axes", {{{"path", "specimen.seed"}, {"values", seeds}}}}}
          .dump();
  ASSERT_GT(big.size(), 8192u);
  const Raw form =
      raw(srv.port, post_request(srv.port, "/api/studies", big, "Content-Type: application/x-www-form-urlencoded\r\n"));
  EXPECT_EQ(form.status, 415) << form.body;
  EXPECT_NE(form.body.find("-H 'Content-Type: application/json' --data-binary @study.json"), std::string::npos)
      << form.body;
  const Raw json_body =
      raw(srv.port, post_request(srv.port, "/api/studies", big, "Content-Type: application/json\r\n"));
  EXPECT_EQ(json_body.status, 201) << json_body.body;
  const std::string near_limit = std::string(1000000, ' ') + big;  // 1,011,xxx bytes < 1 MiB
  ASSERT_LT(near_limit.size(), 1048576u);
  // The same study padded: an identical submission is answered with the stored one unless asked anew.
  const Raw large = raw(
      srv.port, post_request(srv.port, "/api/studies?resubmit=1", near_limit, "Content-Type: application/json\r\n"));
  EXPECT_EQ(large.status, 201) << large.body;
  const Raw over = raw(srv.port, post_request(srv.port, "/api/studies", std::string(1048577, ' '),
                                              "Content-Type: application/json\r\n"));
  EXPECT_EQ(over.status, 413) << over.body;
  auto c = srv.client();
  EXPECT_EQ(json::parse(c.Get("/api/studies")->body).size(), 2u);
}

TEST(HttpServer, OddMethodsAndBadPathsGetPlainAnswers) {
  Serve srv;
  ASSERT_TRUE(srv.up) << srv.err();
  const auto req = [&](const std::string& method, const std::string& path) {
    return raw(srv.port,
               method + " " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 0\r\nConnection: close\r\n\r\n");
  };
  const Raw patch = req("PATCH", "/api/studies");
  EXPECT_EQ(patch.status, 405);
  EXPECT_NE(patch.head.find("\r\nAllow: GET, HEAD, POST"), std::string::npos) << patch.head;
  const Raw options = req("OPTIONS", "/api/health");
  EXPECT_EQ(options.status, 405);
  EXPECT_NE(options.head.find("\r\nAllow: GET, HEAD"), std::string::npos) << options.head;
  EXPECT_EQ(req("PATCH", "/api/nothing").status, 404);
  for (const char* bad : {"/api/runs/%FF", "/%FF", "/api/studies/%C0%AF/table"}) {
    const Raw r = req("GET", bad);
    EXPECT_EQ(r.status, 400) << bad << r.body;
    EXPECT_EQ(r.head.find("EXCEPTION"), std::string::npos) << r.head;
    EXPECT_EQ(r.body.find("json.exception"), std::string::npos) << r.body;
    EXPECT_NO_THROW(json::parse(r.body));
  }
  // Without a Content-Length (curl -X PATCH, curl -X POST without data): the same answers.
  const Raw bare = raw(srv.port, "PATCH /api/studies HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(bare.status, 405) << bare.body;
  EXPECT_NE(bare.head.find("\r\nAllow: GET, HEAD, POST"), std::string::npos) << bare.head;
  const Raw cancel =
      raw(srv.port, "POST /api/studies/9/cancel HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(cancel.status, 404) << cancel.body;  // no study 9, rather than a 400 for the missing length
  const Raw head = req("HEAD", "/api/health");
  EXPECT_EQ(head.status, 200);
  EXPECT_TRUE(head.body.empty());
}

// A study of one run submitted, its run claimed, `bytes` uploaded as its run.h5 and the run completed
// over HTTP, as a worker would: the run's id, "" on failure.
std::string complete_with_h5(httplib::Client& c, const json& study, const std::string& bytes) {
  const auto submitted = c.Post("/api/studies", study.dump(), "application/json");
  if (!submitted || submitted->status != 201) return "";
  const auto claimed = c.Post("/api/queue/claim", R"({"owner": "test", "lease_s": 60})", "application/json");
  if (!claimed || claimed->status != 200) return "";
  const json claim = json::parse(claimed->body)["claim"];
  if (!claim.is_object()) return "";
  const std::string id = std::to_string(claim["run_id"].get<int64_t>());
  const std::string token = claim["token"].is_string() ? claim["token"].get<std::string>() : claim["token"].dump();
  const auto put = c.Put(("/api/queue/runs/" + id + "/h5?token=" + token).c_str(), bytes, "application/x-hdf5");
  if (!put || put->status != 200) return "";
  const json done = {
      {"token", claim["token"]}, {"result", {{"peak_stress_MPa", 9.5}, {"dynamic_strength_MPa", 12.0}}}, {"h5", true}};
  const auto completed = c.Post(("/api/queue/runs/" + id + "/complete").c_str(), done.dump(), "application/json");
  return completed && completed->status == 200 ? id : "";
}

// A stored run.h5 of these bytes (a study of one run, claimed, uploaded and completed over HTTP): its run id.
std::string store_h5(const Serve& srv, const std::string& bytes) {
  auto c = srv.client();
  return complete_with_h5(c, {{"name", "h5"}, {"base", {{"type", "fake"}}}}, bytes);
}

std::string random_bytes(std::size_t n) {
  std::string bytes(n, '\0');
  std::mt19937 rng(7);
  for (char& b : bytes) b = static_cast<char>(rng() & 0xff);
  return bytes;
}

// run.h5 goes out in 64 KiB chunks from the open file: a file of several chunks arrives byte for byte.
TEST(HttpServer, TheRunsHdf5FileIsDownloadedWholeInChunks) {
  Serve srv;
  ASSERT_TRUE(srv.up) << srv.err();
  const std::string bytes = random_bytes(300007);  // 4.6 chunks, not a multiple of anything
  const std::string id = store_h5(srv, bytes);
  ASSERT_FALSE(id.empty()) << srv.err();
  auto c = srv.client();
  const auto h5 = c.Get(("/api/runs/" + id + "/h5").c_str());
  ASSERT_TRUE(h5);
  ASSERT_EQ(h5->status, 200) << h5->body;
  EXPECT_EQ(h5->get_header_value("Content-Type"), "application/x-hdf5");
  EXPECT_EQ(h5->get_header_value("Content-Length"), std::to_string(bytes.size()));
  EXPECT_EQ(h5->body.size(), bytes.size());
  EXPECT_TRUE(h5->body == bytes) << "the download differs from the upload";
}

// A client that asks for a download and reads nothing is dropped after the write timeout: with one
// thread, which it holds, health answers again only once it is dropped, and the client got a part.
TEST(HttpServer, AClientThatReadsNothingIsDroppedAfterTheWriteTimeout) {
  Serve srv({"--http-threads", "1", "--http-timeout", "1"});
  ASSERT_TRUE(srv.up) << srv.err();
  const std::string bytes = random_bytes(std::size_t(48) << 20);  // more than loopback's socket buffers hold
  const std::string id = store_h5(srv, bytes);
  ASSERT_FALSE(id.empty()) << srv.err();
  const int s = connect_to(srv.port);
  ASSERT_GE(s, 0);
  const std::string get = "GET /api/runs/" + id + "/h5 HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
  ASSERT_EQ(send(s, get.data(), get.size(), MSG_NOSIGNAL), static_cast<ssize_t>(get.size()));
  const auto t0 = Clock::now();
  EXPECT_TRUE(wait_until([&] { return srv.health_ms() >= 0; }, 60)) << "the stalled download kept the only thread";
  const double freed_s = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_LT(freed_s, 30);
  std::size_t received = 0;
  timeval tv{20, 0};
  setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  char buf[65536];
  for (ssize_t n; (n = recv(s, buf, sizeof buf, 0)) > 0;) received += static_cast<std::size_t>(n);
  close(s);
  EXPECT_GT(received, 0u);
  EXPECT_LT(received, bytes.size()) << "the whole file went out: the test's client did not stall the server";
}

// A run.h5 uploaded as a worker would, for a run of a new study (of specimen seed `seed`); the run's id,
// "" on failure.
std::string upload_run_h5(httplib::Client& c, int seed, const std::string& bytes) {
  return complete_with_h5(c, {{"name", "upload"}, {"base", {{"type", "fake"}, {"specimen", {{"seed", seed}}}}}}, bytes);
}

// A worker-uploaded hostile run.h5 (a few KB declaring 2^33 doubles) is refused at once by a message
// naming the run, not the server's path; and while a good run's figure is being drawn (gnuplot held on
// purpose) the store lock is free: health and the study list answer.
TEST(HttpServer, AHostileUploadIsRefusedAtOnceAndAFigureBeingDrawnHoldsUpNoOtherRoute) {
  TempDir dir;
  const fs::path bin = dir.path / "bin", started = dir.path / "started", go = dir.path / "go";
  fs::create_directories(bin);
  shpb::testing::write_text(bin / "gnuplot", "#!/bin/sh\ntouch '" + started.string() + "'\nwhile [ ! -e '" +
                                                 go.string() +
                                                 "' ]; do sleep 0.02; done\nexec /usr/bin/gnuplot \"$@\"\n");
  fs::permissions(bin / "gnuplot", fs::perms::owner_all);
  const int port = shpb::testing::free_port();
  const std::string path = std::getenv("PATH") ? std::getenv("PATH") : "";
  setenv("PATH", (bin.string() + ":" + path).c_str(), 1);  // the server's gnuplot is the held one
  const pid_t pid = shpb::testing::spawn_fake(
      {"serve", "--port", std::to_string(port), "--workers", "0", "--data", (dir.path / "data").string()},
      dir.path / "serve.out", dir.path / "serve.err");
  setenv("PATH", path.c_str(), 1);
  struct Cleanup {  // whatever fails: gnuplot let go, the server stopped
    fs::path go;
    pid_t pid;
    ~Cleanup() {
      shpb::testing::write_text(go, "");
      if (pid > 0) shpb::testing::kill_and_reap(pid);
    }
  } cleanup{go, pid};
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(std::chrono::seconds(20));
  ASSERT_TRUE(wait_until(
      [&] {
        const auto r = c.Get("/api/health");
        return r && r->status == 200;
      },
      30));

  shpb::testing::write_hostile_run_h5(dir.path / "hostile.h5", shpb::testing::Hostile::huge_chunked);
  const std::string hostile = upload_run_h5(c, 1, shpb::testing::slurp(dir.path / "hostile.h5"));
  ASSERT_FALSE(hostile.empty()) << shpb::testing::slurp(dir.path / "serve.err");
  const auto t0 = Clock::now();
  const auto refused = c.Get(("/api/runs/" + hostile + "/figures/stress").c_str());
  ASSERT_TRUE(refused);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 5.0);
  EXPECT_EQ(refused->status, 404) << refused->body;
  EXPECT_NE(refused->body.find("run " + hostile + "'s run.h5: dataset /specimen/stress declares 8589934592 rows"),
            std::string::npos)
      << refused->body;
  EXPECT_EQ(refused->body.find(dir.path.string()), std::string::npos) << refused->body;

  shpb::testing::write_synthetic_run_h5(dir.path / "good.h5", {});
  const std::string good = upload_run_h5(c, 2, shpb::testing::slurp(dir.path / "good.h5"));
  ASSERT_FALSE(good.empty());
  auto figure = std::async(std::launch::async, [&] {
    httplib::Client f("127.0.0.1", port);
    f.set_read_timeout(std::chrono::seconds(60));
    const auto r = f.Get(("/api/runs/" + good + "/figures/stress").c_str());
    return r ? r->status : -1;
  });
  struct LetGo {  // gnuplot let go whatever fails (destroyed before `figure`, which waits for it)
    fs::path go;
    ~LetGo() { shpb::testing::write_text(go, ""); }
  } let_go{go};
  ASSERT_TRUE(wait_until([&] { return fs::exists(started); }, 60));
  const auto t1 = Clock::now();
  const auto list = c.Get("/api/studies");
  ASSERT_TRUE(list);
  EXPECT_EQ(list->status, 200);
  const double list_ms = std::chrono::duration<double, std::milli>(Clock::now() - t1).count();
  EXPECT_LT(list_ms, kHealthBound_ms);
  EXPECT_EQ(figure.wait_for(std::chrono::milliseconds(0)), std::future_status::timeout);  // still drawing
  shpb::testing::write_text(go, "");
  EXPECT_EQ(figure.get(), 200);
}

}  // namespace
