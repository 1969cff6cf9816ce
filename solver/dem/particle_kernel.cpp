// The per-particle passes of World::step (particle_kernel.hpp), each one loop in SIMD lanes
// (`#pragma omp simd`, enabled by -fopenmp-simd like the bond kernel). In damp_kick_check a block
// of particles goes through the lanes and leaves the damping work of each particle and component
// in a buffer, which is then summed in one fixed order (block_work), the same in any vector width.
// The finite check's sum is a lane reduction: its value is never used, only whether it is finite.
// Built with -ffp-contract=off like everything else: no operation is fused, so each lane rounds as
// the scalar code did.
#include "solver/dem/particle_kernel.hpp"

#include <algorithm>
#include <cmath>

namespace shpb::solver {

namespace {

constexpr std::size_t kBlock = 64;  // particles per block: 64 x 6 terms, 3 kB of buffer
constexpr std::ptrdiff_t kLanes = 8;  // independent sums of a block's damping work (block_work)

// The damping work of one block of m particles: lane j of kLanes adds the terms of particles j,
// j + kLanes, j + 2 kLanes, ... of the block, each particle's in the order of `term` (per component,
// translation before rotation); the lanes are then joined pairwise. One chain of additions per lane
// instead of one for the block, in an order that no vector width changes (each lane is added on
// its own, and nothing is reassociated). The blocks' sums are added in block order.
template <int kTerms>
double block_work(const double (&term)[kTerms][kBlock], std::ptrdiff_t m) {
  static_assert(kLanes == 8, "the join below names eight lanes");
  double lane[kLanes] = {};
  const std::ptrdiff_t whole = m / kLanes * kLanes;
  for (std::ptrdiff_t k0 = 0; k0 < whole; k0 += kLanes)
    for (int c = 0; c < kTerms; ++c)
#pragma omp simd
      for (std::ptrdiff_t j = 0; j < kLanes; ++j) lane[j] += term[c][k0 + j];
  for (std::ptrdiff_t k = whole; k < m; ++k)
    for (int c = 0; c < kTerms; ++c) lane[k - whole] += term[c][k];
  return ((lane[0] + lane[1]) + (lane[2] + lane[3])) + ((lane[4] + lane[5]) + (lane[6] + lane[7]));
}

template <bool kDamp, bool kRotation>
KickTotals pass(Particles& p, double alpha, double dt, double half_dt, std::size_t begin, std::size_t n) {
  if (begin >= n) return KickTotals{};
  double* const F = p.f.data()->data();
  double* const T = p.torque.data()->data();
  double* const V = p.v.data()->data();
  double* const W = p.omega.data()->data();
  const double* const X = p.x.data()->data();
  const double* const inv_mass = p.inv_mass.data();
  const double* const inv_inertia = p.inv_inertia.data();
  constexpr int kTerms = kRotation ? 6 : 3;
  double term[kTerms][kBlock];
  double check = 0.0, lost = 0.0;
  for (std::size_t b0 = begin; b0 < n; b0 += kBlock) {
    const std::ptrdiff_t m = static_cast<std::ptrdiff_t>(std::min(kBlock, n - b0));
#pragma omp simd reduction(+ : check)
    for (std::ptrdiff_t k = 0; k < m; ++k) {
      const std::ptrdiff_t i = static_cast<std::ptrdiff_t>(b0) + k, o = 3 * i;
      double f[3], v[3], t[3] = {0.0, 0.0, 0.0}, w[3];
      for (int d = 0; d < 3; ++d) {
        f[d] = F[o + d];
        v[d] = V[o + d];
        w[d] = W[o + d];
        if constexpr (kRotation) t[d] = T[o + d];
      }
      if constexpr (kDamp) {
        const double hm = 0.5 * dt * inv_mass[i], hi = 0.5 * dt * inv_inertia[i];
        auto damp = [alpha, dt](double& g, double u, double h) {
          const double sign = static_cast<double>(u > 0.0) - static_cast<double>(u < 0.0);
          const double gd = alpha * std::abs(g) * sign;
          g -= gd;
          return gd * (u + h * g) * dt;
        };
        // Terms in the scalar loop's order: per component, translation then rotation.
        for (int d = 0; d < 3; ++d) {
          if constexpr (kRotation) {
            term[2 * d][k] = damp(f[d], v[d], hm);
            term[2 * d + 1][k] = damp(t[d], w[d], hi);
            T[o + d] = t[d];
          } else {
            term[d][k] = damp(f[d], v[d], hm);
          }
          F[o + d] = f[d];
        }
      }
      const double km = half_dt * inv_mass[i], ki = half_dt * inv_inertia[i];
      for (int d = 0; d < 3; ++d) {
        V[o + d] = v[d] = v[d] + km * f[d];
        if constexpr (kRotation) W[o + d] = w[d] = w[d] + ki * t[d];
      }
      check += ((X[o] + X[o + 1]) + X[o + 2]) + ((v[0] + v[1]) + v[2]) + ((w[0] + w[1]) + w[2]);
    }
    if constexpr (kDamp) lost += block_work<kTerms>(term, m);
  }
  return KickTotals{check, lost};
}

template <bool kRotation>
void kick_drift_lanes(Particles& p, std::size_t begin, std::size_t end, double dt) {
  if (begin >= end) return;
  double* const F = p.f.data()->data();
  double* const T = p.torque.data()->data();
  double* const V = p.v.data()->data();
  double* const W = p.omega.data()->data();
  double* const X = p.x.data()->data();
  const double* const inv_mass = p.inv_mass.data();
  const double* const inv_inertia = p.inv_inertia.data();
  const double half_dt = 0.5 * dt;
#pragma omp simd
  for (std::size_t i = begin; i < end; ++i) {
    const std::size_t o = 3 * i;
    const double km = half_dt * inv_mass[i];
    for (std::size_t d = 0; d < 3; ++d) {
      const double v = V[o + d] + km * F[o + d];
      V[o + d] = v;
      X[o + d] = X[o + d] + dt * v;
      F[o + d] = 0.0;
    }
    if constexpr (kRotation) {
      const double ki = half_dt * inv_inertia[i];
      for (std::size_t d = 0; d < 3; ++d) W[o + d] = W[o + d] + ki * T[o + d];
    }
    for (std::size_t d = 0; d < 3; ++d) T[o + d] = 0.0;
  }
}

}  // namespace

void kick_drift_range(Particles& p, std::size_t begin, std::size_t end, double dt, bool rotation) {
  if (rotation) kick_drift_lanes<true>(p, begin, end, dt);
  else kick_drift_lanes<false>(p, begin, end, dt);
}

KickTotals damp_kick_check(Particles& p, double alpha, double dt, double half_dt, bool rotation) {
  const std::size_t n = p.size();
  const bool damp = alpha > 0.0;
  if (damp)
    return rotation ? pass<true, true>(p, alpha, dt, half_dt, 0, n) : pass<true, false>(p, alpha, dt, half_dt, 0, n);
  return kick_check_range(p, half_dt, rotation, 0, n);
}

KickTotals kick_check_range(Particles& p, double half_dt, bool rotation, std::size_t begin, std::size_t end) {
  return rotation ? pass<false, true>(p, 0.0, 0.0, half_dt, begin, end)
                  : pass<false, false>(p, 0.0, 0.0, half_dt, begin, end);
}

}  // namespace shpb::solver
