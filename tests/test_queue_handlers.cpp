// The HTTP queue's endpoints (api/queue_handlers.hpp) through api::dispatch and the upload halves,
// without sockets: the SQLite queue's semantics over HTTP (token checks, requeue and parking, cancel),
// bodies refused with the field named and nothing changed, partial and oversized uploads storing
// nothing.
#include <gtest/gtest.h>

#include "api/queue_handlers.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"

using nlohmann::json;
using namespace shpb::api;
using shpb::testing::TempDir;
namespace fs = std::filesystem;

namespace {

const std::string kStudy = R"({"name": "q", "base": {"type": "fake"}, "max_attempts": 2})";  // run 1 static, run 2

struct Api {
  TempDir dir;
  shpb::runner::Store store{dir.path, shpb::testing::fake_result_schema()};
  ServiceContext ctx{store, shpb::testing::fake_scene_ops(), "", 4096, 1000};
  Api() { EXPECT_EQ(call("POST", "/api/studies", kStudy).status, 201); }
  HttpResponse call(const std::string& method, const std::string& path, const std::string& body = "",
                    const std::string& auth = "") {
    return dispatch(ctx, HttpRequest{method, path, {}, body, auth});
  }
  HttpResponse post(const std::string& path, const json& body) { return call("POST", path, body.dump()); }
  json claim(double lease = 30) {
    const HttpResponse r = post("/api/queue/claim", {{"owner", "test pid 1"}, {"lease_s", lease}});
    EXPECT_EQ(r.status, 200) << r.body;
    return json::parse(r.body);
  }
  std::string run(const json& c, const std::string& what) {
    return "/api/queue/runs/" + std::to_string(c["run_id"].get<int64_t>()) + "/" + what;
  }
  // A whole upload of `bytes` for claim c through the two halves; the response of the second.
  HttpResponse upload(const json& c, const std::string& bytes, std::optional<uint64_t> length = std::nullopt,
                      bool whole = true) {
    QueueUpload up{std::to_string(c["run_id"].get<int64_t>()),
                   {{"token", c["token"].get<std::string>()}},
                   "",
                   length ? length : std::optional<uint64_t>(bytes.size())};
    fs::path part;
    if (auto refusal = queue_upload_begin(ctx, up, part)) return *refusal;
    shpb::testing::write_text(part, bytes);
    return queue_upload_end(ctx, up, part, bytes.size(), whole);
  }
  json info(int64_t id) { return *store.reports().run_info(id); }
  std::vector<std::string> tmp_files() {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(store.files().tmp_dir())) out.push_back(e.path().filename().string());
    return out;
  }
};

std::string first_path(const HttpResponse& r) { return json::parse(r.body)["errors"][0]["path"]; }

}  // namespace

TEST(HttpQueue, ClaimUploadCompleteStoresTheResultAndTheFile) {
  Api api;
  const json j = api.claim();
  EXPECT_EQ(j["unfinished"], true);
  const json c = j["claim"];
  ASSERT_TRUE(c.is_object());
  EXPECT_EQ(c["run_id"], 1);  // the static reference first
  EXPECT_EQ(c["attempt"], 1);
  ASSERT_TRUE(c["token"].is_string());
  EXPECT_TRUE(shpb::runner::looks_like_lease_token(c["token"])) << c["token"];
  EXPECT_EQ(c["lease_s"], 30.0);
  EXPECT_TRUE(c["static_strength_MPa"].is_null());
  EXPECT_EQ(c["scene"]["type"], "fake_static");
  EXPECT_EQ(c["queued_after"], 1);  // the dynamic run still waits: no tail threads for this one
  EXPECT_EQ(api.post(api.run(c, "heartbeat"), {{"token", c["token"]}, {"lease_s", 30}}).status, 200);
  EXPECT_EQ(api.upload(c, "HDF bytes").status, 200);
  const HttpResponse done =
      api.post(api.run(c, "complete"), {{"token", c["token"]}, {"result", {{"peak_stress_MPa", 9.5}}}, {"h5", true}});
  ASSERT_EQ(done.status, 200) << done.body;
  const json info = api.info(1);
  EXPECT_EQ(info["state"], "done");
  EXPECT_EQ(info["result"]["peak_stress_MPa"], 9.5);
  EXPECT_EQ(shpb::testing::slurp(api.store.files().h5_path(info["hash"])), "HDF bytes");
  EXPECT_TRUE(api.tmp_files().empty());
  // The dynamic run now knows its reference's strength; a second complete of the done run is refused.
  const json c2 = api.claim()["claim"];
  EXPECT_EQ(c2["static_strength_MPa"], 9.5);
  EXPECT_EQ(c2["queued_after"], 0);
  EXPECT_EQ(api.post(api.run(c, "complete"), {{"token", c["token"]}, {"result", json::object()}}).status, 409);
  EXPECT_EQ(api.info(1)["result"]["peak_stress_MPa"], 9.5);
  // Nothing left to claim: null, and unfinished while run 2 is held.
  const json none = api.claim();
  EXPECT_TRUE(none["claim"].is_null());
  EXPECT_EQ(none["unfinished"], true);
  EXPECT_EQ(
      api.post(api.run(c2, "complete"), {{"token", c2["token"]}, {"result", {{"dynamic_strength_MPa", 20}}}}).status,
      200);
  EXPECT_TRUE(api.info(2)["h5_path"].is_null());
  EXPECT_EQ(api.claim()["unfinished"], false);
}

