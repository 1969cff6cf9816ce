// The route table (api/routes.hpp) walked: every pattern answers a method it does not take with 405
// and exactly its Allow; the methods it takes are never 405; the matcher's segments.
#include <gtest/gtest.h>

#include <set>

#include "api/routes.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"

using namespace shpb::api;
using shpb::testing::TempDir;

namespace {

struct Api {
  TempDir dir;
  shpb::runner::Store store{dir.path, shpb::testing::fake_result_schema()};
  ServiceContext ctx{store, shpb::testing::fake_scene_ops(), "", 4096};
  HttpResponse call(const std::string& method, const std::string& path) {
    return dispatch(ctx, HttpRequest{method, path, {}, "", ""});
  }
};

// A path of the pattern: each {name} segment replaced by "1".
std::string example_path(const std::string& pattern) {
  std::string path;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] == '{') {
      path += "1";
      i = pattern.find('}', i);
    } else {
      path += pattern[i];
    }
  }
  return path;
}

}  // namespace

TEST(Routes, EveryPatternAnswersOtherMethodsWith405AndItsAllow) {
  // Written out here, not derived from the table: a route added without its line fails the count.
  const std::map<std::string, std::string> expected = {
      {"/", "GET, HEAD"},
      {"/index.html", "GET, HEAD"},
      {"/web/app.js", "GET, HEAD"},
      {"/web/style.css", "GET, HEAD"},
      {"/api/health", "GET, HEAD"},
      {"/api/studies", "GET, HEAD, POST"},
      {"/api/studies/{id}", "GET, HEAD"},
      {"/api/studies/{id}/table", "GET, HEAD"},
      {"/api/studies/{id}/cancel", "POST"},
      {"/api/studies/{id}/retry", "POST"},
      {"/api/studies/{id}/export", "GET, HEAD"},
      {"/api/studies/{id}/export/{format}", "GET, HEAD"},
      {"/api/studies/{id}/figure", "GET, HEAD"},
      {"/api/runs/{id}", "GET, HEAD"},
      {"/api/runs/{id}/h5", "GET, HEAD"},
      {"/api/runs/{id}/figures", "GET, HEAD"},
      {"/api/runs/{id}/figures/{name}", "GET, HEAD"},
      {"/api/queue/claim", "POST"},
      {"/api/queue/runs/{id}/heartbeat", "POST"},
      {"/api/queue/runs/{id}/complete", "POST"},
      {"/api/queue/runs/{id}/fail", "POST"},
      {"/api/queue/runs/{id}/release", "POST"},
      {"/api/queue/runs/{id}/h5", "PUT"},
  };
  std::set<std::string> patterns;
  for (const Route& r : routes()) patterns.insert(r.pattern);
  EXPECT_EQ(patterns.size(), expected.size());
  EXPECT_EQ(patterns.size(), 23u);

  Api api;
  for (const std::string& pattern : patterns) {
    ASSERT_TRUE(expected.count(pattern)) << pattern << " is in the table but not in this test";
    const std::string allow = expected.at(pattern);
    const std::string path = example_path(pattern);
    EXPECT_EQ(allowed_methods(path), allow) << path;
    int refused = 0;
    for (const char* method : {"GET", "HEAD", "POST", "PUT", "DELETE", "PATCH", "OPTIONS"}) {
      const bool takes = (", " + allow + ",").find(std::string(", ") + method + ",") != std::string::npos;
      // The streamed upload takes its PUT in the transport only: through dispatch() every method is refused.
      const bool streamed = pattern == streamed_upload_route().pattern;
      const HttpResponse r = api.call(method, path);
      if (takes && !streamed) {
        EXPECT_NE(r.status, 405) << method << " " << path << ": " << r.body;
        continue;
      }
      ++refused;
      EXPECT_EQ(r.status, 405) << method << " " << path << ": " << r.body;
      ASSERT_TRUE(r.headers.count("Allow")) << method << " " << path;
      EXPECT_EQ(r.headers.at("Allow"), allow) << method << " " << path;
      EXPECT_NE(r.body.find("(use " + allow + ")"), std::string::npos) << r.body;
    }
    EXPECT_GE(refused, 3) << path;
  }
  // The case that had an empty Allow.
  const HttpResponse retry = api.call("GET", "/api/studies/1/retry");
  EXPECT_EQ(retry.status, 405);
  EXPECT_EQ(retry.headers.at("Allow"), "POST");
}

TEST(Routes, MatcherTakesOneNonEmptySegmentPerName) {
  EXPECT_EQ(match_route("/api/studies/{id}/export/{format}", "/api/studies/12/export/csv"), (RouteParams{"12", "csv"}));
  EXPECT_EQ(match_route("/api/studies", "/api/studies"), RouteParams{});
  EXPECT_FALSE(match_route("/api/studies/{id}", "/api/studies/"));
  EXPECT_FALSE(match_route("/api/studies/{id}", "/api/studies/1/2"));
  EXPECT_FALSE(match_route("/api/studies/{id}", "/api/studies"));
  EXPECT_FALSE(match_route("/api/studies", "/api/studies/"));
  EXPECT_FALSE(match_route("/api/runs/{id}/h5", "/api/runs/1/h5x"));
  EXPECT_EQ(route_regex("/api/queue/runs/{id}/h5"), "^/api/queue/runs/([^/]+)/h5$");
  EXPECT_EQ(allowed_methods("/api/nothing"), "");
  Api api;
  EXPECT_EQ(api.call("PATCH", "/api/nothing").status, 404);
  EXPECT_EQ(api.call("GET", "/api/studies/1/2/3").status, 404);
}
