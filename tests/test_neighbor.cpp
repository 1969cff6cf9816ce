// Reference tests of the neighbour search (neighbor.hpp): the cell grid against the O(N^2) brute
// force on random polydisperse clouds (uniform, clustered, sparse, with a far-flung particle, radius
// ratio up to 10), and the Verlet bookkeeping that asks for a rebuild exactly when some particle
// moved more than half the skin. The World's own rebuild counter is checked against the same rule.
#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <vector>

#include "solver/dem/neighbor.hpp"
#include "solver/dem/world.hpp"

using namespace shpb::solver;

namespace {

// Uniform double in [0, 1) from the top 53 bits (platform independent, unlike
// std::uniform_real_distribution).
double unit(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

enum class Layout { uniform, clustered, sparse };

// n spheres with radius uniform in [r_min, ratio * r_min] in a cube of edge `box`; clustered clouds
// put them in four tight blobs; `far_flung` adds one sphere 1000 box edges away.
Particles cloud(std::uint64_t seed, std::size_t n, double ratio, Layout layout, double box, bool far_flung) {
  std::mt19937_64 rng(seed);
  const double r_min = 1e-4;
  Particles p;
  std::vector<Vec3> centres;
  for (int c = 0; c < 4; ++c) centres.emplace_back(box * unit(rng), box * unit(rng), box * unit(rng));
  for (std::size_t i = 0; i < n; ++i) {
    const double r = r_min * (1.0 + (ratio - 1.0) * unit(rng));
    Vec3 x(box * unit(rng), box * unit(rng), box * unit(rng));
    if (layout == Layout::clustered) {
      const Vec3 jitter(unit(rng) - 0.5, unit(rng) - 0.5, unit(rng) - 0.5);
      x = centres[rng() % 4] + 0.08 * box * jitter;
    }
    p.add(x, r, 2700.0);
  }
  if (far_flung) p.add(Vec3(1000.0 * box, -500.0 * box, 2.0 * box), ratio * r_min, 2700.0);
  return p;
}

struct CloudCase {
  const char* name;
  Layout layout;
  double ratio;
  double box;  // edge of the cube (m); dense clouds overlap, sparse ones barely touch
  bool far_flung;
};

}  // namespace

TEST(FindPairs, EqualsBruteForceOnRandomPolydisperseClouds) {
  const CloudCase cases[] = {
      {"uniform dense ratio 1.5", Layout::uniform, 1.5, 3e-3, false},
      {"uniform dense ratio 10", Layout::uniform, 10.0, 5e-3, false},
      {"clustered ratio 10", Layout::clustered, 10.0, 2e-2, false},
      {"sparse ratio 3", Layout::sparse, 3.0, 4e-2, false},
      {"dense ratio 10 + far-flung", Layout::uniform, 10.0, 5e-3, true},
      {"clustered ratio 4 + far-flung", Layout::clustered, 4.0, 2e-2, true},
  };
  std::size_t total_pairs = 0;
  for (const auto& cc : cases) {
    for (std::uint64_t seed : {1u, 2u, 3u, 17u}) {
      const Particles p = cloud(seed, 1500, cc.ratio, cc.layout, cc.box, cc.far_flung);
      for (double skin : {0.0, 2e-5, 3e-4}) {
        const std::vector<Pair> grid = find_pairs(p, skin);
        const std::vector<Pair> brute = find_pairs_brute(p, skin);
        ASSERT_EQ(grid, brute) << cc.name << ", seed " << seed << ", skin " << skin << ": grid " << grid.size()
                               << " pairs, brute force " << brute.size();
        total_pairs += brute.size();
      }
    }
  }
  // The clouds must actually contain pairs, or the comparison proves nothing.
  EXPECT_GT(total_pairs, 10000u);
}

TEST(FindPairs, EdgeCasesAndOrdering) {
  Particles p;
  EXPECT_TRUE(find_pairs(p, 1e-4).empty());
  p.add(Vec3::Zero(), 1e-3, 2700.0);
  EXPECT_TRUE(find_pairs(p, 1e-4).empty());
  // Gap 0.5e-4 < skin 1e-4: listed; a second pair at gap 1.5e-4 is not.
  p.add(Vec3(2.05e-3, 0, 0), 1e-3, 2700.0);
  p.add(Vec3(2.05e-3, 2.15e-3, 0), 1e-3, 2700.0);
  const std::vector<Pair> expected = {{0, 1}};
  EXPECT_EQ(find_pairs(p, 1e-4), expected);
  EXPECT_EQ(find_pairs_brute(p, 1e-4), expected);
  // All particles at one point: every pair, i < j, sorted.
  Particles same;
  for (int i = 0; i < 5; ++i) same.add(Vec3(1, 2, 3), 1e-3, 2700.0);
  const std::vector<Pair> all = find_pairs(same, 0.0);
  ASSERT_EQ(all.size(), 10u);
  for (std::size_t k = 0; k < all.size(); ++k) {
    EXPECT_LT(all[k].first, all[k].second);
    if (k > 0) {
      EXPECT_LT(all[k - 1], all[k]);
    }
  }
}

TEST(VerletTracker, RebuildExactlyWhenAParticleMovedMoreThanHalfTheSkin) {
  const double skin = 2e-5;
  Particles p = cloud(5, 200, 2.0, Layout::uniform, 3e-3, false);
  VerletTracker tracker(skin);
  EXPECT_TRUE(tracker.needs_rebuild(p)) << "never built";
  tracker.mark_built(p);
  EXPECT_FALSE(tracker.needs_rebuild(p));

  const Vec3 x0 = p.x[123];
  const Vec3 dir = Vec3(1.0, -2.0, 0.5).normalized();
  // Every particle moves just under skin/2: still valid.
  for (auto& x : p.x) x += (0.5 * skin * (1.0 - 1e-9)) * dir;
  EXPECT_FALSE(tracker.needs_rebuild(p));
  // One particle just over skin/2 (the others stay just under): stale.
  p.x[123] = x0 + (0.5 * skin * (1.0 + 1e-9)) * dir;
  EXPECT_TRUE(tracker.needs_rebuild(p));
  // Back under the threshold: valid again (the tracker measures from the build, not from the path).
  p.x[123] = x0 + (0.5 * skin * (1.0 - 1e-9)) * (-dir);
  EXPECT_FALSE(tracker.needs_rebuild(p));
  tracker.mark_built(p);
  EXPECT_FALSE(tracker.needs_rebuild(p));
  // A change in particle count always asks for a rebuild.
  p.add(Vec3::Zero(), 1e-4, 2700.0);
  EXPECT_TRUE(tracker.needs_rebuild(p));

  // No particles, built as such: nothing moved.
  Particles empty;
  VerletTracker none(skin);
  none.mark_built(empty);
  EXPECT_FALSE(none.needs_rebuild(empty));

  // The check runs in blocks of 256 particles: a mover is seen in the first and last slot of a
  // block and in the last, partial block.
  Particles q = cloud(6, 600, 2.0, Layout::uniform, 3e-3, false);
  VerletTracker blocks(skin);
  blocks.mark_built(q);
  for (std::size_t i : {0u, 255u, 256u, 511u, 512u, 599u}) {
    const Vec3 at = q.x[i];
    q.x[i] += (0.5 * skin * (1.0 + 1e-9)) * dir;
    EXPECT_TRUE(blocks.needs_rebuild(q)) << "particle " << i;
    q.x[i] = at;
    EXPECT_FALSE(blocks.needs_rebuild(q)) << "particle " << i;
  }
}

TEST(VerletTracker, SkinHalfIsTheSafeBound) {
  // Two particles approaching each other by skin/2 each close the full skin: the list built at the
  // start still holds the pair, and the tracker has not yet asked for a rebuild.
  const double r = 1e-3, skin = 1e-4;
  Particles p;
  p.add(Vec3::Zero(), r, 2700.0);
  p.add(Vec3(2 * r + 0.999 * skin, 0, 0), r, 2700.0);
  VerletTracker tracker(skin);
  tracker.mark_built(p);
  const std::vector<Pair> listed = find_pairs(p, skin);
  ASSERT_EQ(listed.size(), 1u);
  p.x[0].x() += 0.4999 * skin;
  p.x[1].x() -= 0.4999 * skin;
  EXPECT_FALSE(tracker.needs_rebuild(p));
  EXPECT_EQ(find_pairs(p, 0.0), listed) << "the pair now touches and was already listed";
}

TEST(WorldNeighbours, RebuildsOnlyWhenTheSkinIsExceeded) {
  // A sphere drifting at constant speed past fixed neighbours: the world rebuilds its list once per
  // skin/2 of travel, not every step.
  World w;
  const double r = 1e-3, skin = 1e-4, v = 1.0, dt = 1e-6;
  w.particles.add(Vec3::Zero(), r, 2700.0);
  for (int k = 1; k <= 10; ++k) w.particles.add(Vec3(k * 3.0 * r, 5 * r, 0), r, 2700.0);
  w.particles.v[0] = Vec3(v, 0, 0);
  w.params.law = ContactLaw{1e6, 4e5, 0.9, 4.1, 0.5, 0.0, 0.0};
  w.params.law_style = &paper_law();  // the paper's bond as written (Eqs. 12-13)
  w.params.dt = dt;
  w.params.skin = skin;
  w.start();
  const std::int64_t builds0 = w.neighbour_builds;
  EXPECT_EQ(builds0, 1);
  const int steps = 1000;  // 1 mm of travel = 20 skin/2
  for (int s = 0; s < steps; ++s) w.step();
  const double travel = v * dt * steps;
  // A rebuild when the displacement since the last one exceeds skin/2 (= 50 steps): 19 or 20.
  const double expected = travel / (0.5 * skin);
  EXPECT_NEAR(static_cast<double>(w.neighbour_builds - builds0), expected, 1.0);
}