TEST(HttpQueue, AStaleTokenIsRefusedAfterTheLeaseWasGivenToAnother) {
  Api api;
  const json a = api.claim(0.05)["claim"];
  json b;
  ASSERT_TRUE(shpb::testing::wait_until(
      [&] { return (b = api.claim()["claim"]).is_object() && b["run_id"] == a["run_id"]; }, 10));
  EXPECT_EQ(b["attempt"], 2);
  EXPECT_NE(b["token"], a["token"]);
  const HttpResponse beat = api.post(api.run(a, "heartbeat"), {{"token", a["token"]}, {"lease_s", 30}});
  EXPECT_EQ(beat.status, 409);
  EXPECT_EQ(first_path(beat), "/token");
  EXPECT_EQ(api.upload(a, "old").status, 409);
  EXPECT_EQ(api.post(api.run(a, "complete"), {{"token", a["token"]}, {"result", {{"peak_stress_MPa", 1}}}}).status,
            409);
  EXPECT_EQ(api.post(api.run(a, "fail"), {{"token", a["token"]}, {"error", "late"}, {"exit_status", 1}}).status, 409);
  EXPECT_EQ(api.post(api.run(a, "release"), {{"token", a["token"]}}).status, 409);
  EXPECT_EQ(api.info(1)["state"], "running");
  EXPECT_EQ(api.info(1)["attempts"], 2);
  ASSERT_EQ(api.upload(b, "new").status, 200);
  ASSERT_EQ(
      api.post(api.run(b, "complete"), {{"token", b["token"]}, {"result", {{"peak_stress_MPa", 2}}}, {"h5", true}})
          .status,
      200);
  EXPECT_EQ(api.post(api.run(a, "complete"), {{"token", a["token"]}, {"result", {{"peak_stress_MPa", 1}}}}).status,
            409);
  EXPECT_EQ(api.info(1)["result"]["peak_stress_MPa"], 2);
  EXPECT_EQ(shpb::testing::slurp(api.store.files().h5_path(api.info(1)["hash"])), "new");
  EXPECT_EQ(api.post("/api/queue/runs/77/heartbeat", {{"token", b["token"]}, {"lease_s", 1}}).status, 404);
}

TEST(HttpQueue, ANewClaimDropsTheUploadOfAnAttemptThatNeverCompleted) {
  Api api;
  const json a = api.claim(0.05)["claim"];
  ASSERT_EQ(api.upload(a, "orphan").status, 200);  // then its worker dies before complete
  const fs::path staged = staged_upload(api.store.files(), a["run_id"], a["token"].get<std::string>());
  EXPECT_TRUE(fs::exists(staged));
  json b;
  ASSERT_TRUE(shpb::testing::wait_until(
      [&] { return (b = api.claim()["claim"]).is_object() && b["run_id"] == a["run_id"]; }, 10));
  EXPECT_FALSE(fs::exists(staged));
  EXPECT_TRUE(api.tmp_files().empty());
}

