// The SQLite store in one process: the catalog's dedup and cancel, the queue's lease fencing and attempt
// cap, the schema version.
#include <gtest/gtest.h>

#include <thread>

#include "runner/store.hpp"
#include "runner/store_schema.hpp"
#include "runner/study.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"

using nlohmann::json;
using namespace shpb::runner;
using shpb::testing::TempDir;

namespace {

using shpb::testing::plan_of;

json two_seed_study() {
  return {
      {"base", {{"type", "fake"}}}, {"axes", {{{"path", "specimen.seed"}, {"values", {1, 2}}}}}, {"max_attempts", 2}};
}

}  // namespace

TEST(Store, IdenticalRunsAreStoredOnceAcrossStudies) {
  TempDir dir;
  Store store(dir.path, shpb::testing::fake_result_schema());
  const SubmitResult a = store.catalog().submit(plan_of(two_seed_study()));
  EXPECT_EQ(a.runs, 4);  // 2 dynamic + 2 static references
  EXPECT_EQ(a.new_runs, 4);
  const SubmitResult again = store.catalog().submit(plan_of(two_seed_study()));
  EXPECT_NE(again.study_id, a.study_id);
  EXPECT_EQ(again.runs, 4);
  EXPECT_EQ(again.new_runs, 0);
  json three = two_seed_study();
  three["axes"][0]["values"] = {2, 3};
  const SubmitResult b = store.catalog().submit(plan_of(three));
  EXPECT_EQ(b.new_runs, 2);  // seed 3's run and its reference; seed 2 is shared
  EXPECT_EQ(store.reports().count_runs(), 6);
}

TEST(Store, StaleLeaseHolderIsFencedOut) {
  TempDir dir;
  Store store(dir.path, shpb::testing::fake_result_schema());
  store.catalog().submit(plan_of(two_seed_study()));
  auto first = store.queue().claim("a", 0.05);
  ASSERT_TRUE(first);
  EXPECT_EQ(first->attempt, 1);
  EXPECT_TRUE(store.queue().heartbeat(*first, 0.05));
  std::this_thread::sleep_for(std::chrono::milliseconds(120));
  // The expired lease goes back to the queue and the oldest queued run (the same one) is taken again.
  auto second = store.queue().claim("b", 10);
  ASSERT_TRUE(second);
  EXPECT_EQ(second->run_id, first->run_id);
  EXPECT_EQ(second->attempt, 2);
  EXPECT_NE(second->token, first->token);
  EXPECT_FALSE(store.queue().heartbeat(*first, 10));
  EXPECT_FALSE(store.queue().complete(*first, {{"peak_stress_MPa", 1.0}}, ""));
  EXPECT_FALSE(store.queue().fail(*first, "late", 1));
  EXPECT_TRUE(store.queue().complete(*second, {{"peak_stress_MPa", 2.0}}, ""));
  const json info = *store.reports().run_info(second->run_id);
  EXPECT_EQ(info["state"], "done");
  EXPECT_EQ(info["result"]["peak_stress_MPa"], 2.0);
  EXPECT_FALSE(store.queue().complete(*second, {{"peak_stress_MPa", 3.0}}, ""));  // done is final
}

TEST(Store, AttemptsAreCappedThenTheRunIsParkedWithItsError) {
  TempDir dir;
  Store store(dir.path, shpb::testing::fake_result_schema());
  store.catalog().submit(plan_of(two_seed_study()));  // max_attempts 2
  auto c1 = store.queue().claim("w", 10);
  ASSERT_TRUE(c1);
  EXPECT_TRUE(store.queue().fail(*c1, "boom", 3));
  EXPECT_EQ(store.reports().run_state(c1->run_id), "queued");
  auto c2 = store.queue().claim("w", 10);
  ASSERT_TRUE(c2);
  ASSERT_EQ(c2->run_id, c1->run_id);
  EXPECT_TRUE(store.queue().fail(*c2, "boom again", 134));
  const json info = *store.reports().run_info(c1->run_id);
  EXPECT_EQ(info["state"], "failed");
  EXPECT_EQ(info["attempts"], 2);
  EXPECT_EQ(info["exit_status"], 134);
  EXPECT_EQ(info["error"], "attempt 2: boom again");
  auto c3 = store.queue().claim("w", 10);
  ASSERT_TRUE(c3);
  EXPECT_NE(c3->run_id, c1->run_id);  // the parked run is never claimed again
}

