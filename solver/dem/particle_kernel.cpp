// The per-particle passes of World::step (particle_kernel.hpp), each one loop in SIMD lanes
// (`#pragma omp simd`, enabled by -fopenmp-simd like the bond kernel). In damp_kick_check a block
// of particles goes through the lanes and leaves the damping work of each particle and component
// in a buffer, which is then added to the total in particle order (component by component,
// translation before rotation): the order of the scalar loop this replaced, so `lost` does not
// change by a bit. The finite check's sum is a lane reduction: its value is never used, only
// whether it is finite. Built with -ffp-contract=off like everything else: no operation is fused,
// so each lane rounds as the scalar code did.
#include "solver/dem/particle_kernel.hpp"

#include <algorithm>
#include <cmath>

namespace shpb::solver {

namespace {

constexpr std::size_t kBlock = 64;  // particles per block: 64 x 6 terms, 3 kB of buffer

template <bool kDamp, bool kRotation>
KickTotals pass(Particles& p, double alpha, double dt, double half_dt) {
  if (p.size() == 0) return KickTotals{};
  double* const F = p.f.data()->data();
  double* const T = p.torque.data()->data();
  double* const V = p.v.data()->data();
  double* const W = p.omega.data()->data();
  const double* const X = p.x.data()->data();
  const double* const inv_mass = p.inv_mass.data();
  const double* const inv_inertia = p.inv_inertia.data();
  const std::size_t n = p.size();
  constexpr int kTerms = kRotation ? 6 : 3;
  double term[kTerms][kBlock];
  double check = 0.0, lost = 0.0;
  for (std::size_t b0 = 0; b0 < n; b0 += kBlock) {
    const std::ptrdiff_t m = static_cast<std::ptrdiff_t>(std::min(kBlock, n - b0));
#pragma omp simd reduction(+ : check)
    for (std::ptrdiff_t k = 0; k < m; ++k) {
      const std::ptrdiff_t i = static_cast<std::ptrdiff_t>(b0) + k, o = 3 * i;
      double f0 = F[o], f1 = F[o + 1], f2 = F[o + 2];
      double v0 = V[o], v1 = V[o + 1], v2 = V[o + 2];
      double t0 = 0.0, t1 = 0.0, t2 = 0.0;
      double w0 = W[o], w1 = W[o + 1], w2 = W[o + 2];
      if constexpr (kRotation) {
        t0 = T[o];
        t1 = T[o + 1];
        t2 = T[o + 2];
      }
      if constexpr (kDamp) {
        const double hm = 0.5 * dt * inv_mass[i];
        auto damp = [alpha, dt](double& f, double v, double h) {
          const double sign = static_cast<double>(v > 0.0) - static_cast<double>(v < 0.0);
          const double fd = alpha * std::abs(f) * sign;
          f -= fd;
          return fd * (v + h * f) * dt;
        };
        if constexpr (kRotation) {
          const double hi = 0.5 * dt * inv_inertia[i];
          term[0][k] = damp(f0, v0, hm);
          term[1][k] = damp(t0, w0, hi);
          term[2][k] = damp(f1, v1, hm);
          term[3][k] = damp(t1, w1, hi);
          term[4][k] = damp(f2, v2, hm);
          term[5][k] = damp(t2, w2, hi);
          T[o] = t0;
          T[o + 1] = t1;
          T[o + 2] = t2;
        } else {
          term[0][k] = damp(f0, v0, hm);
          term[1][k] = damp(f1, v1, hm);
          term[2][k] = damp(f2, v2, hm);
        }
        F[o] = f0;
        F[o + 1] = f1;
        F[o + 2] = f2;
      }
      const double km = half_dt * inv_mass[i];
      v0 = v0 + km * f0;
      v1 = v1 + km * f1;
      v2 = v2 + km * f2;
      V[o] = v0;
      V[o + 1] = v1;
      V[o + 2] = v2;
      if constexpr (kRotation) {
        const double ki = half_dt * inv_inertia[i];
        w0 = w0 + ki * t0;
        w1 = w1 + ki * t1;
        w2 = w2 + ki * t2;
        W[o] = w0;
        W[o + 1] = w1;
        W[o + 2] = w2;
      }
      check += ((X[o] + X[o + 1]) + X[o + 2]) + ((v0 + v1) + v2) + ((w0 + w1) + w2);
    }
    if constexpr (kDamp)
      for (std::ptrdiff_t k = 0; k < m; ++k)
        for (int c = 0; c < kTerms; ++c) lost += term[c][k];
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
  if (rotation)
    kick_drift_lanes<true>(p, begin, end, dt);
  else
    kick_drift_lanes<false>(p, begin, end, dt);
}

KickTotals damp_kick_check(Particles& p, double alpha, double dt, double half_dt, bool rotation) {
  const bool damp = alpha > 0.0;
  if (damp) return rotation ? pass<true, true>(p, alpha, dt, half_dt) : pass<true, false>(p, alpha, dt, half_dt);
  return rotation ? pass<false, true>(p, alpha, dt, half_dt) : pass<false, false>(p, alpha, dt, half_dt);
}

}  // namespace shpb::solver
