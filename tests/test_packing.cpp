// Tests of specimen genesis (packing.hpp, docs/model.md) on a small specimen: the paper's 12.7 x
// 12.7 mm cylinder with radii x4 (0.6-0.9 mm, a few hundred spheres). Genesis is deterministic by
// seed (bit for bit), keeps the spheres in the cylinder, stops at the genesis pressure, and the
// bonded world starts free of force; porosity is checked against a Monte Carlo reference and save /
// load (text with 17 digits, HDF5) round-trips exactly.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "solver/dem/packing.hpp"
#include "solver/io/packing_file.hpp"

using namespace shpb::solver;

namespace {

constexpr double kFastPressure = 0.5e9;  // Pa: a quick genesis for most tests
constexpr double kPaperPressure = 4.28e9;

SpecimenSpec small_spec(std::uint64_t seed, double pressure) {
  SpecimenSpec s = paper_specimen();
  s.radius_min *= 4.0;
  s.radius_max *= 4.0;
  s.seed = seed;
  s.genesis_pressure = pressure;
  return s;
}

struct Generated {
  Packing packing;
  PackingStats stats;
};

// Genesis takes about a second (10 s at 4.28 GPa): share each (seed, pressure) among the tests.
const Generated& generated(std::uint64_t seed, double pressure) {
  static std::map<std::pair<std::uint64_t, double>, Generated> cache;
  auto it = cache.find({seed, pressure});
  if (it == cache.end()) {
    Generated g;
    g.packing = generate_packing(small_spec(seed, pressure), kTable2Kn, &g.stats);
    it = cache.emplace(std::make_pair(seed, pressure), std::move(g)).first;
  }
  return it->second;
}

WorldParams table2_params() {
  WorldParams wp;
  wp.law = ContactLaw{10.4e6, 3.82e6, 0.9, 4.1, 0.5, 0.0, 0.0};
  wp.law_style = &paper_law();  // the paper's bond as written (Eqs. 12-13)
  wp.density = 2700.0;
  return wp;
}

bool bitwise_equal(const Packing& a, const Packing& b) {
  if (a.x.size() != b.x.size() || a.radius.size() != b.radius.size()) return false;
  for (std::size_t i = 0; i < a.x.size(); ++i)
    if (std::memcmp(a.x[i].data(), b.x[i].data(), 3 * sizeof(double)) != 0 ||
        std::memcmp(&a.radius[i], &b.radius[i], sizeof(double)) != 0)
      return false;
  return true;
}

std::string temp_path(const std::string& name) { return (std::filesystem::path(testing::TempDir()) / name).string(); }

// Fraction of the specimen cylinder not covered by any sphere, from `samples` uniform points
// (deterministic): the slow obvious reference for measure_packing's porosity.
double monte_carlo_porosity(const Packing& p, const SpecimenSpec& spec, int samples) {
  const double R = 0.5 * spec.diameter, H = spec.thickness;
  // Bucket spheres in a coarse grid of cell edge 2 r_max so each point checks 27 cells.
  const double r_max = *std::max_element(p.radius.begin(), p.radius.end());
  const double cell = 2.0 * r_max;
  const int nx = static_cast<int>(2.0 * R / cell) + 3, nz = static_cast<int>(H / cell) + 3;
  auto cell_index = [&](const Vec3& x, int& cx, int& cy, int& cz) {
    cx = std::clamp(static_cast<int>((x.x() + R) / cell) + 1, 0, nx - 1);
    cy = std::clamp(static_cast<int>((x.y() + R) / cell) + 1, 0, nx - 1);
    cz = std::clamp(static_cast<int>((x.z() + 0.5 * H) / cell) + 1, 0, nz - 1);
  };
  std::vector<std::vector<std::size_t>> grid(static_cast<std::size_t>(nx * nx * nz));
  for (std::size_t i = 0; i < p.x.size(); ++i) {
    int cx, cy, cz;
    cell_index(p.x[i], cx, cy, cz);
    grid[static_cast<std::size_t>((cz * nx + cy) * nx + cx)].push_back(i);
  }
  std::mt19937_64 rng(12345);
  auto unit = [&rng]() { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  int empty = 0, inside = 0;
  while (inside < samples) {
    const Vec3 q(R * (2.0 * unit() - 1.0), R * (2.0 * unit() - 1.0), H * (unit() - 0.5));
    if (q.x() * q.x() + q.y() * q.y() > R * R) continue;
    ++inside;
    int cx, cy, cz;
    cell_index(q, cx, cy, cz);
    bool covered = false;
    for (int dz = -1; dz <= 1 && !covered; ++dz)
      for (int dy = -1; dy <= 1 && !covered; ++dy)
        for (int dx = -1; dx <= 1 && !covered; ++dx) {
          const int x = cx + dx, y = cy + dy, z = cz + dz;
          if (x < 0 || y < 0 || z < 0 || x >= nx || y >= nx || z >= nz) continue;
          for (std::size_t i : grid[static_cast<std::size_t>((z * nx + y) * nx + x)])
            if ((q - p.x[i]).squaredNorm() < p.radius[i] * p.radius[i]) {
              covered = true;
              break;
            }
        }
    empty += covered ? 0 : 1;
  }
  return static_cast<double>(empty) / samples;
}

}  // namespace

TEST(Packing, SameSeedIsBitIdenticalAndAnotherSeedDiffers) {
  const Generated& a = generated(7, kFastPressure);
  PackingStats stats_b;
  const Packing b = generate_packing(small_spec(7, kFastPressure), kTable2Kn, &stats_b);  // a fresh run
  ASSERT_GT(a.packing.x.size(), 200u);
  EXPECT_TRUE(bitwise_equal(a.packing, b)) << "same spec and seed must give the same packing";
  EXPECT_EQ(a.stats.steps, stats_b.steps);
  EXPECT_EQ(a.stats.radius_scale, stats_b.radius_scale);

  const Generated& c = generated(8, kFastPressure);
  EXPECT_FALSE(bitwise_equal(a.packing, c.packing));
  // Not merely a permutation or a shift: the first sphere is somewhere else.
  EXPECT_GT((a.packing.x[0] - c.packing.x[0]).norm(), 1e-6);
}

TEST(Packing, ReachesTheGenesisPressureWithRadiiInRange) {
  for (const double pressure : {kFastPressure, kPaperPressure}) {
    const SpecimenSpec spec = small_spec(7, pressure);
    const Generated& g = generated(7, pressure);
    EXPECT_NEAR(g.stats.pressure, pressure, spec.pressure_tolerance * pressure) << pressure << " Pa";
    EXPECT_GT(g.stats.steps, 0);
    EXPECT_GE(g.stats.passes, 1);
    EXPECT_LE(g.stats.passes, 2);
    // Final radii are the drawn radii times the common scale s.
    const double s = g.stats.radius_scale;
    for (double r : g.packing.radius) {
      ASSERT_GE(r, s * spec.radius_min * (1.0 - 1e-12));
      ASSERT_LE(r, s * spec.radius_max * (1.0 + 1e-12));
    }
    if (g.stats.passes == 1) {
      EXPECT_LE(std::abs(s - 1.0), spec.scale_tolerance) << pressure << " Pa";
    }
  }
}

TEST(Packing, SpheresStayInsideTheCylinderWithinTheOverlapAllowance) {
  for (const double pressure : {kFastPressure, kPaperPressure}) {
    const SpecimenSpec spec = small_spec(7, pressure);
    const Packing& p = generated(7, pressure).packing;
    const double R = 0.5 * spec.diameter, half = 0.5 * spec.thickness;
    const double r_max = *std::max_element(p.radius.begin(), p.radius.end());
    // A wall sphere carries about the pressure on its own cross-section (2 r)^2; force chains
    // concentrate that a few fold. Allowance: 5 p (2 r_max)^2 / kn of overlap with the wall.
    const double allowance = 5.0 * pressure * 4.0 * r_max * r_max / kTable2Kn;
    double worst_side = -1.0, worst_cap = -1.0;
    for (std::size_t i = 0; i < p.x.size(); ++i) {
      const double rho = std::hypot(p.x[i].x(), p.x[i].y());
      worst_side = std::max(worst_side, rho + p.radius[i] - R);
      worst_cap = std::max(worst_cap, std::abs(p.x[i].z()) + p.radius[i] - half);
    }
    EXPECT_LT(worst_side, allowance) << pressure << " Pa";
    EXPECT_LT(worst_cap, allowance) << pressure << " Pa";
    EXPECT_GT(worst_side, 0.0) << "the wall carries the pressure, so some sphere presses into it";
    if (pressure == kFastPressure) {  // at 0.5 GPa every centre is well inside
      EXPECT_LT(worst_side, 0.5 * r_max);
      EXPECT_LT(worst_cap, 0.5 * r_max);
    }
  }
}

TEST(Packing, BondedWorldStartsFreeOfForce) {
  const SpecimenSpec spec = small_spec(7, kFastPressure);
  const Generated& g = generated(7, kFastPressure);
  World w = bonded_world(g.packing, spec, table2_params());
  ASSERT_GT(w.bonds.size(), g.packing.x.size());  // more bonds than spheres: a connected network
  w.params.dt = 1e-8;
  w.start();
  const double force_scale = w.params.law.kn * spec.radius_min;  // a force of a 1 r overlap
  double worst_f = 0.0, worst_t = 0.0;
  for (std::size_t i = 0; i < w.particles.size(); ++i) {
    worst_f = std::max(worst_f, w.particles.f[i].norm());
    worst_t = std::max(worst_t, w.particles.torque[i].norm());
  }
  EXPECT_LE(worst_f, 1e-12 * force_scale);
  EXPECT_LE(worst_t, 1e-12 * force_scale * spec.radius_max);
  EXPECT_LE(w.energy.elastic, 1e-20);
  // And it stays at rest: 100 steps from rest move nothing.
  for (int s = 0; s < 100; ++s) w.step();
  double worst_v = 0.0;
  for (const auto& v : w.particles.v) worst_v = std::max(worst_v, v.norm());
  EXPECT_LE(worst_v, 1e-12);
  EXPECT_EQ(w.intact_bonds(), w.bonds.size());
}

TEST(Packing, PorosityAndCoordinationArePlausible) {
  const SpecimenSpec spec = small_spec(7, kFastPressure);
  const Generated& g = generated(7, kFastPressure);
  World w = bonded_world(g.packing, spec, table2_params());
  PackingStats stats = g.stats;
  measure_packing(w, spec, stats);
  EXPECT_EQ(stats.particles, g.packing.x.size());
  EXPECT_EQ(stats.bonds, w.bonds.size());
  EXPECT_NEAR(stats.coordination, 2.0 * static_cast<double>(stats.bonds) / static_cast<double>(stats.particles), 1e-12);
  // Frictionless spheres pressed to a few % overlap: random close packing (porosity 0.36) squeezed
  // denser; isostatic coordination is 6, overlaps add bonds.
  EXPECT_GT(stats.porosity, 0.15);
  EXPECT_LT(stats.porosity, 0.40);
  EXPECT_GT(stats.coordination, 6.0);
  EXPECT_LT(stats.coordination, 12.0);
}

// measure_packing's porosity against a Monte Carlo reference (200,000 points). At 4.28 GPa the x4
// spheres overlap the wall by most of a radius, so sphere volume outside the cylinder matters.
TEST(Packing, PorosityMatchesMonteCarloReference) {
  for (const double pressure : {kFastPressure, kPaperPressure}) {
    const SpecimenSpec spec = small_spec(7, pressure);
    const Generated& g = generated(7, pressure);
    World w = bonded_world(g.packing, spec, table2_params());
    PackingStats stats;
    measure_packing(w, spec, stats);
    const double reference = monte_carlo_porosity(g.packing, spec, 200000);
    // Sampling error: sqrt(p (1 - p) / n) < 0.0012; lens formula vs exact union: < 0.01.
    EXPECT_NEAR(stats.porosity, reference, 0.015) << pressure << " Pa";
    EXPECT_GT(stats.porosity, 0.0) << pressure << " Pa: porosity cannot be negative";
  }
}

// The lattice porosity by its definition, point by point: each point of the lattice inside the
// cylinder (each axis summed c += h from the first point) asks every sphere whether it covers it.
double lattice_porosity_by_points(const Packing& p, const SpecimenSpec& spec) {
  const double R = 0.5 * spec.diameter, H = spec.thickness;
  const double h = std::cbrt(std::numbers::pi * R * R * H / 2e6);
  std::size_t inside = 0, solid = 0;
  for (double z = -0.5 * H + 0.5 * h; z < 0.5 * H; z += h)
    for (double y = -R + 0.5 * h; y < R; y += h)
      for (double x = -R + 0.5 * h; x < R; x += h) {
        if (x * x + y * y > R * R) continue;
        ++inside;
        const Vec3 point(x, y, z);
        for (std::size_t q = 0; q < p.x.size(); ++q)
          if (std::abs(p.x[q].x() - x) < p.radius[q] && (p.x[q] - point).squaredNorm() < p.radius[q] * p.radius[q]) {
            ++solid;
            break;
          }
      }
  return 1.0 - static_cast<double>(solid) / static_cast<double>(inside);
}

// measure_packing's porosity (each sphere marks the points it covers) is the point-by-point count
// exactly, on packings that overlap the cylinder's wall and on one moved off the axis, half out.
TEST(Packing, LatticePorosityIsThePointByPointCountExactly) {
  for (const double pressure : {kFastPressure, kPaperPressure}) {
    const SpecimenSpec spec = small_spec(7, pressure);
    Packing packing = generated(7, pressure).packing;
    for (const bool moved : {false, true}) {
      if (moved)
        for (auto& x : packing.x) x += Vec3(0.4 * spec.diameter, 0.0, 0.3 * spec.thickness);
      World w = bonded_world(packing, spec, table2_params());
      PackingStats stats;
      measure_packing(w, spec, stats);
      EXPECT_EQ(stats.porosity, lattice_porosity_by_points(packing, spec)) << pressure << " Pa, moved " << moved;
      if (moved) {
        EXPECT_GT(stats.porosity, 0.5);  // more than half the cylinder left empty
      }
    }
  }
}

TEST(Packing, PaperPressureGivesADenserBetterConnectedPacking) {
  const SpecimenSpec spec = small_spec(7, kPaperPressure);
  const Generated& fast = generated(7, kFastPressure);
  const Generated& paper = generated(7, kPaperPressure);
  World wf = bonded_world(fast.packing, small_spec(7, kFastPressure), table2_params());
  World wp = bonded_world(paper.packing, spec, table2_params());
  EXPECT_GT(wp.coordination_number(), wf.coordination_number() + 1.0);
  wp.params.dt = 1e-8;
  wp.start();
  double worst_f = 0.0;
  for (const auto& f : wp.particles.f) worst_f = std::max(worst_f, f.norm());
  EXPECT_LE(worst_f, 1e-12 * wp.params.law.kn * spec.radius_min) << "stress-free at 4.28 GPa too";
}

TEST(PackingFiles, TextRoundTripIsExact) {
  const Packing& p = generated(7, kFastPressure).packing;
  const std::string path = temp_path("shpb_packing_roundtrip.txt");
  save_packing_text(p, path);
  const Packing q = load_packing_text(path);
  EXPECT_TRUE(bitwise_equal(p, q)) << "17 significant digits must restore every double";
  std::filesystem::remove(path);
}

TEST(PackingFiles, TextLoaderRejectsBadLines) {
  const std::string path = temp_path("shpb_packing_bad.txt");
  {
    std::ofstream out(path);
    out << "# x y z r\n0 0 0 1e-3\n0 0 1 -1e-3\n";
  }
  try {
    load_packing_text(path);
    FAIL() << "a negative radius must be refused";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(":3:"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

TEST(PackingFiles, Hdf5RoundTripIsExact) {
  const SpecimenSpec spec = small_spec(7, kFastPressure);
  const Packing& p = generated(7, kFastPressure).packing;
  const std::string path = temp_path("shpb_packing_roundtrip.h5");
  std::filesystem::remove(path);
  save_packing_h5(p, spec, path);
  const Packing q = load_packing_h5(path);
  EXPECT_TRUE(bitwise_equal(p, q));
  std::filesystem::remove(path);
}
