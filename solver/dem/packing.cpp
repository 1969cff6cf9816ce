// Specimen genesis by frictionless radius expansion in a rigid cylinder (see packing.hpp).
#include "solver/dem/packing.hpp"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cmath>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

namespace shpb::solver {

namespace {

// Uniform double in [0, 1) from the top 53 bits: the same on every platform, unlike
// std::uniform_real_distribution whose algorithm is implementation-defined.
double unit(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

struct Pass {
  Packing packing;
  double scale = 1.0;
  double pressure = 0.0;
  std::int64_t steps = 0;
};

double sphere_volume(double r) { return 4.0 / 3.0 * std::numbers::pi * r * r * r; }

// One radius-expansion pass with n particles; returns the packing at the genesis pressure.
Pass compact(const SpecimenSpec& spec, double kn, std::size_t n, std::mt19937_64& rng) {
  const double R = 0.5 * spec.diameter, H = spec.thickness;
  const double volume = std::numbers::pi * R * R * H;
  std::vector<double> base(n);
  double solid = 0.0;
  for (auto& r : base) {
    r = spec.radius_min + (spec.radius_max - spec.radius_min) * unit(rng);
    solid += sphere_volume(r);
  }
  // Start loose (solid fraction 0.45) at random positions; overlaps there are small and resolve.
  double scale = std::cbrt(0.45 * volume / solid);

  World world;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = base[i] * scale;
    const double rho = (R - r) * std::sqrt(unit(rng)), phi = 2.0 * std::numbers::pi * unit(rng);
    const double z = (H - 2.0 * r) * (unit(rng) - 0.5);
    // Masses stay those of the final radii: genesis is quasi-static, so the mass only sets the
    // time scale and keeping it fixed keeps the step fixed.
    world.particles.add(Vec3(rho * std::cos(phi), rho * std::sin(phi), z), base[i], spec.density);
    world.particles.radius.back() = world.particles.wall_radius.back() = r;
  }
  world.params.law.kn = kn;
  world.params.damping = 0.7;
  world.params.rotation = false;
  world.params.skin = 0.3 * spec.radius_max;
  world.cylinders.push_back(CylinderWall{Vec3::Zero(), R, kn, 0.0});
  for (double side : {-1.0, 1.0}) {
    PlaneWall cap;
    cap.point = Vec3(0.0, 0.0, side * 0.5 * H);
    cap.normal = Vec3(0.0, 0.0, -side);
    cap.kn = kn;
    world.walls.push_back(cap);
  }
  // A dense frictionless packing has at most ~12 contacts per sphere plus walls: with 14 the
  // Gershgorin bound 2/sqrt(14 * 2 kn / m_min) holds throughout; half of it is the genesis step.
  const double m_min = spec.density * sphere_volume(spec.radius_min);
  world.params.dt = 0.5 * 2.0 / std::sqrt(28.0 * kn / m_min);
  world.start();

  const double lateral_area = 2.0 * std::numbers::pi * R * H, cap_area = std::numbers::pi * R * R;
  const double overlap_measure = 4.0 * spec.genesis_pressure * 0.5 * (spec.radius_min + spec.radius_max) / kn;
  const double fine_gain = std::clamp(0.05 * overlap_measure, 1e-6, 1e-3);
  const double target = spec.genesis_pressure;
  double pressure = 0.0, grown = 0.0;
  int settled = 0;
  const int check_every = 10;
  std::int64_t step = 0;
  for (; step < spec.max_steps; ++step) {
    world.step();
    if (step % check_every != 0) continue;
    const double p_lat = world.cylinders[0].radial_force / lateral_area;
    const double p_ax = 0.5 * (world.walls[0].force.norm() + world.walls[1].force.norm()) / cap_area;
    pressure = (2.0 * p_lat + p_ax) / 3.0;
    const double error = (target - pressure) / target;
    const double ke = world.kinetic_energy(), pe = world.elastic_energy();
    if (std::abs(error) < spec.pressure_tolerance && ke < 1e-4 * pe) {
      if (++settled >= 20) break;
    } else {
      settled = 0;
    }
    // Servo: grow (or shrink) all radii in proportion to the pressure error, at most 0.1 % per
    // check while the packing is loose; near the target at most 5 % of the genesis overlap
    // measure x = 4 sigma_0 r / kn (a radius change of x r moves the pressure by about sigma_0),
    // so stiff springs (tiny overlaps) do not make the servo overshoot.
    const double rate = (pressure < 0.5 * target ? 1e-3 : fine_gain) * std::clamp(error, -1.0, 1.0);
    scale *= 1.0 + rate;
    for (std::size_t i = 0; i < n; ++i) world.particles.radius[i] = world.particles.wall_radius[i] = base[i] * scale;
    grown += std::abs(rate) * spec.radius_max * scale;
    if (grown > 0.25 * world.params.skin) {
      world.invalidate_neighbours();
      grown = 0.0;
    }
  }
  if (step >= spec.max_steps) {
    std::ostringstream msg;
    msg << "genesis did not reach the genesis pressure " << target << " Pa within " << spec.max_steps
        << " steps (reached " << pressure << " Pa)";
    throw std::runtime_error(msg.str());
  }
  Pass pass;
  // Store the spheres in cell order (z, y, x cells of one diameter): neighbours in space are then
  // neighbours in memory, which keeps the contact loop in cache at any specimen size.
  const double cell = 2.0 * spec.radius_max * scale;
  std::vector<std::pair<std::uint64_t, std::size_t>> order(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& p = world.particles.x[i];
    const auto c = [&](double v, double lo) { return static_cast<std::uint64_t>(std::max(0.0, (v - lo) / cell)); };
    order[i] = {(c(p.z(), -H) << 40) | (c(p.y(), -R) << 20) | c(p.x(), -R), i};
  }
  std::sort(order.begin(), order.end());
  for (const auto& [key, i] : order) {
    pass.packing.x.push_back(world.particles.x[i]);
    pass.packing.radius.push_back(world.particles.radius[i]);
  }
  pass.scale = scale;
  pass.pressure = pressure;
  pass.steps = step;
  return pass;
}

}  // namespace

SpecimenSpec paper_specimen() { return SpecimenSpec{}; }

Packing generate_packing(const SpecimenSpec& spec, double kn, PackingStats* stats) {
  const auto t0 = std::chrono::steady_clock::now();
  const double R = 0.5 * spec.diameter;
  const double volume = std::numbers::pi * R * R * spec.thickness;
  const double rm = spec.radius_min, rM = spec.radius_max;
  const double mean_volume = std::numbers::pi * (rM * rM * rM * rM - rm * rm * rm * rm) / (3.0 * (rM - rm));
  // First guess of the compacted solid fraction (sphere volumes over the cylinder, overlaps counted
  // twice) from the genesis overlap measure x = 4 sigma_0 r_mean / kn: 0.64 (random close packing)
  // at x = 0, and 0.99 and 1.22 measured here at x = 0.46 and 0.93; linear between and beyond.
  const double x = 4.0 * spec.genesis_pressure * 0.5 * (rm + rM) / kn;
  const double fraction =
      std::min(1.6, x < 0.46 ? 0.64 + x * (0.99 - 0.64) / 0.46 : 0.99 + (x - 0.46) * (1.22 - 0.99) / 0.47);
  std::size_t n = static_cast<std::size_t>(std::llround(fraction * volume / mean_volume));
  std::mt19937_64 rng(spec.seed);
  Pass pass = compact(spec, kn, n, rng);
  std::int64_t steps = pass.steps;
  int passes = 1;
  if (std::abs(pass.scale - 1.0) > spec.scale_tolerance) {
    n = static_cast<std::size_t>(std::llround(static_cast<double>(n) * std::pow(pass.scale, 3.0)));
    pass = compact(spec, kn, n, rng);
    steps += pass.steps;
    passes = 2;
  }
  if (stats) {
    stats->seed = spec.seed;
    stats->radius_scale = pass.scale;
    stats->pressure = pass.pressure;
    stats->steps = steps;
    stats->passes = passes;
    stats->wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return pass.packing;
}

World bonded_world(const Packing& packing, const SpecimenSpec& spec, const WorldParams& params) {
  World world;
  world.params = params;
  for (std::size_t i = 0; i < packing.x.size(); ++i)
    world.particles.add(packing.x[i], packing.radius[i], params.density);
  double mean_r = 0.0;
  for (double r : packing.radius) mean_r += r;
  mean_r /= static_cast<double>(std::max<std::size_t>(1, packing.radius.size()));
  if (world.params.skin <= 0.0) world.params.skin = 0.2 * world.particles.max_radius();
  // Flat faces: a particle pressed into the genesis walls protrudes beyond the nominal surface by
  // its wall overlap; plane walls see it trimmed back to that surface.
  const double R = 0.5 * spec.diameter, half = 0.5 * spec.thickness;
  Particles& p = world.particles;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double radial = std::hypot(p.x[i].x(), p.x[i].y()) + p.radius[i] - R;
    const double axial = std::abs(p.x[i].z()) + p.radius[i] - half;
    p.wall_radius[i] = p.radius[i] - std::max({0.0, radial, axial});
  }
  world.bond_touching_pairs(spec.gap_tolerance * mean_r);
  return world;
}

// Porosity of the nominal specimen cylinder by sampling a regular lattice of about 2e6 points
// (exact for the union of overlapping spheres, unlike pairwise lens corrections, which fail where
// three or more genesis overlaps meet): the fraction of the points inside the cylinder that lie
// inside no sphere. Each sphere marks the lattice points of its bounding box that it covers, with
// the point test (x_q - point)^2 < r_q^2; the box is one point wider on each side than the sphere,
// so no covered point is missed whatever the rounding.
double lattice_porosity(const Particles& p, const SpecimenSpec& spec) {
  const double R = 0.5 * spec.diameter, H = spec.thickness;
  const double h = std::cbrt(std::numbers::pi * R * R * H / 2e6);
  // Each axis's coordinates summed point by point (c += h), as the lattice is defined.
  const auto axis = [h](double from, double to) {
    std::vector<double> c;
    for (double v = from + 0.5 * h; v < to; v += h) c.push_back(v);
    return c;
  };
  const std::vector<double> xs = axis(-R, R), ys = axis(-R, R), zs = axis(-0.5 * H, 0.5 * H);
  const std::size_t nx = xs.size(), ny = ys.size(), nz = zs.size();
  std::vector<std::uint8_t> covered(nx * ny * nz, 0);
  // The points of `c` within [lo, hi], widened by one on each side: indices [first, last).
  const auto span = [](const std::vector<double>& c, double lo, double hi) {
    const auto first = static_cast<std::size_t>(std::lower_bound(c.begin(), c.end(), lo) - c.begin());
    const auto last = static_cast<std::size_t>(std::upper_bound(c.begin(), c.end(), hi) - c.begin());
    return std::pair<std::size_t, std::size_t>{first > 0 ? first - 1 : 0, std::min(c.size(), last + 1)};
  };
  for (std::size_t q = 0; q < p.size(); ++q) {
    const Vec3& x = p.x[q];
    const double r = p.radius[q], r2 = r * r;
    const auto [x0, x1] = span(xs, x.x() - r, x.x() + r);
    const auto [y0, y1] = span(ys, x.y() - r, x.y() + r);
    const auto [z0, z1] = span(zs, x.z() - r, x.z() + r);
    for (std::size_t k = z0; k < z1; ++k)
      for (std::size_t j = y0; j < y1; ++j) {
        std::uint8_t* row = covered.data() + (k * ny + j) * nx;
        for (std::size_t i = x0; i < x1; ++i)
          if (!row[i] && (x - Vec3(xs[i], ys[j], zs[k])).squaredNorm() < r2) row[i] = 1;
      }
  }
  // The points inside the cylinder: those of the disk's (x, y) points, in every layer.
  std::vector<std::size_t> disk;
  for (std::size_t j = 0; j < ny; ++j)
    for (std::size_t i = 0; i < nx; ++i)
      if (!(xs[i] * xs[i] + ys[j] * ys[j] > R * R)) disk.push_back(j * nx + i);
  const std::size_t inside = disk.size() * nz;
  std::size_t solid = 0;
  for (std::size_t k = 0; k < nz; ++k)
    for (const std::size_t d : disk) solid += covered[k * ny * nx + d];
  return inside ? 1.0 - static_cast<double>(solid) / static_cast<double>(inside) : 0.0;
}

namespace {

void count_packing(const World& world, PackingStats& stats) {
  stats.particles = world.particles.size();
  stats.bonds = world.bonds.size();
  stats.coordination = world.coordination_number();
}

}  // namespace

void measure_packing(const World& world, const SpecimenSpec& spec, PackingStats& stats) {
  count_packing(world, stats);
  stats.porosity = lattice_porosity(world.particles, spec);
}

void measure_packing(const Packing& packing, const World& world, const SpecimenSpec& spec, PackingStats& stats) {
  count_packing(world, stats);
  Particles p;
  p.x = packing.x;
  p.radius = packing.radius;
  stats.porosity = lattice_porosity(p, spec);
}

}  // namespace shpb::solver
