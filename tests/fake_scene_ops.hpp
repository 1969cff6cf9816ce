// tests/fake_scene_ops: a stand-in solver for the service tests. It understands only
//   {"type": "fake", "wave": {"preset"}, "contact": {"beta_n", "beta_s"}, "specimen": {"seed",
//    "resolution_scale"}, "fake": {"sleep_s", "strength", "crash", "hang", "nan", "no_strength", "throw",
//    "h5", "file"}}
// and its static reference {"type": "fake_static", "specimen": {"seed"}, "fake": {...}} (one per seed).
// Its strength is strength x (1 + beta_n / 1e6 / (1 + 0.12 (4 - resolution_scale))) (DIF 2 (1 + beta_n
// / 1e6) without a scale or at scale 4), so a fit's answer and its scale dependence are known.
// compute() appends "run_id token attempt pid" to $SHPB_FAKE_LOG (O_APPEND, one write per line) so tests
// can count executions, sleeps, then aborts / hangs / returns NaN / leaves its strength out / throws as
// asked, and writes run.h5 containing "token TOKEN". plan() reads "fake.file" (relative to the
// policy's base folder, if files are allowed) into "fake.file_text", so a run's hash covers that file's
// content like a wave CSV's.
#pragma once

#include <gtest/gtest.h>

#include "runner/scene_ops.hpp"
#include "runner/study.hpp"

namespace shpb::testing {

runner::SceneOps fake_scene_ops();
// The result keys fake_scene_ops().compute writes (the same names as the real solver's).
runner::ResultSchema fake_result_schema();

// The plan of a study over the fake solver (a test failure, and an empty plan, when it is invalid).
inline runner::StudyPlan plan_of(const nlohmann::json& spec) {
  auto p = runner::plan_study(spec, fake_scene_ops());
  EXPECT_TRUE(p.plan);
  return p.plan ? *p.plan : runner::StudyPlan{};
}

}  // namespace shpb::testing
