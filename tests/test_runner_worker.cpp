// The worker loop over a queue that is not SQLite: an in-memory RunQueue (the shape an HTTP client of
// `shpb serve` has) drives run_worker, which claims, computes in a child, heartbeats and completes or
// fails through the interface only.
#include <gtest/gtest.h>

#include <deque>
#include <sstream>

#include "runner/run_queue.hpp"
#include "runner/store.hpp"
#include "runner/worker.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"

using nlohmann::json;
using namespace shpb::runner;
using shpb::testing::TempDir;

namespace {

class MemoryQueue : public RunQueue {
 public:
  std::deque<Claim> queued;
  std::vector<std::pair<json, std::string>> completed;  // result, the HDF5 file's content
  std::vector<std::pair<std::string, std::optional<int>>> failed;
  int heartbeats = 0;

  std::optional<Claim> claim(const std::string&, double lease_s) override {
    if (queued.empty()) return std::nullopt;
    Claim c = queued.front();
    queued.pop_front();
    c.queued_after = static_cast<int64_t>(queued.size());
    c.token = "t" + std::to_string(++tokens_);
    c.attempt = 1;
    c.lease_s = lease_s;
    running_ = c.token;
    return c;
  }
  bool heartbeat(const Claim& c, double) override {
    ++heartbeats;
    return c.token == running_;
  }
  bool complete(const Claim& c, const json& result, const std::filesystem::path& h5) override {
    if (c.token != running_) return false;
    completed.emplace_back(result, shpb::testing::slurp(h5));
    running_.clear();
    return true;
  }
  bool fail(const Claim& c, const std::string& error, std::optional<int> exit_status) override {
    if (c.token != running_) return false;
    failed.emplace_back(error, exit_status);
    running_.clear();
    return true;
  }
  bool release(const Claim&) override {
    running_.clear();
    return true;
  }
  bool has_unfinished() override { return !queued.empty() || !running_.empty(); }

 private:
  int64_t tokens_ = 0;
  std::string running_;
};

Claim fake_run(int64_t id, const json& fake) {
  const auto ops = shpb::testing::fake_scene_ops();
  Claim c;
  c.run_id = id;
  c.hash = "h";
  c.hash += std::to_string(id);
  c.scene = ops.plan({{"type", "fake"}, {"fake", fake}}, ops.policy).resolved;
  c.timeout_s = 5;
  c.static_strength_MPa = 10;
  c.kind = RunKind::dynamic;
  return c;
}

}  // namespace

TEST(Worker, RunsAndRecordsThroughAnyRunQueue) {
  TempDir dir;
  MemoryQueue q;
  q.queued = {fake_run(1, {{"sleep_s", 0.3}}), fake_run(2, {{"throw", true}})};
  WorkerOptions o;
  o.lease_s = 0.3;  // heartbeat every 0.1 s
  o.poll_s = 0.01;
  o.exit_when_idle = true;
  std::ostringstream log;
  EXPECT_EQ(run_worker(q, DataDir(dir.path), shpb::testing::fake_scene_ops(), o, log), 0);
  ASSERT_EQ(q.completed.size(), 1u);
  EXPECT_EQ(q.completed[0].first["dynamic_strength_MPa"], 20.0);
  EXPECT_EQ(q.completed[0].second, "token t1\n");  // the attempt's run.h5, handed to the queue
  ASSERT_EQ(q.failed.size(), 1u);
  EXPECT_EQ(q.failed[0].first, "fake solver failure");
  EXPECT_EQ(q.failed[0].second, 3);
  EXPECT_GE(q.heartbeats, 1);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path / "tmp"));  // attempt folders are removed
}

// A result the result schema refuses (a solver that wrote a string for a number) is a failed attempt
// naming the field, never a completed run.
TEST(Worker, AResultOutsideTheSchemaIsAFailedAttempt) {
  TempDir dir;
  MemoryQueue q;
  q.queued = {fake_run(1, json::object())};
  auto ops = shpb::testing::fake_scene_ops();
  ops.compute = [](const json&, const shpb::runner::ComputeContext& ctx) {
    std::ofstream(ctx.out_dir / "run.h5") << "x\n";
    return json{{"dynamic_strength_MPa", "NaN"}, {"equilibrium_ok", "yes"}, {"wall_s", 0.1}};
  };
  WorkerOptions o;
  o.poll_s = 0.01;
  o.exit_when_idle = true;
  std::ostringstream log;
  EXPECT_EQ(run_worker(q, DataDir(dir.path), ops, o, log), 0);
  EXPECT_TRUE(q.completed.empty());
  ASSERT_EQ(q.failed.size(), 1u);
  EXPECT_EQ(q.failed[0].first,
            "result refused: dynamic_strength_MPa: expected a finite number of MPa >= 0, got string \"NaN\"; "
            "equilibrium_ok: expected true or false, got string \"yes\"");
}

