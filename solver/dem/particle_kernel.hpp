// The two per-particle passes of a step in SIMD lanes (one particle per lane), the arithmetic of
// the Eigen expressions they replaced, operation for operation: the first half kick and drift that
// start a step (World::kick_drift), and the local damping, second half kick and finite check that
// end it (World::damp_kick_and_check). The damping's work is summed in eight lanes per block of
// 64 particles, the blocks in order: a fixed order, so every build and vector width books the same
// bits; it differs from a particle-by-particle sum by rounding only.
#pragma once

#include "solver/dem/particles.hpp"

namespace shpb::solver {

struct KickTotals {
  double check = 0.0;  // a sum over every particle's x, v and omega: non-finite iff one of them is (or it overflowed)
  double lost = 0.0;   // the work of the damping forces (J), in the fixed order of the pass (above)
};

// Damps (alpha > 0) and kicks v and omega (rotation) of every particle by half_dt; returns the
// totals. Each force component loses fd = alpha |F| sign(v) (0 for v = 0), whose work is
// fd (v + dt/2 f/m) dt with the damped f; then v += (half_dt / m) f, omega += (half_dt / I) torque.
// tests/test_world.cpp (ParticlePass) keeps the scalar loop it replaced as the reference, with the
// damping work summed in the pass's order.
KickTotals damp_kick_check(Particles& p, double alpha, double dt, double half_dt, bool rotation);

// The same without damping (alpha = 0: `lost` is 0) for particles [begin, end) only: ranges can run
// on different threads, their checks added in any order (only whether the sum is finite counts).
KickTotals kick_check_range(Particles& p, double half_dt, bool rotation, std::size_t begin, std::size_t end);

// Particles [begin, end): v += (dt/2 / m) f, omega += (dt/2 / I) torque (rotation), x += dt v, then
// f and torque cleared for the next step's forces.
void kick_drift_range(Particles& p, std::size_t begin, std::size_t end, double dt, bool rotation);

}  // namespace shpb::solver
