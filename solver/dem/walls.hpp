// Rigid walls: planar walls/platens with a prescribed velocity and a force read-out, and the
// frictionless cylinder that confines a specimen during genesis. Particle-wall contacts are unbonded
// linear springs (kn, ks) with Coulomb friction mu; a wall's shear history is kept per particle.
//
// Units: SI. A plane's `normal` points into the region the particles occupy; `force` is the total
// force the particles exert on the wall in the last step (N), `work` the work the wall has done on
// the particles so far (J).
#pragma once

#include <cstdint>
#include <vector>

#include "solver/dem/particles.hpp"

namespace shpb::solver {

struct PlaneWall {
  Vec3 point = Vec3::Zero();
  Vec3 normal = Vec3::UnitZ();
  Vec3 velocity = Vec3::Zero();
  double kn = 0.0;
  double ks = 0.0;
  double mu = 0.0;

  Vec3 force = Vec3::Zero();
  double work = 0.0;
  int touching = 0;         // particles in contact in the last step
  std::vector<Vec3> shear;  // per-particle shear force history (lazy, size 0 until friction)

  // The particles that can touch the wall until this list must be made again (apply_plane_wall
  // with a WallReach): those within three skins of it when it was made, in particle order.
  std::vector<std::int32_t> near;
  std::int64_t near_builds = -1;  // the neighbour-list epoch it was made in (-1: none)
  std::size_t near_particles = 0;
  double near_offset = 0.0;  // point . normal then
};

// What lets apply_plane_wall visit the particles near a wall only: the particles' neighbour-list
// epoch (World::neighbour_builds) and skin. Within one epoch every particle stays within skin / 2
// of where it was at the build (VerletTracker), so one that was three skins from the wall when the
// near list was made cannot touch it while the wall has advanced less than one skin towards the
// particles since, nor while the radii grow by the quarter skin genesis allows between invalidations
// (World::invalidate_neighbours drops the lists): the list holds until the next build or that
// advance. Exact: the particles left out are those for which the full loop would add nothing (no
// force, no shear history to clear).
struct WallReach {
  std::int64_t builds = -1;
  double skin = 0.0;
};

// Inner surface of a cylinder of radius `radius` about the axis through `center` along z, capped by
// no planes (caps are PlaneWalls). Frictionless: used only for isotropic genesis compaction.
struct CylinderWall {
  Vec3 center = Vec3::Zero();
  double radius = 0.0;
  double kn = 0.0;
  double radial_force = 0.0;  // sum of the outward radial forces of the particles (N)
};

// Adds the forces of plane wall `w` on the particles (and torques when `rotation`), sets w.force,
// w.touching and advances w.work by the trapezoidal work of the step. Returns the spring energy lost
// to Coulomb slip (J).
// With `reach`, only the particles of w.near (made again when it no longer holds).
// A plane wall's whole state, for the state streams of World and SplitBars (dem/state_stream.hpp:
// Stream a StateWriter with a const wall, or a StateReader): geometry, springs, force and work, the
// shear history and the near list.
template <class Stream, class Wall>
void wall_state_fields(Stream& s, Wall& w) {
  s.io(w.point);
  s.io(w.normal);
  s.io(w.velocity);
  s.io(w.kn);
  s.io(w.ks);
  s.io(w.mu);
  s.io(w.force);
  s.io(w.work);
  s.io(w.touching);
  s.io(w.shear);
  s.io(w.near);
  s.io(w.near_builds);
  s.io(w.near_particles);
  s.io(w.near_offset);
}

double apply_plane_wall(PlaneWall& w, Particles& p, double dt, bool rotation, const WallReach* reach = nullptr);
double plane_wall_energy(const PlaneWall& w, const Particles& p);

// Radial confinement of the cylinder; returns nothing lost (frictionless).
void apply_cylinder_wall(CylinderWall& c, Particles& p);
double cylinder_wall_energy(const CylinderWall& c, const Particles& p);

}  // namespace shpb::solver