// A dynamic run whose solver left its strength out (the fake's "no_strength") fails its attempt naming
// the key, through the store's own queue (the kind is the store's run.kind): never done with an empty
// DIF cell. The static reference of the same study still completes; the store's complete refuses such a
// result itself too, and one with the strength is taken.
TEST(Worker, ADynamicRunWithoutItsStrengthIsAFailedAttemptNamingTheKey) {
  TempDir dir;
  Store store(dir.path, shpb::testing::fake_result_schema());
  const json study = {{"base", {{"type", "fake"}, {"fake", {{"no_strength", true}}}}}, {"max_attempts", 1}};
  const int64_t id = store.catalog().submit(shpb::testing::plan_of(study)).study_id;
  WorkerOptions o;
  o.poll_s = 0.01;
  o.exit_when_idle = true;
  std::ostringstream log;
  EXPECT_EQ(run_worker(store.queue(), DataDir(dir.path), shpb::testing::fake_scene_ops(), o, log), 0);
  const auto rows = store.reports().table_rows(id);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].state, "failed");
  EXPECT_EQ(rows[0].error,
            "attempt 1: result refused: dynamic_strength_MPa: missing: a dynamic run must report a finite number of "
            "MPa >= 0 here (its dynamic strength)");
  EXPECT_FALSE(rows[0].dynamic_strength_MPa);
  ASSERT_TRUE(rows[0].static_strength_MPa);  // the reference reported its own
  EXPECT_EQ(*rows[0].static_strength_MPa, 10.0);
  EXPECT_EQ(store.reports().count_runs({"done"}), 1);

  // The store's gate on its own: a second such study's dynamic run, completed directly.
  const json other = {{"base", {{"type", "fake"}, {"specimen", {{"seed", 2}}}}}};
  store.catalog().submit(shpb::testing::plan_of(other));
  auto st = store.queue().claim("t", 10);  // its static reference first
  ASSERT_TRUE(st);
  ASSERT_EQ(st->kind, RunKind::static_test);
  EXPECT_THROW(store.queue().complete(*st, {{"wall_s", 1.0}}, ""), ResultRefused);
  EXPECT_TRUE(store.queue().complete(*st, {{"peak_stress_MPa", 10.0}}, ""));
  auto dyn = store.queue().claim("t", 10);
  ASSERT_TRUE(dyn);
  ASSERT_EQ(dyn->kind, RunKind::dynamic);
  try {
    store.queue().complete(*dyn, {{"peak_stress_MPa", 10.0}}, "");
    ADD_FAILURE() << "a dynamic result without dynamic_strength_MPa was stored";
  } catch (const ResultRefused& e) {
    EXPECT_NE(std::string(e.what()).find("dynamic_strength_MPa: missing"), std::string::npos) << e.what();
  }
  EXPECT_EQ(store.reports().run_state(dyn->run_id), "running");  // the lease stays with its holder
  EXPECT_TRUE(store.queue().heartbeat(*dyn, 10));
  EXPECT_TRUE(store.queue().complete(*dyn, {{"dynamic_strength_MPa", 21.0}}, ""));
  EXPECT_EQ(store.reports().run_state(dyn->run_id), "done");
}

// The run claimed when nothing else is queued takes the tail threads and every other run one thread:
// the workers fill the cores until the queue runs dry, then the last run takes the cores they leave.
// A queue that does not say how many runs are left (-1) gets one thread.
TEST(Worker, TheRunClaimedWithNothingElseQueuedTakesTheTailThreads) {
  WorkerOptions o;
  o.poll_s = 0.01;
  o.exit_when_idle = true;
  o.tail_threads = 3;
  Claim c;
  for (const auto& [left, threads] : {std::pair{0, 3}, std::pair{1, 1}, std::pair{5, 1}, std::pair{-1, 1}}) {
    c.queued_after = left;
    EXPECT_EQ(run_threads(c, o), threads) << left << " runs left";
  }
  o.tail_threads = 0;
  c.queued_after = 0;
  EXPECT_EQ(run_threads(c, o), 1);  // never fewer than one

  TempDir dir;
  MemoryQueue q;
  q.queued = {fake_run(1, json::object()), fake_run(2, json::object()), fake_run(3, json::object())};
  o.tail_threads = 3;
  std::ostringstream log;
  EXPECT_EQ(run_worker(q, shpb::runner::DataDir(dir.path), shpb::testing::fake_scene_ops(), o, log), 0);
  ASSERT_EQ(q.completed.size(), 3u);
  EXPECT_EQ(q.completed[0].first["threads"], 1);
  EXPECT_EQ(q.completed[1].first["threads"], 1);
  EXPECT_EQ(q.completed[2].first["threads"], 3);
}

// The store's queue says how many runs are still queued after each claim: a study of a static
// reference and two dynamic runs gives 2, 1, 0, and a claim of a run that was queued again after an
// attempt failed counts what is queued then.
TEST(Worker, TheStoresClaimCountsTheRunsStillQueued) {
  TempDir dir;
  Store store(dir.path, shpb::testing::fake_result_schema());
  const json study = {{"base", {{"type", "fake"}}}, {"rows", {{{"contact.beta_n", 0}}, {{"contact.beta_n", 5}}}}};
  store.catalog().submit(shpb::testing::plan_of(study));
  std::vector<int64_t> left;
  std::vector<Claim> claims;
  while (auto c = store.queue().claim("test", 30)) {
    left.push_back(c->queued_after);
    claims.push_back(*c);
  }
  EXPECT_EQ(left, (std::vector<int64_t>{2, 1, 0}));
  ASSERT_EQ(claims.size(), 3u);
  ASSERT_TRUE(store.queue().fail(claims[1], "again", std::nullopt));
  const auto again = store.queue().claim("test", 30);
  ASSERT_TRUE(again.has_value());
  EXPECT_EQ(again->run_id, claims[1].run_id);
  EXPECT_EQ(again->queued_after, 0);
}
