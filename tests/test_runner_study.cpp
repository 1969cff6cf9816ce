// Study parsing, validation (errors with their paths) and expansion; run hashes.
#include <gtest/gtest.h>

#include "runner/run_hash.hpp"
#include "runner/study.hpp"
#include "tests/fake_scene_ops.hpp"

using nlohmann::json;
using namespace shpb::runner;

namespace {

std::vector<std::string> paths(const StudyParse& p) {
  std::vector<std::string> out;
  for (const auto& e : p.errors) out.push_back(e.path);
  return out;
}

bool has_path(const StudyParse& p, const std::string& path) {
  for (const auto& e : p.errors)
    if (e.path == path) return true;
  return false;
}

}  // namespace

TEST(Study, RowsTimesAxesExpandInOrderWithSharedStaticReferences) {
  const json spec = {{"base", {{"type", "fake"}}},
                     {"rows", {{{"wave.preset", "wave1"}, {"/contact/beta_n", 0}}, {{"wave.preset", "wave2"}, {"contact.beta_n", 5}}}},
                     {"axes", {{{"path", "specimen.seed"}, {"values", {1, 2, 3}}}}}};
  const StudyParse p = plan_study(spec, shpb::testing::fake_scene_ops());
  ASSERT_TRUE(p.plan) << (p.errors.empty() ? "" : p.errors[0].path + ": " + p.errors[0].message);
  ASSERT_EQ(p.plan->runs.size(), 6u);
  EXPECT_EQ(p.plan->statics.size(), 3u);  // one static reference per packing (seed), shared by both rows
  const int expect_seed[] = {1, 2, 3, 1, 2, 3};
  for (size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(p.plan->runs[i].labels["seed"], expect_seed[i]);
    EXPECT_EQ(p.plan->runs[i].labels["wave"], i < 3 ? "wave1" : "wave2");
    EXPECT_EQ(p.plan->runs[i].static_index, expect_seed[i] - 1);
  }
  EXPECT_EQ(p.plan->runs[4].labels["beta_n"], 5);
  EXPECT_EQ(p.plan->max_attempts, 3);
}

TEST(Study, EveryErrorNamesItsPath) {
  const json spec = {{"base", {{"type", "fake"}, {"contact", {{"beta_n", -1}}}}},
                     {"bogus", 1},
                     {"max_attempts", 0},
                     {"rows", {{{"wave.preset", "wave1"}}, {{"wave.preset", "wave9"}}}},
                     {"axes", {{{"path", "specimen.seed"}, {"values", json::array()}}}}};
  const StudyParse p = plan_study(spec, shpb::testing::fake_scene_ops());
  EXPECT_FALSE(p.plan);
  EXPECT_TRUE(has_path(p, "/bogus"));
  EXPECT_TRUE(has_path(p, "/max_attempts"));
  EXPECT_TRUE(has_path(p, "/axes/0/values"));

  // Scene errors map back to the study location that set the value.
  const json spec2 = {{"base", {{"type", "fake"}, {"contact", {{"beta_n", -1}}}}},
                      {"rows", {{{"wave.preset", "wave1"}}, {{"wave.preset", "wave9"}}}},
                      {"axes", {{{"path", "specimen.seed"}, {"values", {1, "two"}}}}}};
  const StudyParse p2 = plan_study(spec2, shpb::testing::fake_scene_ops());
  EXPECT_FALSE(p2.plan);
  EXPECT_TRUE(has_path(p2, "/base/contact/beta_n")) << ::testing::PrintToString(paths(p2));
  EXPECT_TRUE(has_path(p2, "/rows/1/wave.preset")) << ::testing::PrintToString(paths(p2));
  EXPECT_TRUE(has_path(p2, "/axes/0/values/1")) << ::testing::PrintToString(paths(p2));
  EXPECT_EQ(p2.errors.size(), 3u);  // deduplicated across the expanded runs
}

TEST(Study, MissingBaseAndBadJsonAreErrors) {
  const auto ops = shpb::testing::fake_scene_ops();
  EXPECT_TRUE(has_path(plan_study(json::object(), ops), "/base"));
  const StudyParse bad = plan_study_text("{\"base\": ", ops);
  ASSERT_EQ(bad.errors.size(), 1u);
  EXPECT_EQ(bad.errors[0].path, "");
  EXPECT_NE(bad.errors[0].message.find("not valid JSON"), std::string::npos);
  EXPECT_TRUE(has_path(plan_study(json::array(), ops), ""));
}

TEST(Study, TooManyRunsIsRefused) {
  json values = json::array();
  for (int i = 0; i < 200; ++i) values.push_back(i);
  const json spec = {{"base", {{"type", "fake"}}},
                     {"axes", {{{"path", "specimen.seed"}, {"values", values}}, {{"path", "contact.beta_n"}, {"values", values}}}}};
  EXPECT_TRUE(has_path(plan_study(spec, shpb::testing::fake_scene_ops()), "/axes"));
}

TEST(RunHash, StableAndSensitiveToSceneAndVersion) {
  const json a = json::parse(R"({"b": 1, "a": {"y": 2.5, "x": "s"}})");
  const json b = json::parse(R"({"a": {"x": "s", "y": 2.5}, "b": 1})");
  EXPECT_EQ(run_hash(a, "1"), run_hash(b, "1"));  // key order does not matter
  EXPECT_NE(run_hash(a, "1"), run_hash(a, "2"));
  json c = a;
  c["b"] = 2;
  EXPECT_NE(run_hash(a, "1"), run_hash(c, "1"));
  EXPECT_EQ(run_hash(a, "1").size(), 16u);
  EXPECT_EQ(fnv1a64(""), 14695981039346656037ULL);  // the FNV-1a offset basis
  EXPECT_EQ(fnv1a64("a"), 0xaf63dc4c8601ec8cULL);   // published FNV-1a 64 test vector
}

TEST(Study, DottedPathsBecomePointers) {
  EXPECT_EQ(to_pointer("wave.preset"), "/wave/preset");
  EXPECT_EQ(to_pointer("/wave/preset"), "/wave/preset");
  EXPECT_EQ(to_pointer("type"), "/type");
}
