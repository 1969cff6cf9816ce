// The coordinator loop (runner/pool) against a fake spawner: capacity, replacement, restart budget.
#include <gtest/gtest.h>

#include <deque>

#include "runner/pool.hpp"

using namespace shpb::runner;

namespace {

// Workers "exit" with the codes queued in `exits`, one per wait_any call.
struct FakeSpawner : WorkerSpawner {
  int alive = 0, max_alive = 0, spawned = 0, stopped = 0;
  std::deque<int> exits;
  int spawn() override {
    ++alive;
    ++spawned;
    max_alive = std::max(max_alive, alive);
    return spawned;
  }
  std::optional<std::pair<int, int>> wait_any(double) override {
    if (alive == 0 || exits.empty()) return std::nullopt;
    --alive;
    const int code = exits.front();
    exits.pop_front();
    return std::make_pair(spawned, code);
  }
  void stop_all() override {
    ++stopped;
    exits.assign(static_cast<size_t>(alive), 0);
  }
};

}  // namespace

TEST(Pool, KeepsCapacityReplacesDeadWorkersAndStopsThemWhenDone) {
  FakeSpawner s;
  s.exits = {137, 1};
  int ticks = 0;
  const PoolReport r = run_pool(
      s, 3, [&] { return ticks < 5; }, [&] { ++ticks; }, 0.0);
  EXPECT_EQ(s.max_alive, 3);
  EXPECT_EQ(r.spawned, 5);  // 3 + the 2 replacements
  EXPECT_EQ(r.exited_nonzero, 2);
  EXPECT_EQ(s.stopped, 1);
  EXPECT_EQ(s.alive, 0);
  EXPECT_FALSE(r.gave_up);
}

TEST(Pool, GivesUpWhenWorkersKeepDying) {
  FakeSpawner s;
  s.exits = std::deque<int>(100, 1);
  const PoolReport r = run_pool(
      s, 2, [] { return true; }, {}, 0.0, 4);
  EXPECT_TRUE(r.gave_up);
  EXPECT_EQ(r.spawned, 6);
}
