// Running a scene: the packing and the bonded world of its specimen, the run of its kind
// (scene_kind.hpp) and the record result.json and run.h5 are made of (docs/model.md). The
// rigs (platen_rig.hpp, bar_rig.hpp) and the kinds (kinds/*.cpp) share the helpers here.
#pragma once

#include <chrono>
#include <cstdint>
#include <vector>

#include "solver/dem/packing.hpp"
#include "solver/scenes/scene.hpp"
#include "solver/dem/timestep.hpp"
#include "solver/dem/world.hpp"

namespace shpb::solver {

struct Snapshot {
  double time = 0.0;
  std::vector<double> x, v, radius;  // N x 3, N x 3, N
  std::vector<double> broken;        // positions of broken bonds so far, M x 3
};

// What every kind reports, and what its own run adds (`fields`, `datasets`).
struct RunRecord {
  Scene scene;
  PackingStats packing;
  TimeStepEstimate dt;
  std::int64_t steps = 0;
  double wall_s = 0.0;
  double energy_error = 0.0;
  std::size_t contacts = 0, bonds = 0;
  std::int64_t broken_tension = 0, broken_shear = 0, exponent_bounded = 0, particles_lost = 0;
  std::vector<BreakEvent> cracks;
  std::vector<Snapshot> snapshots;
  StepProfile profile;
  PassAlternation alternate;  // the world's measurement, if it was asked for one (profile has its times)

  std::vector<ResultField> fields;  // the kind's result.json fields
  std::vector<Dataset> datasets;    // the kind's run.h5 datasets, in writing order
  double strength = 0.0;            // (Pa) the DIF numerator of a kind with a static reference
};

// The packing of an effective scene: its specimen compacted with genesis_kn(scene).
Packing scene_genesis(const Scene& scene, PackingStats* stats = nullptr);

// The bonded world of a scene's packing, oriented for its kind (axis_along_x: cylinder axis z -> x).
World scene_world(const Scene& scene, const Packing& packing);

// The kind's run: scene.kind->run on the world.
RunRecord run_kind(const Scene& scene, World world, const RunContext& context = {});

// Average stress tensor (tension > 0, Pa) from the contacts whose contact point lies within
// `radius` of the z axis through `center`, over the cylinder volume pi radius^2 thickness.
Eigen::Matrix3d contact_stress(const World& world, const Vec3& center, double radius, double thickness);

// --- for the rigs and the kinds ---
using RunClock = std::chrono::steady_clock;
// The world's counters and events into the record; wall_s since t0.
void finish_record(RunRecord& rec, const World& world, RunClock::time_point t0);
void take_snapshot(RunRecord& rec, const World& world);
void add_field(RunRecord& rec, std::string name, ResultValue value);
void add_dataset(RunRecord& rec, std::string path, std::vector<double> values, std::string units,
                 std::size_t columns = 1);

}  // namespace shpb::solver
