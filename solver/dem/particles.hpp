// Particle state as structure-of-arrays (LAMMPS style: x, v, f, omega, torque as separate arrays),
// referred to by index. Spheres: mass m = rho 4/3 pi r^3, moment of inertia I = 2/5 m r^2.
//
// Units: SI (m, m/s, N, rad/s, N m, kg). Invariants: all arrays have size(); inv_mass and inv_inertia
// are 0 for a fixed particle (never used by the scenes, kept for tests that pin a particle).
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace shpb::solver {

using Vec3 = Eigen::Vector3d;

struct Particles {
  std::vector<Vec3> x;         // position (m)
  std::vector<Vec3> v;         // velocity (m/s), at the same time as x after a full step
  std::vector<Vec3> omega;     // angular velocity (rad/s)
  std::vector<Vec3> f;         // force of the current step (N)
  std::vector<Vec3> torque;    // torque of the current step (N m)
  std::vector<double> radius;  // (m)
  // Radius seen by plane walls (m): the radius less the particle's protrusion beyond the nominal
  // specimen surface left by genesis, so the specimen's ends and rim are flat, like ground rock
  // faces, and a platen meets every surface particle at once (see packing.cpp).
  std::vector<double> wall_radius;
  std::vector<double> mass;  // (kg)
  std::vector<double> inv_mass;
  std::vector<double> inv_inertia;

  std::size_t size() const { return x.size(); }

  void add(const Vec3& position, double r, double density) {
    constexpr double kPi = 3.14159265358979323846;
    const double m = density * 4.0 / 3.0 * kPi * r * r * r;
    x.push_back(position);
    v.push_back(Vec3::Zero());
    omega.push_back(Vec3::Zero());
    f.push_back(Vec3::Zero());
    torque.push_back(Vec3::Zero());
    radius.push_back(r);
    wall_radius.push_back(r);
    mass.push_back(m);
    inv_mass.push_back(1.0 / m);
    inv_inertia.push_back(1.0 / (0.4 * m * r * r));
  }

  // Recompute mass and inertia after radii changed (specimen genesis grows radii).
  void update_mass(double density) {
    constexpr double kPi = 3.14159265358979323846;
    for (std::size_t i = 0; i < size(); ++i) {
      const double r = radius[i];
      mass[i] = density * 4.0 / 3.0 * kPi * r * r * r;
      inv_mass[i] = 1.0 / mass[i];
      inv_inertia[i] = 1.0 / (0.4 * mass[i] * r * r);
    }
  }

  double max_radius() const {
    double r = 0.0;
    for (double ri : radius) r = ri > r ? ri : r;
    return r;
  }
};

}  // namespace shpb::solver
