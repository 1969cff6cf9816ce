// Every HTTP route through api::dispatch, without sockets: status codes, JSON error bodies naming the
// field, and that refused requests change nothing stored.
#include <gtest/gtest.h>

#include "api/handlers.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"

using nlohmann::json;
using namespace shpb::api;
using shpb::testing::TempDir;

namespace {

struct Api {
  TempDir dir;
  shpb::runner::Store store{dir.path, shpb::testing::fake_result_schema()};
  ServiceContext ctx{store, shpb::testing::fake_scene_ops(), "", 4096};
  HttpResponse call(const std::string& method, const std::string& path, const std::string& body = "",
                    std::map<std::string, std::string> query = {}, const std::string& auth = "") {
    return dispatch(ctx, HttpRequest{method, path, std::move(query), body, auth});
  }
  int64_t studies() { return static_cast<int64_t>(store.catalog().list().size()); }
};

const std::string kStudy =
    R"({"name": "t", "base": {"type": "fake"}, "axes": [{"path": "specimen.seed", "values": [1, 2]}]})";

std::string first_error_path(const HttpResponse& r) { return json::parse(r.body)["errors"][0]["path"]; }

}  // namespace

TEST(Http, SubmitListStatusTableCancel) {
  Api api;
  const HttpResponse created = api.call("POST", "/api/studies", kStudy);
  ASSERT_EQ(created.status, 201) << created.body;
  const json c = json::parse(created.body);
  EXPECT_EQ(c["runs"], 4);
  const std::string id = std::to_string(c["id"].get<int64_t>());

  const json list = json::parse(api.call("GET", "/api/studies").body);
  ASSERT_EQ(list.size(), 1u);
  EXPECT_EQ(list[0]["name"], "t");

  const HttpResponse status = api.call("GET", "/api/studies/" + id);
  ASSERT_EQ(status.status, 200);
  const json s = json::parse(status.body);
  EXPECT_EQ(s["counts"]["queued"], 4);
  EXPECT_EQ(s["table_rows"], 2);
  EXPECT_EQ(s["static_references"], 2);
  EXPECT_EQ(s["finished"], false);

  const HttpResponse csv = api.call("GET", "/api/studies/" + id + "/table", "", {{"format", "csv"}});
  ASSERT_EQ(csv.status, 200);
  EXPECT_EQ(csv.content_type, "text/csv; charset=utf-8");
  EXPECT_EQ(csv.body.substr(0, 10), "run,wave,b");
  for (const char* f : {"md", "tex", "json"})
    EXPECT_EQ(api.call("GET", "/api/studies/" + id + "/table", "", {{"format", f}}).status, 200) << f;
  EXPECT_EQ(json::parse(api.call("GET", "/api/studies/" + id + "/table").body)["runs"].size(), 2u);
  EXPECT_EQ(api.call("GET", "/api/studies/" + id + "/table", "", {{"format", "md"}, {"summary", "1"}}).status, 200);

  const HttpResponse bad_format = api.call("GET", "/api/studies/" + id + "/table", "", {{"format", "xls"}});
  EXPECT_EQ(bad_format.status, 400);
  EXPECT_EQ(first_error_path(bad_format), "format");
  EXPECT_EQ(first_error_path(api.call("GET", "/api/studies/" + id + "/table", "", {{"fmt", "csv"}})), "fmt");

  const HttpResponse cancel = api.call("POST", "/api/studies/" + id + "/cancel");
  ASSERT_EQ(cancel.status, 200);
  EXPECT_EQ(json::parse(cancel.body)["cancelled_runs"], 4);
  EXPECT_EQ(json::parse(api.call("GET", "/api/studies/" + id).body)["counts"]["cancelled"], 4);
}

