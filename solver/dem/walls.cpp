// Particle-wall contact forces and energies (see walls.hpp).
#include "solver/dem/walls.hpp"

#include <cmath>

#include "solver/laws/contact_law.hpp"

namespace shpb::solver {

double apply_plane_wall(PlaneWall& w, Particles& p, double dt, bool rotation, const WallReach* reach) {
  const Vec3 previous = w.force;
  double lost = 0.0;
  w.force.setZero();
  w.touching = 0;
  const bool friction = w.mu > 0.0 && w.ks > 0.0;
  if (friction && w.shear.size() != p.size()) w.shear.assign(p.size(), Vec3::Zero());
  // Returns the overlap (<= 0: no contact).
  auto visit = [&](std::size_t i) {
    const double overlap = p.wall_radius[i] - (p.x[i] - w.point).dot(w.normal);
    if (overlap <= 0.0) {
      if (friction && w.shear[i].squaredNorm() > 0.0) {
        lost += 0.5 * w.shear[i].squaredNorm() / w.ks;
        w.shear[i].setZero();
      }
      return overlap;
    }
    ++w.touching;
    const double fn = w.kn * overlap;
    Vec3 force = fn * w.normal;
    if (friction) {
      const double arm = p.wall_radius[i] - 0.5 * overlap;
      Vec3 vc = p.v[i] - w.velocity;
      if (rotation) vc += p.omega[i].cross(-arm * w.normal);
      const Vec3 vt = vc - vc.dot(w.normal) * w.normal;
      Vec3& fs = w.shear[i];
      fs = rotate_into_plane(fs, w.normal);
      const Vec3 fs_rot = fs;
      fs -= w.ks * dt * vt;
      const double limit = w.mu * fn, mag2 = fs.squaredNorm();
      if (mag2 > limit * limit) lost += coulomb_slip(fs, fs_rot, limit, mag2, w.ks);
      force += fs;
      if (rotation) p.torque[i] += (-arm * w.normal).cross(fs);
    }
    p.f[i] += force;
    w.force -= force;
    return overlap;
  };
  const double offset = w.point.dot(w.normal);
  const bool listed = reach && reach->skin > 0.0 && w.near_builds == reach->builds && w.near_builds >= 1 &&
                      w.near_particles == p.size() && offset - w.near_offset < reach->skin;
  if (listed) {
    for (const std::int32_t i : w.near) visit(static_cast<std::size_t>(i));
  } else {
    w.near.clear();
    const double reach_out = reach ? -3.0 * reach->skin : 0.0;
    for (std::size_t i = 0; i < p.size(); ++i)
      if (visit(i) > reach_out) w.near.push_back(static_cast<std::int32_t>(i));
    w.near_builds = reach && reach->skin > 0.0 ? reach->builds : -1;
    w.near_particles = p.size();
    w.near_offset = offset;
  }
  // Work of the wall on the particles: -(force on the wall) . v_wall, trapezoidal over the step.
  w.work += -0.5 * (previous + w.force).dot(w.velocity) * dt;
  return lost;
}

double plane_wall_energy(const PlaneWall& w, const Particles& p) {
  double e = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double overlap = p.wall_radius[i] - (p.x[i] - w.point).dot(w.normal);
    if (overlap > 0.0) e += 0.5 * w.kn * overlap * overlap;
    if (!w.shear.empty() && w.ks > 0.0) e += 0.5 * w.shear[i].squaredNorm() / w.ks;
  }
  return e;
}

void apply_cylinder_wall(CylinderWall& c, Particles& p) {
  c.radial_force = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    Vec3 radial = p.x[i] - c.center;
    radial.z() = 0.0;
    const double rho = radial.norm();
    const double overlap = rho + p.radius[i] - c.radius;
    if (overlap <= 0.0 || rho == 0.0) continue;
    const double fn = c.kn * overlap;
    p.f[i] -= (fn / rho) * radial;
    c.radial_force += fn;
  }
}

double cylinder_wall_energy(const CylinderWall& c, const Particles& p) {
  double e = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    Vec3 radial = p.x[i] - c.center;
    radial.z() = 0.0;
    const double overlap = radial.norm() + p.radius[i] - c.radius;
    if (overlap > 0.0) e += 0.5 * c.kn * overlap * overlap;
  }
  return e;
}

}  // namespace shpb::solver
