// The static rig's loading program (platen_rig.hpp PlatenProgram) and the packing cache's single
// genesis (run_scene.cpp), and the threaded pipeline's scratch (World::state_bytes): coarse specimens
// (resolution scale 4-6, a few hundred particles).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <thread>

#include <unistd.h>

#include "solver/dem/bond_kernel.hpp"
#include "solver/io/scene_json.hpp"
#include "solver/run_scene.hpp"
#include "solver/scenes/platen_rig.hpp"
#include "solver/scenes/scene_run.hpp"

using namespace shpb::solver;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

json coarse_brazilian(double scale = 6.0) {
  return {{"type", "static_brazilian"}, {"specimen", {{"resolution_scale", scale}, {"seed", 2}}}};
}

double brazilian_stress(const Scene& s, double force) {
  return 2.0 * force / (std::numbers::pi * s.specimen.diameter * s.specimen.thickness);
}

struct TempFolder {
  fs::path path = fs::temp_directory_path() / ("shpb-perf-" + std::to_string(::getpid()) + "-" +
                                               std::to_string(reinterpret_cast<std::uintptr_t>(this)));
  TempFolder() { fs::create_directories(path); }
  ~TempFolder() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

}  // namespace

TEST(LoadingProgram, KeysAreValidatedAndResolved) {
  json bad = coarse_brazilian();
  bad["loading"] = {{"fast_factor", 0.5}, {"fast_until_broken_percent", 101}};
  const auto errors = validate_scene(bad);
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0].path, "/loading/fast_factor");
  EXPECT_EQ(errors[1].path, "/loading/fast_until_broken_percent");
  const json resolved = resolve_scene(coarse_brazilian());
  EXPECT_EQ(resolved["loading"]["fast_factor"], 1.0);  // the constant speed stays the default
  EXPECT_EQ(resolved["loading"]["fast_until_broken_percent"], 0.0);
  EXPECT_TRUE(validate_scene({{"type", "shpb_brazilian"}, {"bars", {{"fast_factor", 2}}}}).size() == 1u);
}

TEST(LoadingProgram, ConstantSpeedIsNamedInTheResult) {
  const json r = run_scene(coarse_brazilian(), RunOptions{});
  EXPECT_EQ(r["loading_program"], "constant");
  EXPECT_EQ(r["loading_fast_factor"], 1.0);
  EXPECT_TRUE(r["loading_switch_time_s"].is_null());
  EXPECT_GT(r["peak_stress_MPa"].get<double>(), 1.0);
}

TEST(LoadingProgram, FastPhaseEndsAtTheFirstBreakAndKeepsTheSampleSpacing) {
  std::vector<InputError> errors;
  json j = coarse_brazilian();
  j["loading"] = {{"fast_factor", 4.0}};
  const Scene s = effective(parse_scene(j, errors));
  ASSERT_TRUE(errors.empty());
  World world = scene_world(s, scene_genesis(s));
  PlatenSetup setup{0, false, &brazilian_stress, platen_program(s)};
  ASSERT_EQ(setup.program.fast_factor, 4.0);
  EXPECT_STREQ(setup.program.name(), "fast_elastic");
  RunRecord rec;
  double switched = -1.0;
  const StaticCurve c = run_platens(s, world, setup, rec, &switched);
  ASSERT_GT(switched, 0.0);
  ASSERT_GT(c.time.size(), 20u);
  std::size_t k = 0;  // the first sample after the switch
  while (k < c.time.size() && c.time[k] <= switched) ++k;
  ASSERT_GT(k, 5u);
  ASSERT_LT(k + 5, c.time.size());
  for (std::size_t i = 0; i < k; ++i) EXPECT_EQ(c.broken_bonds[i], 0.0) << i;  // elastic while fast
  EXPECT_GT(c.broken_bonds[k], 0.0);
  // Both platens close at 4 v before the switch and at v after it (v = loading.platen_speed).
  const double v = s.loading.platen_speed;
  const auto rate = [&](std::size_t a, std::size_t b) {
    return (c.displacement[b] - c.displacement[a]) / (c.time[b] - c.time[a]);
  };
  EXPECT_NEAR(rate(0, k - 2), 8.0 * v, 1e-9 * v);
  EXPECT_NEAR(rate(k + 1, c.time.size() - 1), 2.0 * v, 1e-9 * v);
  // Samples every 5 steps at 4 v, every 20 at v: the same displacement between samples.
  const double fast_gap = c.displacement[2] - c.displacement[1];
  const double slow_gap = c.displacement[k + 2] - c.displacement[k + 1];
  EXPECT_NEAR(fast_gap, slow_gap, 1e-9 * slow_gap);
}

TEST(PackingCache, TwoRunsOfOnePackingMakeItOnce) {
  TempFolder cache;
  RunOptions o;
  o.packing_cache = cache.path;
  json scene = coarse_brazilian(5.0);
  scene["loading"] = {{"max_strain", 0.0005}};  // the packing is what is tested: a short loading
  json a, b;
  std::thread ta([&] { a = run_scene(scene, o); });
  std::thread tb([&] { b = run_scene(scene, o); });
  ta.join();
  tb.join();
  // One made the packing; the other waited on its lock and loaded it.
  EXPECT_NE(a["packing"]["cached"].get<bool>(), b["packing"]["cached"].get<bool>());
  EXPECT_EQ(a["peak_stress_MPa"], b["peak_stress_MPa"]);
  EXPECT_EQ(a["steps"], b["steps"]);
  int h5 = 0;
  for (const auto& e : fs::directory_iterator(cache.path)) h5 += e.path().extension() == ".h5";
  EXPECT_EQ(h5, 1);
}

TEST(WorldMemory, TwoThreadScratchIsTwoBlocksAndTheBordersNotOneEntryPerBond) {
  if (!threads_available()) GTEST_SKIP() << "built without SHPB_THREADS";
  std::vector<InputError> errors;
  const Scene s = effective(parse_scene(coarse_brazilian(4.0), errors));
  ASSERT_TRUE(errors.empty());
  const Packing packing = scene_genesis(s);
  std::size_t bytes[2] = {0, 0};
  std::size_t bonds = 0;
  for (int threads : {1, 2}) {
    World w = scene_world(s, packing);
    w.params.threads = threads;
    w.start();
    w.params.dt = choose_time_step(w, 0.8, 0.0).chosen_s;
    for (int k = 0; k < 3; ++k) w.step();
    bytes[threads - 1] = w.state_bytes();
    bonds = w.bonds.size();
  }
  ASSERT_GT(bonds, 20u * 128u);
  // The state holds at least the particle arrays and the bond records.
  EXPECT_GT(bytes[0], bonds * sizeof(Contact));
  // Two threads add a scratch record each (BondScratch) and the segments' borders: a force and a
  // torque (JSideForce) for each bond or contact that reaches into a later segment (on this small
  // specimen a larger share than at the paper's size), well below one per bond: at most a third.
  const std::size_t borders = bytes[1] - std::min(bytes[1], bytes[0] + 2 * sizeof(BondScratch));
  EXPECT_LE(borders, bonds * sizeof(JSideForce) / 3) << borders << " bytes of borders for " << bonds << " bonds";
}
