// The claim order of the SQLite queue: static references first, then the dynamic runs by predicted
// cost (particles x (1 + beta'_n / 3.18e5)), longest first, so a study ends on short runs.
#include <gtest/gtest.h>

#include <vector>

#include "runner/store.hpp"
#include "runner/study.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"

using nlohmann::json;
using namespace shpb::runner;
using shpb::testing::TempDir;

namespace {

using shpb::testing::plan_of;

// The beta'_n of each claimed run, in claim order (-1 for the static reference), completing each.
std::vector<double> claim_all(Store& store) {
  std::vector<double> order;
  while (auto c = store.queue().claim("t", 10)) {
    order.push_back(c->scene["type"] == "fake_static" ? -1.0 : c->scene["contact"]["beta_n"].get<double>());
    EXPECT_TRUE(store.queue().complete(*c, {{"peak_stress_MPa", 1.0}, {"dynamic_strength_MPa", 2.0}}, ""));
  }
  return order;
}

}  // namespace

TEST(ClaimOrder, StaticFirstThenLongestPredictedFirst) {
  TempDir dir;
  Store store(dir.path, shpb::testing::fake_result_schema());
  // Submitted cheapest first: the queue must not take them in that order.
  store.catalog().submit(plan_of({{"base", {{"type", "fake"}}},
                                  {"axes", {{{"path", "contact.beta_n"}, {"values", {0, 127000, 1590000, 318000}}}}}}));
  EXPECT_EQ(claim_all(store), (std::vector<double>{-1.0, 1590000.0, 318000.0, 127000.0, 0.0}));
}

TEST(ClaimOrder, EqualCostsKeepTheQueueOrder) {
  TempDir dir;
  Store store(dir.path, shpb::testing::fake_result_schema());
  store.catalog().submit(plan_of({{"base", {{"type", "fake"}, {"contact", {{"beta_n", 318000}}}}},
                                  {"axes", {{{"path", "specimen.seed"}, {"values", {3, 1, 2}}}}}}));
  std::vector<std::int64_t> ids;
  std::vector<std::int64_t> seeds;
  while (auto c = store.queue().claim("t", 10)) {
    ids.push_back(c->run_id);
    seeds.push_back(c->scene["type"] == "fake_static" ? -1 : c->scene["specimen"]["seed"].get<std::int64_t>());
    EXPECT_TRUE(store.queue().complete(*c, {{"peak_stress_MPa", 1.0}, {"dynamic_strength_MPa", 2.0}}, ""));
  }
  ASSERT_EQ(seeds.size(), 6u);  // 3 dynamic runs and their 3 static references
  for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(seeds[k], -1) << k;
  EXPECT_EQ((std::vector<std::int64_t>(seeds.begin() + 3, seeds.end())), (std::vector<std::int64_t>{3, 1, 2}));
  for (std::size_t k = 1; k < 3; ++k) EXPECT_LT(ids[k - 1], ids[k]);
  for (std::size_t k = 4; k < 6; ++k) EXPECT_LT(ids[k - 1], ids[k]);
}