TEST(Store, CancelStopsQueuedAndRunningAndRefusesLateCompletion) {
  TempDir dir;
  Store store(dir.path, shpb::testing::fake_result_schema());
  const auto s = store.catalog().submit(plan_of(two_seed_study()));
  auto c = store.queue().claim("w", 10);
  ASSERT_TRUE(c);
  EXPECT_EQ(*store.catalog().cancel(s.study_id), 4);
  EXPECT_FALSE(store.queue().heartbeat(*c, 10));
  EXPECT_FALSE(store.queue().complete(*c, {{"peak_stress_MPa", 1.0}}, ""));
  EXPECT_EQ(store.reports().run_state(c->run_id), "cancelled");
  EXPECT_FALSE(store.queue().claim("w", 10));
  EXPECT_FALSE(store.catalog().cancel(999));
  // Submitting the study again queues the cancelled runs again.
  const auto again = store.catalog().submit(plan_of(two_seed_study()));
  EXPECT_EQ(again.requeued, 4);
  EXPECT_TRUE(store.queue().claim("w", 10));
}

TEST(Store, CancelLeavesRunsSharedWithALiveStudy) {
  TempDir dir;
  Store store(dir.path, shpb::testing::fake_result_schema());
  const auto a = store.catalog().submit(plan_of(two_seed_study()));
  store.catalog().submit(plan_of(two_seed_study()));
  EXPECT_EQ(*store.catalog().cancel(a.study_id), 0);
  EXPECT_TRUE(store.queue().claim("w", 10));
}

TEST(Store, SchemaIsVersionedAndNewerSchemasAreRefused) {
  TempDir dir;
  {
    Store store(dir.path, shpb::testing::fake_result_schema());
    auto db = open_store_db(store.files().db_path());  // a second connection, opened as the store opens its own
    EXPECT_EQ(db->user_version(), kSchemaVersion);
    auto fk = db->prepare("PRAGMA foreign_keys");
    fk.step();
    EXPECT_EQ(fk.int64(0), 1);
    auto jm = db->prepare("PRAGMA journal_mode");
    jm.step();
    EXPECT_EQ(jm.text(0), "wal");
    db->exec("PRAGMA user_version=99");
  }
  EXPECT_THROW(Store store(dir.path, shpb::testing::fake_result_schema()), std::runtime_error);
}

TEST(Store, DataFolderComesFromFlagThenEnvironmentThenDefault) {
  unsetenv("SHPB_DATA");
  EXPECT_EQ(resolve_data_dir(""), std::filesystem::path("data"));
  setenv("SHPB_DATA", "/tmp/x", 1);
  EXPECT_EQ(resolve_data_dir(""), std::filesystem::path("/tmp/x"));
  EXPECT_EQ(resolve_data_dir("/y"), std::filesystem::path("/y"));
  unsetenv("SHPB_DATA");
}

TEST(Store, ResultSchemaWithAnotherUnitIsRefused) {
  TempDir dir;
  ResultSchema schema = shpb::testing::fake_result_schema();
  EXPECT_TRUE(check_result_schema(schema).empty());
  schema.dynamic_strength.unit = "kPa";
  schema.energy_error.key = "";
  const auto errors = check_result_schema(schema);
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0], "dynamic_strength: unit is 'kPa', the store keeps MPa");
  EXPECT_EQ(errors[1], "energy_error: no result key");
  EXPECT_THROW(Store(dir.path, schema), std::invalid_argument);
}

