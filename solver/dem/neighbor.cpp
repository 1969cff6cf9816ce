// Cell-grid pair search. The cell edge is at least the largest possible interaction distance
// (2 r_max + skin), so every interacting pair lies in the same or an adjacent cell; each pair of
// cells is visited once through the 13 "forward" neighbours. The grid covers the bounding box of
// the particles and is coarsened when a few far-flung particles would make it too sparse.
#include "solver/dem/neighbor.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace shpb::solver {

namespace {

bool within(const Particles& p, std::int32_t i, std::int32_t j, double skin) {
  const double reach = p.radius[i] + p.radius[j] + skin;
  return (p.x[j] - p.x[i]).squaredNorm() < reach * reach;
}

}  // namespace

std::vector<Pair> find_pairs_brute(const Particles& p, double skin) {
  std::vector<Pair> pairs;
  const auto n = static_cast<std::int32_t>(p.size());
  for (std::int32_t i = 0; i < n; ++i)
    for (std::int32_t j = i + 1; j < n; ++j)
      if (within(p, i, j, skin)) pairs.emplace_back(i, j);
  return pairs;
}

std::vector<Pair> find_pairs(const Particles& p, double skin) {
  std::vector<Pair> pairs;
  const auto n = static_cast<std::int32_t>(p.size());
  if (n < 2) return pairs;

  Vec3 lo = p.x[0], hi = p.x[0];
  for (const auto& x : p.x) {
    lo = lo.cwiseMin(x);
    hi = hi.cwiseMax(x);
  }
  double cell = 2.0 * p.max_radius() + skin;
  const Vec3 extent = (hi - lo).cwiseMax(Vec3::Constant(cell));
  // Keep the cell count within a few per particle: far-flung fragments must not blow up memory.
  const double max_cells = 8.0 * n + 64.0;
  while ((extent.x() / cell + 1) * (extent.y() / cell + 1) * (extent.z() / cell + 1) > max_cells) cell *= 1.5;
  std::array<std::int64_t, 3> dims{};
  for (int d = 0; d < 3; ++d) dims[d] = static_cast<std::int64_t>(extent[d] / cell) + 1;

  auto cell_of = [&](const Vec3& x) {
    std::array<std::int64_t, 3> c{};
    for (int d = 0; d < 3; ++d)
      c[d] = std::clamp(static_cast<std::int64_t>((x[d] - lo[d]) / cell), std::int64_t{0}, dims[d] - 1);
    return c;
  };
  auto index_of = [&](std::int64_t cx, std::int64_t cy, std::int64_t cz) { return (cz * dims[1] + cy) * dims[0] + cx; };

  // Counting sort of particles by cell.
  const std::int64_t ncell = dims[0] * dims[1] * dims[2];
  std::vector<std::int32_t> start(static_cast<std::size_t>(ncell + 1), 0);
  std::vector<std::int64_t> cell_id(static_cast<std::size_t>(n));
  for (std::int32_t i = 0; i < n; ++i) {
    const auto c = cell_of(p.x[i]);
    cell_id[i] = index_of(c[0], c[1], c[2]);
    ++start[cell_id[i] + 1];
  }
  for (std::int64_t c = 0; c < ncell; ++c) start[c + 1] += start[c];
  std::vector<std::int32_t> order(static_cast<std::size_t>(n));
  {
    std::vector<std::int32_t> fill(start.begin(), start.end() - 1);
    for (std::int32_t i = 0; i < n; ++i) order[fill[cell_id[i]]++] = i;
  }

  // The cell itself plus 13 forward neighbours visit each unordered cell pair once.
  static constexpr std::array<std::array<int, 3>, 13> kForward = {{{1, 0, 0},
                                                                   {-1, 1, 0},
                                                                   {0, 1, 0},
                                                                   {1, 1, 0},
                                                                   {-1, -1, 1},
                                                                   {0, -1, 1},
                                                                   {1, -1, 1},
                                                                   {-1, 0, 1},
                                                                   {0, 0, 1},
                                                                   {1, 0, 1},
                                                                   {-1, 1, 1},
                                                                   {0, 1, 1},
                                                                   {1, 1, 1}}};
  // The particles' positions and radii in cell order (x, y, z, r of order[k] at at[4k]): the scan
  // below reads each cell's run in sequence instead of through the order.
  std::vector<double> at(4 * static_cast<std::size_t>(n));
  for (std::size_t k = 0; k < static_cast<std::size_t>(n); ++k) {
    const std::int32_t i = order[k];
    for (int d = 0; d < 3; ++d) at[4 * k + static_cast<std::size_t>(d)] = p.x[i][d];
    at[4 * k + 3] = p.radius[i];
  }
  // Candidate pairs (a, b) of cell-order positions; each tested as within() tests it: the
  // difference's components squared and summed as Eigen's squaredNorm sums them, (x x + y y) + z z,
  // and the radii summed before the skin, so the same pairs are found.
  const double* const q = at.data();
  const auto close = [q, skin](std::int32_t a, std::int32_t b) {
    const double* u = q + 4 * static_cast<std::ptrdiff_t>(a);
    const double* v = q + 4 * static_cast<std::ptrdiff_t>(b);
    const double dx = v[0] - u[0], dy = v[1] - u[1], dz = v[2] - u[2];
    const double reach = u[3] + v[3] + skin;
    return (dx * dx + dy * dy) + dz * dz < reach * reach;
  };
  pairs.reserve(12 * static_cast<std::size_t>(n));  // the paper specimen: about 10.7 pairs a particle
  auto add = [&](std::int32_t a, std::int32_t b) {
    if (close(a, b)) pairs.emplace_back(std::min(order[a], order[b]), std::max(order[a], order[b]));
  };
  for (std::int64_t cz = 0; cz < dims[2]; ++cz)
    for (std::int64_t cy = 0; cy < dims[1]; ++cy)
      for (std::int64_t cx = 0; cx < dims[0]; ++cx) {
        const std::int64_t c = index_of(cx, cy, cz);
        for (std::int32_t a = start[c]; a < start[c + 1]; ++a)
          for (std::int32_t b = a + 1; b < start[c + 1]; ++b) add(a, b);
        for (const auto& o : kForward) {
          const std::int64_t nx = cx + o[0], ny = cy + o[1], nz = cz + o[2];
          if (nx < 0 || ny < 0 || nz < 0 || nx >= dims[0] || ny >= dims[1] || nz >= dims[2]) continue;
          const std::int64_t d = index_of(nx, ny, nz);
          for (std::int32_t a = start[c]; a < start[c + 1]; ++a)
            for (std::int32_t b = start[d]; b < start[d + 1]; ++b) add(a, b);
        }
      }
  // Sorted by (i, j): a counting sort by i (pairs come out of the cells in no useful order), then
  // each particle's few partners by j. The same order as std::sort of the pairs, in linear time.
  std::vector<std::size_t> first(static_cast<std::size_t>(n) + 1, 0);
  for (const auto& [a, b] : pairs) ++first[static_cast<std::size_t>(a) + 1];
  for (std::int32_t i = 0; i < n; ++i) first[i + 1] += first[i];
  std::vector<Pair> sorted(pairs.size());
  {
    std::vector<std::size_t> fill(first.begin(), first.end() - 1);
    for (const auto& pr : pairs) sorted[fill[pr.first]++] = pr;
  }
  for (std::int32_t i = 0; i < n; ++i) {
    Pair* const lo_p = sorted.data() + first[i];
    Pair* const hi_p = sorted.data() + first[i + 1];
    for (Pair* a = lo_p + 1; a < hi_p; ++a)  // insertion sort: a dozen partners at most
      for (Pair* b = a; b > lo_p && b[-1].second > b->second; --b) std::swap(b[-1], *b);
  }
  return sorted;
}

bool VerletTracker::needs_rebuild(const Particles& p) const {
  if (x_built_.size() != p.size()) return true;
  return moved(p, 0, p.size());
}

bool VerletTracker::moved(const Particles& p, std::size_t begin, std::size_t end) const {
  if (begin >= end) return false;
  const double limit = 0.25 * skin_ * skin_;  // (skin/2)^2
  // Asked every step: blocks without an early exit inside, so that the compiler can vectorise them.
  const double* const x = p.x.data()->data();
  const double* const x0 = x_built_.data()->data();
  constexpr std::size_t kBlock = 256;
  for (std::size_t b0 = begin; b0 < end; b0 += kBlock) {
    const std::size_t b1 = std::min(end, b0 + kBlock);
    bool moved = false;
    for (std::size_t i = b0; i < b1; ++i) {
      const double dx = x[3 * i] - x0[3 * i], dy = x[3 * i + 1] - x0[3 * i + 1], dz = x[3 * i + 2] - x0[3 * i + 2];
      moved |= (dx * dx + dy * dy) + dz * dz > limit;
    }
    if (moved) return true;
  }
  return false;
}

}  // namespace shpb::solver
