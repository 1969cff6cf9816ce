// Neighbour search: a cell grid that lists every pair of spheres closer than r_i + r_j + skin, and
// the Verlet-list bookkeeping that says when that list must be rebuilt (some particle moved more than
// half the skin since the last build: then no pair can have closed the gap unseen).
//
// Pairs are returned as (i, j) with i < j, sorted, so that merges with contact history and the state
// hash are deterministic. The brute-force O(N^2) version is the reference of the tests.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "solver/dem/particles.hpp"

namespace shpb::solver {

using Pair = std::pair<std::int32_t, std::int32_t>;

std::vector<Pair> find_pairs(const Particles& p, double skin);
std::vector<Pair> find_pairs_brute(const Particles& p, double skin);

class VerletTracker {
 public:
  explicit VerletTracker(double skin = 0.0) : skin_(skin) {}
  double skin() const { return skin_; }
  void mark_built(const Particles& p) { x_built_ = p.x; }
  // True when the list is stale: never built, particle count changed, or a displacement > skin/2.
  bool needs_rebuild(const Particles& p) const;
  // Whether the list was built for p's particle count, and then whether any of particles [begin,
  // end) moved more than skin/2 since: needs_rebuild over a range, for a pass that has just moved
  // those particles (World::kick_drift).
  bool built_for(const Particles& p) const { return x_built_.size() == p.size() && !x_built_.empty(); }
  bool moved(const Particles& p, std::size_t begin, std::size_t end) const;
  std::size_t bytes() const { return x_built_.capacity() * sizeof(Vec3); }
  // The positions the list was built at (World::save_state): the rebuild test of a restored state.
  const std::vector<Vec3>& built_positions() const { return x_built_; }
  std::vector<Vec3>& built_positions() { return x_built_; }

 private:
  double skin_;
  std::vector<Vec3> x_built_;
};

}  // namespace shpb::solver
