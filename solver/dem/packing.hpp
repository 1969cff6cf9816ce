// Specimen genesis (docs/model.md): fill a cylinder (or disk: the same shape, thickness = length)
// with spheres of uniform random radius, compact them isotropically and frictionlessly under the
// genesis pressure by radius expansion, then bond every pair in contact and store its overlap as
// delta0, so the bonded specimen starts free of force.
//
// Geometry and units: SI; the cylinder's axis is z, centred at the origin, z in [-t/2, t/2].
// Determinism: the same spec gives the same packing bit for bit (one mt19937_64 stream from the
// seed, no unordered containers, single-threaded).
//
// Radius expansion multiplies every radius by a common scale s until the wall pressure reaches the
// genesis pressure. The particle count is chosen so that s ends near 1; when the first pass ends
// further than `scale_tolerance` from 1 the count is corrected by s^3 and the packing is made once
// more, so the final radii lie in [s r_min, s r_max] with |s - 1| reported.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "solver/dem/specimen.hpp"
#include "solver/dem/world.hpp"

namespace shpb::solver {

struct Packing {
  std::vector<Vec3> x;
  std::vector<double> radius;
};

struct PackingStats {
  std::size_t particles = 0;
  std::size_t bonds = 0;
  double porosity = 0.0;      // void fraction of the nominal cylinder (lattice sampling)
  double coordination = 0.0;  // 2 bonds / particles
  std::uint64_t seed = 0;
  double wall_s = 0.0;
  double radius_scale = 1.0;  // s: final radii = s * drawn radii
  double pressure = 0.0;      // wall pressure reached (Pa)
  std::int64_t steps = 0;     // genesis steps, all passes
  int passes = 0;
};

// The preset of the paper (Table 2): radii 0.15-0.225 mm, 12.7 x 12.7 mm, 2700 kg/m^3, 4.28 GPa.
SpecimenSpec paper_specimen();

// `kn` (N/m) is the stiffness of the contacts and walls while compacting: the contact law's kn, so
// the packing is made with the springs it is run with (a scene's comes from scene.hpp genesis_kn).
Packing generate_packing(const SpecimenSpec& spec, double kn, PackingStats* stats = nullptr);

// Table 2's kn (N/m): the genesis stiffness of the paper's own micro-parameters (tests, bench).
constexpr double kTable2Kn = 10.4e6;

// A world holding the packing's particles with every pair closer than gap_tolerance * mean radius
// bonded (delta0 = the pair's overlap), nothing else set: the caller sets params and walls.
World bonded_world(const Packing& packing, const SpecimenSpec& spec, const WorldParams& params);

// Statistics of a bonded world: porosity inside the specimen cylinder, coordination, bond count.
// The world's particles must lie in the packing's frame (cylinder axis z, centred at the origin).
void measure_packing(const World& world, const SpecimenSpec& spec, PackingStats& stats);
// The same, the porosity from the packing itself: for a world whose specimen was turned onto the
// bars' axis (scene_world), where the lattice of the nominal cylinder would miss it.
void measure_packing(const Packing& packing, const World& world, const SpecimenSpec& spec, PackingStats& stats);

// Its files (plain text and HDF5): solver/io/packing_file.hpp.

}  // namespace shpb::solver