TEST(HttpQueue, FailRequeuesThenParksAndReleaseDoesNotCountTheAttempt) {
  Api api;
  json c = api.claim()["claim"];
  ASSERT_EQ(api.post(api.run(c, "release"), {{"token", c["token"]}}).status, 200);
  EXPECT_EQ(api.info(1)["attempts"], 0);
  EXPECT_EQ(api.info(1)["state"], "queued");
  c = api.claim()["claim"];
  ASSERT_EQ(api.post(api.run(c, "fail"), {{"token", c["token"]}, {"error", "boom"}, {"exit_status", 134}}).status, 200);
  EXPECT_EQ(api.info(1)["state"], "queued");
  c = api.claim()["claim"];
  EXPECT_EQ(c["attempt"], 2);
  ASSERT_EQ(api.post(api.run(c, "fail"), {{"token", c["token"]}, {"error", "boom"}, {"exit_status", nullptr}}).status,
            200);
  const json info = api.info(1);
  EXPECT_EQ(info["state"], "failed");  // max_attempts 2: parked
  EXPECT_EQ(info["error"], "attempt 2: boom");
  EXPECT_TRUE(info["exit_status"].is_null());
}

TEST(HttpQueue, CancelledRunRefusesItsHolder) {
  Api api;
  const json c = api.claim()["claim"];
  ASSERT_EQ(api.call("POST", "/api/studies/1/cancel").status, 200);
  const HttpResponse beat = api.post(api.run(c, "heartbeat"), {{"token", c["token"]}, {"lease_s", 30}});
  EXPECT_EQ(beat.status, 409);
  EXPECT_NE(json::parse(beat.body)["errors"][0]["message"].get<std::string>().find("run state: cancelled"),
            std::string::npos);
  EXPECT_EQ(api.post(api.run(c, "complete"), {{"token", c["token"]}, {"result", json::object()}}).status, 409);
  EXPECT_EQ(api.info(1)["state"], "cancelled");
}

TEST(HttpQueue, BadBodiesNameTheFieldAndChangeNothing) {
  Api api;
  const json c = api.claim()["claim"];
  const auto expect_400 = [&](const std::string& path, const std::string& body, const std::string& field,
                              const std::string& words) {
    const HttpResponse r = api.call("POST", path, body);
    EXPECT_EQ(r.status, 400) << path << " " << body;
    bool found = false;
    const json body_errors = json::parse(r.body)["errors"];
    for (const auto& e : body_errors)
      if (e["path"] == field && e["message"].get<std::string>().find(words) != std::string::npos) found = true;
    EXPECT_TRUE(found) << r.body;
  };
  expect_400("/api/queue/claim", R"({"lease_s": 30})", "/owner", "missing");
  expect_400("/api/queue/claim", R"({"owner": "w", "lease_s": -1})", "/lease_s", "(0, 3600], got -1");
  expect_400("/api/queue/claim", R"({"owner": "w", "lease_s": 1e9})", "/lease_s", "(0, 3600]");
  expect_400("/api/queue/claim", R"({"owner": "", "lease_s": 1})", "/owner", "non-empty");
  expect_400("/api/queue/claim", "[1]", "", "expected a JSON object");
  expect_400("/api/queue/claim", "{\"owner\":", "", "not JSON");
  expect_400(api.run(c, "heartbeat"), R"({"token": "1", "lease_s": 3})", "/token",
             "32 hex digits), got a string of 1 characters");
  expect_400(api.run(c, "heartbeat"), R"({"token": 1, "lease_s": 3})", "/token", "32 hex digits), got number");
  const std::string t = c["token"];
  expect_400(api.run(c, "heartbeat"), R"({"token": ")" + t + R"(", "lease_s": 3, "extra": 0})", "/extra",
             "unknown key");
  expect_400(api.run(c, "complete"), R"({"token": ")" + t + R"(", "result": [1]})", "/result",
             "expected a JSON object");
  expect_400(api.run(c, "complete"), R"({"token": ")" + t + R"(", "result": {}, "h5": "yes"})", "/h5", "true or false");
  expect_400(api.run(c, "complete"), R"({"token": ")" + t + R"(", "result": {}, "h5": true})", "/h5", "no HDF5 upload");
  expect_400(api.run(c, "fail"), R"({"token": ")" + t + R"(", "error": "x", "exit_status": 999})", "/exit_status",
             "[0, 255], got 999");
  expect_400(api.run(c, "fail"), R"({"token": ")" + t + R"(", "exit_status": 1})", "/error", "missing");
  const json info = api.info(1);
  EXPECT_EQ(info["state"], "running");
  EXPECT_EQ(info["attempts"], 1);
  EXPECT_EQ(api.info(2)["state"], "queued");
  EXPECT_EQ(api.call("GET", "/api/queue/claim").status, 405);
  EXPECT_EQ(api.call("POST", api.run(c, "h5"), "x").status, 405);
  EXPECT_EQ(api.call("POST", "/api/queue/other").status, 404);
}

