// The contact loop, the hot path of World::step: one pass over the bonds (intact ones through the
// SIMD fast path of bond_kernel.hpp where the law allows it, the rest through the law) and one over
// the other contacts, each a pure law evaluation and a scatter of forces and torques. A template
// over the law type L (contact_law.hpp), instantiated once per law by its table entry
// (law_style.hpp): the law's evaluate is inlined into the loop, no call per contact.
//
// Determinism: every sum is taken in bond order, then contact order, whatever the path, block size
// or thread count. Pairs that carry nothing (open, unbonded, no shear history) are skipped after
// the distance test.
#pragma once

#include <algorithm>
#include <cmath>

#if defined(SHPB_OPENMP)
#include <omp.h>
#endif

#include "solver/dem/bond_kernel.hpp"
#include "solver/dem/world.hpp"

namespace shpb::solver {

namespace loop {

constexpr std::size_t kBondBlock = 128;  // bonds per fast-path block: 13 kB of scratch

// Evaluates one particle-particle contact through law L and scatters its force and torques.
// Returns the break mode for the caller to record as an event. Always inlined into the contact
// loop (see spring_bond_step()). `state`: the bond's law state (null for a non-bond contact).
template <class L>
[[gnu::always_inline]] inline BreakMode contact_force(const typename L::Params& law, Particles& p, Contact& c,
                                                      double* state, double dt, bool rotation, LoopTotals& totals,
                                                      Vec3& point) {
  const Vec3 d = p.x[c.j] - p.x[c.i];
  const double dist2 = d.squaredNorm();
  const double ri = p.radius[c.i], rj = p.radius[c.j];
  const double reach = ri + rj - c.h.delta0;
  // Open and unbonded with no shear memory: nothing to do.
  if (!c.h.bonded && dist2 >= reach * reach && c.h.fs.squaredNorm() == 0.0) return BreakMode::none;

  const double dist = std::sqrt(dist2);
  const Vec3 n = d * (1.0 / dist);  // one division, not three
  const double delta = ri + rj - dist;
  const double ai = ri - 0.5 * delta, aj = rj - 0.5 * delta;  // lever arms to the contact point

  // Contact-point velocity of j relative to i: v_j - v_i - (aj w_j + ai w_i) x n (one cross product).
  Vec3 v_rel = p.v[c.j] - p.v[c.i];
  if (rotation) v_rel -= (aj * p.omega[c.j] + ai * p.omega[c.i]).cross(n);

  const ContactResult r = L::evaluate(law, ContactKinematics{n, delta, v_rel, dt}, c.h, state);
  totals.friction += r.dissipated;
  totals.released += r.released;
  totals.bounded += r.exponent_bounded ? 1 : 0;

  const Vec3 force = r.fn * n + c.h.fs;  // on j
  p.f[c.j] += force;
  p.f[c.i] -= force;
  if (rotation) {
    const Vec3 nxfs = n.cross(c.h.fs);
    p.torque[c.i] -= ai * nxfs;
    p.torque[c.j] -= aj * nxfs;
  }
  if (r.broke != BreakMode::none) point = p.x[c.i] + ai * n;
  return r.broke;
}

}  // namespace loop

template <class L>
void World::contact_pass() {
  // Local copies: the force scatter writes doubles, which could alias params as far as the
  // compiler knows, and would make it reload the law's constants for every contact.
  const typename L::Params law = L::params(params.law, params.law_options, params.dt);
  const double dt = params.dt;
  const bool rotation = params.rotation;
  LoopTotals totals;
  Vec3 point;
  const std::size_t n = bonds.size();
  if (!params.fast_bonds || !L::kFastPath) {
    for (std::size_t b = 0; b < n; ++b) full_law_bond<L>(b, law, totals);
  } else if (params.threads > 1 && openmp_available()) {
    pipelined_bond_forces<L>(law, totals);
  } else {
    // Blocks small enough for the buffer to stay in L1 between the kernel and the scatter.
    constexpr bool speeds = L::kBondState > 0;
    if (bond_scratch_.size() < loop::kBondBlock) bond_scratch_.resize(loop::kBondBlock, speeds);
    for (std::size_t b0 = 0; b0 < n; b0 += loop::kBondBlock) {
      const std::size_t b1 = std::min(n, b0 + loop::kBondBlock);
      intact_bond_forces(params.law, particles, bonds.data(), b0, b1, dt, rotation, speeds, bond_scratch_, 0);
      scatter_bonds<L>(b0, b1, 0, law, totals);
    }
  }
  for (auto& c : contacts) loop::contact_force<L>(law, particles, c, nullptr, dt, rotation, totals, point);
  energy.friction += totals.friction;
  energy.released += totals.released;
  exponent_bounded += totals.bounded;
}

// A pipeline over chunks of blocks: thread 0 scatters chunk c - 1 in bond order while the others
// evaluate chunk c (a pure function of the state: it reads positions and velocities and the
// chunk's own bonds, none of which the scatter writes). The order of every sum is the serial
// loop's, so the result is bit-identical to one thread; chunks are small enough that a chunk's
// buffer is still in cache when it is scattered. Scratch entries: two slots of one chunk each.
template <class L>
void World::pipelined_bond_forces([[maybe_unused]] const typename L::Params& law, [[maybe_unused]] LoopTotals& totals) {
#if defined(SHPB_OPENMP)
  using loop::kBondBlock;
  constexpr bool speeds = L::kBondState > 0;
  const std::size_t n = bonds.size();
  const std::size_t blocks = (n + kBondBlock - 1) / kBondBlock;
  const auto chunk_blocks = static_cast<std::size_t>(std::max(1, params.chunk_blocks));
  const std::size_t chunks = (blocks + chunk_blocks - 1) / chunk_blocks;
  // Two chunk-sized slots, used in turn (chunk c in slot c % 2): the helpers fill one while thread 0
  // scatters the other. A buffer of one entry per bond (43 MB at the paper's 296k bonds) would not
  // fit the cache: every chunk would be written to memory and read back from it.
  const std::size_t slot = chunk_blocks * kBondBlock;
  const std::size_t needed = chunks > 1 ? 2 * slot : n;
  if (bond_scratch_.size() < needed) bond_scratch_.resize(needed, speeds);
  auto entry = [&](std::size_t blk) {
    const std::size_t c = blk / chunk_blocks;
    return (c % 2) * slot + (blk - c * chunk_blocks) * kBondBlock;
  };
  auto evaluate = [&](std::size_t blk) {
    const std::size_t b0 = blk * kBondBlock;
    intact_bond_forces(params.law, particles, bonds.data(), b0, std::min(n, b0 + kBondBlock), params.dt,
                       params.rotation, speeds, bond_scratch_, entry(blk));
  };
  auto scatter = [&](std::size_t blk) {
    const std::size_t b0 = blk * kBondBlock;
    scatter_bonds<L>(b0, std::min(n, b0 + kBondBlock), entry(blk), law, totals);
  };
  auto chunk_end = [&](std::size_t c) { return std::min(blocks, (c + 1) * chunk_blocks); };
#pragma omp parallel num_threads(params.threads)
  {
    const auto tid = static_cast<std::size_t>(omp_get_thread_num());
    const auto helpers = static_cast<std::size_t>(omp_get_num_threads()) - 1;
    if (helpers == 0) {  // the runtime gave a team of one
      for (std::size_t blk = 0; blk < blocks; ++blk) {
        evaluate(blk);
        scatter(blk);
      }
    } else {
      for (std::size_t c = 0; c <= chunks; ++c) {
        if (tid == 0) {
          if (c > 0)
            for (std::size_t blk = (c - 1) * chunk_blocks; blk < chunk_end(c - 1); ++blk) scatter(blk);
        } else if (c < chunks) {
          for (std::size_t blk = c * chunk_blocks + (tid - 1); blk < chunk_end(c); blk += helpers) evaluate(blk);
        }
#pragma omp barrier
      }
    }
  }
#endif
}

// Applies bonds [begin, end), whose intact members' fast-path results sit at scratch entries first,
// first + 1, ...: a simple bond's force, torques and shear force as computed (and its law state
// advanced with the speeds the kernel handed back); any other bond through the full law. A bond's
// flag changes only here, while it is applied, so `bonded` read before applying it is the kernel's.
//
// Particle i's force and torque stay in registers over a run of consecutive simple bonds with the
// same i (bonds are sorted by (i, j), so a particle's bonds as i are one run): the same subtractions
// in the same order as p.f[i] -= force bond by bond, hence bit-identical, without the store and
// reload through memory that chained one bond's update to the next. No bond of the run has i as its
// j (j != i), and the registers go back to memory before any full-law bond and at the end.
template <class L>
void World::scatter_bonds(std::size_t begin, std::size_t end, std::size_t first, const typename L::Params& law,
                          LoopTotals& totals) {
  // Raw pointers in locals: through the vectors' members the compiler would reload every data
  // pointer after each store of a force, since a double store might alias them.
  const BondScratch& s = bond_scratch_;
  const double *F0 = s.force[0].data(), *F1 = s.force[1].data(), *F2 = s.force[2].data();
  const double *A0 = s.torque_i[0].data(), *A1 = s.torque_i[1].data(), *A2 = s.torque_i[2].data();
  const double *B0 = s.torque_j[0].data(), *B1 = s.torque_j[1].data(), *B2 = s.torque_j[2].data();
  const double *S0 = s.shear[0].data(), *S1 = s.shear[1].data(), *S2 = s.shear[2].data();
  const std::uint8_t* simple = s.simple.data();
  const double *VN = nullptr, *T0 = nullptr, *T1 = nullptr, *T2 = nullptr;
  if constexpr (L::kBondState > 0) {
    VN = s.speed_n.data();
    T0 = s.speed_t[0].data();
    T1 = s.speed_t[1].data();
    T2 = s.speed_t[2].data();
  }
  Vec3* const f = particles.f.data();
  Vec3* const torque = particles.torque.data();
  Contact* const bond = bonds.data();
  const bool rotation = params.rotation;
  std::size_t next = first;
  std::int32_t run_i = -1;  // the particle whose force and torque the registers hold (-1: none)
  Vec3 fi = Vec3::Zero(), ti = Vec3::Zero();
  auto flush = [&] {
    if (run_i < 0) return;
    f[run_i] = fi;
    if (rotation) torque[run_i] = ti;
    run_i = -1;
  };
  for (std::size_t b = begin; b < end; ++b) {
    Contact& c = bond[b];
    // Broken bonds have no scratch entry; each intact one takes the next.
    const std::size_t k = c.h.bonded ? next++ : next;
    if (!c.h.bonded || !simple[k]) {
      flush();
      full_law_bond<L>(b, law, totals);
      continue;
    }
    if constexpr (L::kBondState > 0)
      L::advance_bond_state(law, &bond_state[b * L::kBondState], VN[k], Vec3(T0[k], T1[k], T2[k]));
    c.h.fs = Vec3(S0[k], S1[k], S2[k]);
    if (c.i != run_i) {
      flush();
      run_i = c.i;
      fi = f[run_i];
      if (rotation) ti = torque[run_i];
    }
    const Vec3 force(F0[k], F1[k], F2[k]);
    f[c.j] += force;
    fi -= force;
    if (rotation) {
      ti -= Vec3(A0[k], A1[k], A2[k]);
      torque[c.j] -= Vec3(B0[k], B1[k], B2[k]);
    }
  }
  flush();
}

// bonds[b] through the full law, its break (if any) recorded as an event. `law` is the caller's
// local copy (see contact_pass).
template <class L>
void World::full_law_bond(std::size_t b, const typename L::Params& law, LoopTotals& totals) {
  Vec3 point;
  double* state = L::kBondState > 0 ? &bond_state[b * L::kBondState] : nullptr;
  const BreakMode mode = loop::contact_force<L>(law, particles, bonds[b], state, params.dt, params.rotation, totals,
                                                point);
  if (mode == BreakMode::none) return;
  events.push_back(BreakEvent{time, point, mode, static_cast<std::int32_t>(b)});
  (mode == BreakMode::tension ? broken_tension : broken_shear) += 1;
}

}  // namespace shpb::solver