TEST(Http, RunAndItsHdf5File) {
  Api api;
  ASSERT_EQ(api.call("POST", "/api/studies", kStudy).status, 201);
  auto claim = api.store.queue().claim("t", 10);
  ASSERT_TRUE(claim);
  const std::string rid = std::to_string(claim->run_id);
  const HttpResponse before = api.call("GET", "/api/runs/" + rid + "/h5");
  EXPECT_EQ(before.status, 404);
  EXPECT_EQ(first_error_path(before), "h5");
  const auto tmp = api.dir.path / "x.h5";
  shpb::testing::write_text(tmp, "HDF");
  ASSERT_TRUE(api.store.queue().complete(*claim, {{"peak_stress_MPa", 9.5}}, tmp));
  const json run = json::parse(api.call("GET", "/api/runs/" + rid).body);
  EXPECT_EQ(run["state"], "done");
  EXPECT_EQ(run["result"]["peak_stress_MPa"], 9.5);
  const HttpResponse h5 = api.call("GET", "/api/runs/" + rid + "/h5");
  ASSERT_EQ(h5.status, 200);
  EXPECT_EQ(h5.content_type, "application/x-hdf5");
  EXPECT_EQ(shpb::testing::slurp(h5.file), "HDF");
}

TEST(Http, BadBodiesGet400WithPathsAndStoreNothing) {
  Api api;
  const HttpResponse malformed = api.call("POST", "/api/studies", "{\"base\": ");
  EXPECT_EQ(malformed.status, 400);
  EXPECT_EQ(first_error_path(malformed), "");
  const HttpResponse wrong_types = api.call(
      "POST", "/api/studies", R"({"base": {"type": "fake", "contact": {"beta_n": "big"}}, "max_attempts": "3"})");
  ASSERT_EQ(wrong_types.status, 400);
  std::set<std::string> paths;
  const json body = json::parse(wrong_types.body);
  for (const auto& e : body["errors"]) paths.insert(e["path"].get<std::string>());
  EXPECT_TRUE(paths.count("/max_attempts"));
  const HttpResponse scene_error =
      api.call("POST", "/api/studies", R"({"base": {"type": "fake", "contact": {"beta_n": "big"}}})");
  EXPECT_EQ(first_error_path(scene_error), "/base/contact/beta_n");
  EXPECT_EQ(api.studies(), 0);
}

TEST(Http, OversizedBodyGets413) {
  Api api;
  const HttpResponse r = api.call("POST", "/api/studies", std::string(5000, ' ') + kStudy);
  EXPECT_EQ(r.status, 413);
  EXPECT_EQ(first_error_path(r), "body");
  EXPECT_EQ(api.studies(), 0);
}

TEST(Http, TokenIsRequiredWhenConfigured) {
  Api api;
  api.ctx.token = "s3cret";
  const HttpResponse none = api.call("POST", "/api/studies", kStudy);
  EXPECT_EQ(none.status, 401);
  EXPECT_EQ(first_error_path(none), "Authorization");
  EXPECT_EQ(api.call("GET", "/api/health", "", {}, "Bearer wrong").status, 401);
  EXPECT_EQ(api.studies(), 0);
  EXPECT_EQ(api.call("POST", "/api/studies", kStudy, {}, "Bearer s3cret").status, 201);
  EXPECT_EQ(api.call("GET", "/api/health", "", {}, "Bearer s3cret").status, 200);
}

TEST(Http, UnknownThingsGet404And405) {
  Api api;
  EXPECT_EQ(first_error_path(api.call("GET", "/api/studies/7")), "id");
  EXPECT_EQ(api.call("GET", "/api/studies/abc").status, 404);
  EXPECT_EQ(api.call("GET", "/api/studies/7/table").status, 404);
  EXPECT_EQ(api.call("POST", "/api/studies/7/cancel").status, 404);
  EXPECT_EQ(api.call("GET", "/api/runs/7").status, 404);
  EXPECT_EQ(api.call("GET", "/api/runs/7/h5").status, 404);
  EXPECT_EQ(api.call("GET", "/api/nothing").status, 404);
  EXPECT_EQ(api.call("DELETE", "/api/studies").status, 405);
  EXPECT_EQ(api.call("GET", "/api/studies/1/cancel").status, 405);
}

TEST(Http, Health) {
  Api api;
  const HttpResponse r = api.call("GET", "/api/health");
  ASSERT_EQ(r.status, 200);
  const json j = json::parse(r.body);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["solver_version"], "fake-1");
}
