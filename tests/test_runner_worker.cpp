// The worker loop over a queue that is not SQLite: an in-memory RunQueue (the shape an HTTP client of
// `shpb serve` has) drives run_worker, which claims, computes in a child, heartbeats and completes or
// fails through the interface only.
#include <gtest/gtest.h>

#include <deque>
#include <sstream>

#include "runner/run_queue.hpp"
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
