// Study parsing, validation (errors with their paths) and expansion; run hashes.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <tuple>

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
  const json spec = {
      {"base", {{"type", "fake"}}},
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
  const json spec = {
      {"base", {{"type", "fake"}}},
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

// The shipped study files expand to the 18 (wave, beta'_n, beta'_s) points of the paper's Table 7.
TEST(StudyFiles, PaperTable7AndQuickCoverTable7) {
  SceneOps ops;  // structural check only: accept any scene, reference = the static Brazilian test
  ops.solver_version = "t";
  ops.plan = [](json s, const InputPolicy&) {
    PlannedScene p;
    p.resolved = s;
    p.static_reference = s;
    p.static_reference["type"] = "static_brazilian";
    p.static_reference.erase("wave");
    p.static_reference["contact"] = json::object();
    return p;
  };
  const std::vector<std::tuple<std::string, int, int>> table7 = {
      {"wave1", 0, 0},           {"wave1", 127000, 127000},  {"wave1", 254000, 254000},
      {"wave1", 318000, 318000}, {"wave1", 318000, 1590000}, {"wave1", 1590000, 318000},
      {"wave2", 0, 0},           {"wave2", 127000, 127000},  {"wave2", 254000, 254000},
      {"wave2", 318000, 318000}, {"wave2", 318000, 1590000}, {"wave2", 1590000, 1590000},
      {"wave3", 0, 0},           {"wave3", 127000, 127000},  {"wave3", 254000, 254000},
      {"wave3", 318000, 318000}, {"wave3", 318000, 1590000}, {"wave3", 1590000, 1590000}};
  for (const char* file : {"/studies/paper-table7.json", "/studies/quick.json"}) {
    std::ifstream in(std::string(SHPB_SOURCE_DIR) + file);
    std::stringstream ss;
    ss << in.rdbuf();
    const StudyParse p = plan_study_text(ss.str(), ops);
    ASSERT_TRUE(p.plan) << file;
    ASSERT_EQ(p.plan->runs.size(), 18u) << file;
    EXPECT_EQ(p.plan->statics.size(), 1u);  // one packing: one shared static Brazilian reference
    for (size_t i = 0; i < 18; ++i) {
      const json& s = p.plan->runs[i].scene;
      EXPECT_EQ(s["type"], "shpb_brazilian");
      EXPECT_EQ(s["wave"]["preset"], std::get<0>(table7[i])) << file << " row " << i;
      EXPECT_EQ(s["contact"]["beta_n"], std::get<1>(table7[i])) << file << " row " << i;
      EXPECT_EQ(s["contact"]["beta_s"], std::get<2>(table7[i])) << file << " row " << i;
      EXPECT_EQ(s["specimen"]["diameter_mm"], 12.7);
    }
    // Both state the paper's radii; the quick study coarsens them (and the micro-parameters) by 3.
    const json& specimen = p.plan->runs[0].scene["specimen"];
    EXPECT_DOUBLE_EQ(specimen["radius_min_mm"].get<double>(), 0.15);
    EXPECT_DOUBLE_EQ(specimen.value("resolution_scale", 1.0), std::string(file) == "/studies/quick.json" ? 3.0 : 1.0);
  }
}

// A study nested 10^5 deep (it crashed `shpb study submit` and `shpb serve` by stack overflow) is
// refused while it is parsed, before it is built; 64 levels still parse, 65 do not.
TEST(StudyPlan, DeepNestingIsRefusedNotACrash) {
  const auto ops = shpb::testing::fake_scene_ops();
  const auto nested = [](int depth) {
    return R"({"base": {"type": "fake"}, "max_attempts": )" + std::string(depth, '[') + std::string(depth, ']') + "}";
  };
  const StudyParse deep = plan_study_text(nested(100000), ops);
  EXPECT_FALSE(deep.plan);
  ASSERT_EQ(deep.errors.size(), 1u);
  EXPECT_EQ(deep.errors[0].message, "refused: nested deeper than 64 levels");
  const StudyParse at_limit = plan_study_text(nested(64), ops);  // the study object is depth 0
  ASSERT_EQ(at_limit.errors.size(), 1u);
  EXPECT_EQ(at_limit.errors[0].path, "/max_attempts") << "parsed, then refused as a value";
  EXPECT_LT(at_limit.errors[0].message.size(), 120u) << "the bad value is shown by its type and a prefix";
  EXPECT_EQ(plan_study_text(nested(65), ops).errors[0].message, "refused: nested deeper than 64 levels");
}

// Every error of a submission at once: an unknown top-level key or a bad setting does not hide the
// scene errors of the base, the rows and the axes.
TEST(Study, AnUnknownTopLevelKeyHidesNoOtherError) {
  const json spec = {{"bogus", 1},
                     {"max_attempts", 0},
                     {"base", {{"type", "fake"}, {"contact", {{"beta_n", -1}}}}},
                     {"rows", {{{"wave.preset", "wave1"}}, {{"wave.preset", "wave9"}}}},
                     {"axes", {{{"path", "specimen.seed"}, {"values", {1, "two"}}}}}};
  const StudyParse p = plan_study(spec, shpb::testing::fake_scene_ops());
  EXPECT_FALSE(p.plan);
  EXPECT_EQ(paths(p), (std::vector<std::string>{"/bogus", "/max_attempts", "/base/contact/beta_n", "/axes/0/values/1",
                                                "/rows/1/wave.preset"}));
}

// The base as written is checked even when every row overrides the bad value; what the base leaves to
// the rows (here the type) is not an error of the base.
TEST(Study, TheBaseIsValidatedAsWrittenEvenWhenEveryRowOverridesIt) {
  const auto ops = shpb::testing::fake_scene_ops();
  const json spec = {{"base", {{"type", "fake"}, {"contact", {{"beta_n", -5}}}}},
                     {"rows", {{{"contact.beta_n", 0}}, {{"contact.beta_n", 10}}}}};
  const StudyParse p = plan_study(spec, ops);
  EXPECT_FALSE(p.plan);
  ASSERT_EQ(p.errors.size(), 1u) << ::testing::PrintToString(paths(p));
  EXPECT_EQ(p.errors[0].path, "/base/contact/beta_n");
  EXPECT_EQ(p.errors[0].message, "expected a number >= 0, got -5");
  const json rows_give_the_type = {{"base", {{"contact", {{"beta_n", 1}}}}},
                                   {"rows", {{{"type", "fake"}}, {{"type", "fake_static"}}}}};
  const StudyParse ok = plan_study(rows_give_the_type, ops);
  EXPECT_TRUE(ok.plan) << ::testing::PrintToString(paths(ok));
}

// A study nested 10^5 deep names the path it was under, not "/".
TEST(StudyPlan, DeepNestingNamesThePathItWasUnder) {
  const auto ops = shpb::testing::fake_scene_ops();
  const StudyParse deep = plan_study_text(R"({"base": {"type": "fake"}, "rows": [{"contact.beta_n": )" +
                                              std::string(100000, '[') + std::string(100000, ']') + "}]}",
                                          ops);
  ASSERT_EQ(deep.errors.size(), 1u);
  std::string expected = "/rows/0/contact.beta_n";
  for (int i = 0; i < 62; ++i) expected += "/0";
  EXPECT_EQ(deep.errors[0].path, expected);
  EXPECT_EQ(deep.errors[0].message, "refused: nested deeper than 64 levels");
}
