// tests/fit_test_util: what the fit tests share (test_fit.cpp, test_fit_records.cpp): a synthetic
// noisy DIF law, a fit file over the fake solver, and a fit's studies evaluated in-process by the
// real solver (no store).
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "api/service_cli.hpp"
#include "runner/reports.hpp"
#include "runner/study.hpp"
#include "solver/io/result_keys.hpp"
#include "tests/service_test_util.hpp"

namespace shpb::testing::fit_test {

using nlohmann::json;

// A synthetic DIF law: DIF = 1.2 + 6e-6 beta' (x a seed's own +-5 % "cascade" factor).
inline double seed_factor(int seed) { return 1.0 + 0.05 * std::sin(1.7 * seed + 0.3); }
inline double synthetic_dif(double beta, int seed) { return (1.2 + 6e-6 * beta) * seed_factor(seed); }

// A fit file over the fake solver: these targets on these seeds.
// The closed loops' specimen: the Brazilian disk of the worked examples at resolution scale 4.5
// (608 particles), seed 1 unless `seed` is null.
inline json small_specimen(const json& seed = 1) {
  json s = {{"diameter_mm", 12.7},
            {"thickness_mm", 12.7},
            {"radius_min_mm", 0.15},
            {"radius_max_mm", 0.225},
            {"resolution_scale", 4.5}};
  if (!seed.is_null()) s["seed"] = seed;
  return s;
}

inline json fit_file(const json& targets, const json& seeds) {
  return {{"name", "synthetic"},
          {"base", {{"type", "fake"}}},
          {"targets", targets},
          {"seeds", seeds},
          {"max_iterations", 12}};
}

// A fit's studies evaluated in-process by the real solver (no store): statics once per packing
// (none where `statics` is off: strength targets need none), every run in its own folder.
struct SolverInProcess {
  runner::SceneOps ops = api::solver_scene_ops();
  TempDir dir;
  bool statics = true;
  std::map<std::string, double> static_strength;  // hash -> strength
  int computed = 0, runs = 0;
  SolverInProcess() { ops.policy.files_allowed = true; }  // record targets name their record
  std::pair<int64_t, std::vector<runner::TableRow>> operator()(const json& study) {
    namespace K = solver::result_keys;
    const auto p = runner::plan_study(study, ops);
    EXPECT_TRUE(p.plan) << (p.errors.empty() ? "" : p.errors[0].path + ": " + p.errors[0].message);
    if (!p.plan) return {0, {}};
    runner::ComputeContext ctx;
    ctx.packing_cache = dir.path / "packings";
    std::vector<runner::TableRow> rows;
    for (const auto& r : p.plan->runs) {
      const auto& st = p.plan->statics[r.static_index];
      if (statics && !static_strength.count(st.hash)) {
        ctx.out_dir = dir.path / ("s" + std::to_string(++computed));
        fs::create_directories(ctx.out_dir);
        static_strength[st.hash] = ops.compute(st.scene, ctx)[K::kPeakStress].get<double>();
      }
      ctx.out_dir = dir.path / ("r" + std::to_string(++computed));
      fs::create_directories(ctx.out_dir);
      ctx.static_strength_MPa = statics ? static_strength[st.hash] : NAN;
      const json res = ops.compute(r.scene, ctx);
      ++runs;
      runner::TableRow t;
      t.state = "done";
      t.labels = r.labels;
      if (statics) t.static_strength_MPa = static_strength[st.hash];
      t.dynamic_strength_MPa = res[K::kDynamicStrength].get<double>();
      t.strain_rate_2 = res[K::kStrainRate2].get<double>();
      t.dif_lower_bound = res.value(K::kDifIsLowerBound, false);
      if (res.contains(K::kRecordTransmittedRms))
        t.record_transmitted_rms = res[K::kRecordTransmittedRms].get<double>();
      rows.push_back(t);
    }
    return {computed, rows};
  }
};

}  // namespace shpb::testing::fit_test