TEST(Store, CompletionReadsTheKeysTheSchemaNames) {
  TempDir dir;
  ResultSchema schema = shpb::testing::fake_result_schema();
  schema.static_strength.key = "sigma_peak";  // a solver that names its result otherwise
  Store store(dir.path, schema);
  const auto s = store.catalog().submit(plan_of(two_seed_study()));
  auto c = store.queue().claim("w", 10);  // the first static reference
  ASSERT_TRUE(c);
  EXPECT_TRUE(store.queue().complete(*c, {{"sigma_peak", 7.5}, {"peak_stress_MPa", 99.0}}, ""));
  const auto rows = store.reports().table_rows(s.study_id);
  ASSERT_FALSE(rows.empty());
  ASSERT_TRUE(rows[0].static_strength_MPa);
  EXPECT_EQ(*rows[0].static_strength_MPa, 7.5);
}

// Two studies sharing their remaining runs get the same time left, whenever each was submitted: the
// estimate is the remaining runs times the mean duration of the done ones, over the runs computing
// at once. (By the study's age, the second study counted the runs done before it existed as its
// own progress: 0 s left against 67 s for the same two runs.)
TEST(Store, TheTimeLeftOfStudiesSharingTheirRunsIsTheSame) {
  TempDir dir;
  Store store(dir.path, shpb::testing::fake_result_schema());
  const json study = {{"base", {{"type", "fake"}}}, {"axes", {{{"path", "contact.beta_n"}, {"values", {0, 1, 2, 3}}}}}};
  const SubmitResult a = store.catalog().submit(plan_of(study));  // 4 dynamic runs and 1 static reference
  for (int i = 0; i < 3; ++i) {
    const auto c = store.queue().claim("w", 60);
    ASSERT_TRUE(c);
    ASSERT_TRUE(store.queue().complete(*c, {{"peak_stress_MPa", 10.0}, {"dynamic_strength_MPa", 20.0}}, ""));
  }
  {
    Db db(dir.path / "shpb.sqlite");
    db.exec("UPDATE run SET started_at = finished_at - 10 WHERE state = 'done'");  // 10 s each
    db.prepare("UPDATE study SET created_at = created_at - 100 WHERE id = ?").bind(1, a.study_id).run();
  }
  const SubmitResult b = store.catalog().submit(plan_of(study));  // the same runs, a new study
  ASSERT_NE(b.study_id, a.study_id);
  const json sa = *store.catalog().status(a.study_id), sb = *store.catalog().status(b.study_id);
  EXPECT_EQ(sa["counts"]["queued"], 2);
  EXPECT_NEAR(sa["eta_s"].get<double>(), 20.0, 1e-6);  // 2 runs x 10 s, nothing computing: one at a time
  EXPECT_NEAR(sb["eta_s"].get<double>(), 20.0, 1e-6);
  // Two runs computing at once halve it; with none done the time left is unknown.
  const auto c1 = store.queue().claim("w1", 60), c2 = store.queue().claim("w2", 60);
  ASSERT_TRUE(c1 && c2);
  EXPECT_NEAR((*store.catalog().status(b.study_id))["eta_s"].get<double>(), 10.0, 1e-6);
  const SubmitResult fresh =
      store.catalog().submit(plan_of(json{{"base", {{"type", "fake"}, {"specimen", {{"seed", 7}}}}}}));
  EXPECT_TRUE((*store.catalog().status(fresh.study_id))["eta_s"].is_null());
}

// A version-1 store (lease tokens were claim counters) is migrated on open: its runs are claimed with
// random tokens from then on.
TEST(Store, AVersionOneStoreIsMigratedToRandomLeaseTokens) {
  TempDir dir;
  {
    Store store(dir.path, shpb::testing::fake_result_schema());
    store.catalog().submit(plan_of(two_seed_study()));
  }
  {
    Db db(dir.path / "shpb.sqlite");
    db.exec("ALTER TABLE run DROP COLUMN lease_key; PRAGMA user_version=1");
  }
  Store store(dir.path, shpb::testing::fake_result_schema());
  const auto c = store.queue().claim("w", 30);
  ASSERT_TRUE(c);
  EXPECT_TRUE(looks_like_lease_token(c->token)) << c->token;
  EXPECT_TRUE(store.queue().complete(*c, {{"peak_stress_MPa", 1.0}}, ""));
  Db db(dir.path / "shpb.sqlite");
  EXPECT_EQ(db.user_version(), kSchemaVersion);
}
