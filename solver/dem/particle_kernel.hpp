// The per-particle pass that ends a step (World::damp_kick_and_check): local damping, the second
// half kick and the finite check, in SIMD lanes (one particle per lane), with the damping's work
// summed in particle order so that the energy ledger is the scalar loop's to the last bit.
#pragma once

#include "solver/dem/particles.hpp"

namespace shpb::solver {

struct KickTotals {
  double check = 0.0;  // a sum over every particle's x, v and omega: non-finite iff one of them is (or it overflowed)
  double lost = 0.0;   // the work of the damping forces (J), summed as the scalar loop sums it
};

// Damps (alpha > 0) and kicks v and omega (rotation) of every particle by half_dt; returns the
// totals. The arithmetic of each particle is that of the expressions in world.cpp's history: each
// force component loses alpha |F| sign(v) (0 for v = 0), whose work is fd (v + dt/2 f/m) dt with
// the damped f; then v += (half_dt / m) f, omega += (half_dt / I) torque.
KickTotals damp_kick_check(Particles& p, double alpha, double dt, double half_dt, bool rotation);

}  // namespace shpb::solver