TEST(HttpQueue, PartialOversizedOrUnlengthedUploadsStoreNothing) {
  Api api;
  const json c = api.claim()["claim"];
  const HttpResponse partial = api.upload(c, std::string(500, 'x'), 900, /*whole=*/false);
  EXPECT_EQ(partial.status, 400);
  EXPECT_NE(partial.body.find("received 500 of 900 bytes; nothing stored"), std::string::npos) << partial.body;
  EXPECT_EQ(api.upload(c, std::string(500, 'x'), 900, /*whole=*/true).status, 400);  // ended early
  EXPECT_TRUE(api.tmp_files().empty());
  const HttpResponse big = api.upload(c, std::string(10, 'x'), 1001);  // ctx.max_upload is 1000
  EXPECT_EQ(big.status, 413);
  EXPECT_NE(big.body.find("1001 bytes exceeds the limit of 1000"), std::string::npos);
  QueueUpload chunked{"1", {{"token", c["token"].get<std::string>()}}, "", std::nullopt};
  fs::path part;
  EXPECT_EQ(queue_upload_begin(api.ctx, chunked, part)->status, 411);
  QueueUpload bad_token{"1", {{"token", "abc"}}, "", 3};
  EXPECT_EQ(first_path(*queue_upload_begin(api.ctx, bad_token, part)), "token");
  EXPECT_TRUE(api.tmp_files().empty());
  EXPECT_EQ(api.post(api.run(c, "complete"), {{"token", c["token"]}, {"result", json::object()}, {"h5", true}}).status,
            400);
  EXPECT_EQ(api.info(1)["state"], "running");
  EXPECT_TRUE(fs::is_empty(api.store.files().root() / "runs"));
}

TEST(HttpQueue, AWrongTokenGets401AndChangesNothing) {
  Api api;
  api.ctx.token = "s3cret";
  const HttpResponse r = api.call("POST", "/api/queue/claim", R"({"owner": "w", "lease_s": 5})", "Bearer wrong");
  EXPECT_EQ(r.status, 401);
  EXPECT_EQ(first_path(r), "Authorization");
  EXPECT_EQ(api.call("POST", "/api/queue/claim", R"({"owner": "w", "lease_s": 5})").status, 401);
  QueueUpload up{"1", {{"token", "1"}}, "Bearer wrong", 3};
  fs::path part;
  EXPECT_EQ(queue_upload_begin(api.ctx, up, part)->status, 401);
  EXPECT_EQ(api.info(1)["state"], "queued");
  EXPECT_EQ(api.info(1)["attempts"], 0);
  EXPECT_EQ(api.call("POST", "/api/queue/claim", R"({"owner": "w", "lease_s": 5})", "Bearer s3cret").status, 200);
  EXPECT_EQ(api.info(1)["state"], "running");
}

TEST(HttpQueue, StudyStatusShowsWhoHoldsEachRunningRun) {
  Api api;
  api.claim(30);
  const json s = *api.store.catalog().status(1);
  ASSERT_EQ(s["held"].size(), 1u);
  EXPECT_EQ(s["held"][0]["run_id"], 1);
  EXPECT_EQ(s["held"][0]["owner"], "test pid 1");
  EXPECT_EQ(s["held"][0]["attempt"], 1);
  EXPECT_NEAR(s["held"][0]["lease_left_s"].get<double>(), 30, 5);
}
