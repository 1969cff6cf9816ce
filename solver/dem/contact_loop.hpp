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

// Whether law L has a per-bond state that this pass advances (L::state_moves): then the scatter
// advances it for the fast path's bonds with the speeds the kernel hands back.
template <class L>
bool state_advances(const typename L::Params& law) {
  return L::kBondState > 0 && L::state_moves(law);
}

// Whether the SIMD kernel hands back the intact bonds' relative speeds: for the law state's
// advance and for the rate certificate. A state that stands still (the filtered law at beta' = 0)
// needs no speeds: its bonds are plain springs on the fast path.
template <class L>
bool fast_path_speeds(const typename L::Params& law, bool certify) {
  return state_advances<L>(law) || certify;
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
    const bool certify = rate_certificate<L>();
    const bool speeds = loop::fast_path_speeds<L>(law, certify);
    reserve_bond_scratch(loop::kBondBlock, speeds);
    // The prefetch hints only while most bonds are intact (BondFrontPrefetch::kMostlyBroken).
    const bool hint = static_cast<std::size_t>(broken_tension + broken_shear) * BondFrontPrefetch::kMostlyBroken < n;
    for (std::size_t b0 = 0; b0 < n; b0 += loop::kBondBlock) {
      const std::size_t b1 = std::min(n, b0 + loop::kBondBlock);
      if (hint) bond_front_.before_block(particles, bonds.data(), n, loop::kBondBlock, b0 / loop::kBondBlock);
      // The certificate reads the law state of the block's bonds past a static strength, a sparse
      // walk the hardware prefetcher does not follow: ask for the block's state lines now, a kernel
      // pass ahead (measured -1 to -2 % of the contact time of a wave 3 / 159e4 run).
      if constexpr (L::kBondState > 0)
        if (certify)
          for (std::size_t b = b0; b < b1; ++b) __builtin_prefetch(bond_state.data() + b * L::kBondState);
      const std::size_t intact = intact_bond_forces(params.law, particles, bonds.data(), b0, b1, dt, rotation, speeds,
                                                    certify, bond_scratch_, 0);
      if (certify) certify_rate_holds<L>(0, intact, law, totals);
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
  const bool certify = rate_certificate<L>();
  const bool speeds = loop::fast_path_speeds<L>(law, certify);
  const std::size_t n = bonds.size();
  const std::size_t blocks = (n + kBondBlock - 1) / kBondBlock;
  const auto chunk_blocks = static_cast<std::size_t>(std::max(1, params.chunk_blocks));
  const std::size_t chunks = (blocks + chunk_blocks - 1) / chunk_blocks;
  // Two chunk-sized slots, used in turn (chunk c in slot c % 2): the helpers fill one while thread 0
  // scatters the other. A buffer of one entry per bond (43 MB at the paper's 296k bonds) would not
  // fit the cache: every chunk would be written to memory and read back from it.
  const std::size_t slot = chunk_blocks * kBondBlock;
  const std::size_t needed = chunks > 1 ? 2 * slot : n;
  reserve_bond_scratch(needed, speeds);
  std::vector<std::size_t>& intact = bond_scratch_.block_entries;  // each block's number of scratch entries
  if (intact.size() < blocks) intact.resize(blocks);
  auto entry = [&](std::size_t blk) {
    const std::size_t c = blk / chunk_blocks;
    return (c % 2) * slot + (blk - c * chunk_blocks) * kBondBlock;
  };
  auto evaluate = [&](std::size_t blk) {
    const std::size_t b0 = blk * kBondBlock;
    intact[blk] = intact_bond_forces(params.law, particles, bonds.data(), b0, std::min(n, b0 + kBondBlock), params.dt,
                                     params.rotation, speeds, certify, bond_scratch_, entry(blk));
  };
  auto scatter = [&](std::size_t blk) {
    const std::size_t b0 = blk * kBondBlock;
    if (certify) certify_rate_holds<L>(entry(blk), intact[blk], law, totals);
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

// Whether the contact pass of law L certifies rate holds (certify_rate_holds): the law allows it
// and a rate coefficient is not zero (with both zero the rate strengths are the static ones, and
// no bond past them holds).
template <class L>
bool World::rate_certificate() const {
  if constexpr (!L::kRateFastPath) return false;
  return params.law.beta_n_s_per_m != 0.0 || params.law.beta_s_s_per_m != 0.0;
}

// The intact bonds among scratch entries [first, first + count) that the kernel left to the full
// law because they are past a static strength, looked at again in SIMD lanes: those whose rate
// strengths surely hold (detail::surely_holds at L::rate_speeds) are marked simple, and the scatter
// applies them as the springs the full law would leave (the same force, shear force and state
// advance; no break, nothing dissipated or released). The exponents the full law would have
// clipped for them are counted here, as it would count them. Results are bit-identical to the full
// law's; only the path changes. Reads the scratch and the bond state, writes `simple`.
template <class L>
void World::certify_rate_holds(std::size_t first, std::size_t count, const typename L::Params& law_in,
                               LoopTotals& totals) {
  // A local copy: the list's int stores could alias the law's fields as far as the compiler knows,
  // and a reload inside the loop keeps it scalar.
  const typename L::Params law = law_in;
  BondScratch& s = bond_scratch_;
  std::uint8_t* const simple = s.simple.data();
  std::int32_t* const pending = s.pending.data() + first;
  std::size_t m = 0;
  for (std::size_t k = first; k < first + count; ++k) {  // branch-free: the flags are unpredictable
    pending[m] = static_cast<std::int32_t>(k);
    m += simple[k] == 0;
  }
  if (m == 0) return;
  // A whole number of SIMD lanes: the list is padded with copies of its last entry, whose verdicts
  // are not counted, so that a block with few pending bonds does not run them one by one (the
  // loop's scalar remainder).
  const std::size_t padded = (m + kCertifyLanes - 1) / kCertifyLanes * kCertifyLanes;
  for (std::size_t t = m; t < padded; ++t) pending[t] = pending[m - 1];
  const double *FN = s.normal.data(), *VN = s.speed_n.data();
  const double *T0 = s.speed_t[0].data(), *T1 = s.speed_t[1].data(), *T2 = s.speed_t[2].data();
  const double *S0 = s.shear[0].data(), *S1 = s.shear[1].data(), *S2 = s.shear[2].data();
  // The pending bonds' law state, copied to columns (component c of list entry t at
  // c * padded + t): the vectoriser does not gather from the bonds' interleaved records.
  constexpr std::size_t kState = L::kBondState;
  if (s.pending_state.size() < kState * padded) s.pending_state.resize(kState * padded);
  double* const state = s.pending_state.data();
  if constexpr (kState > 0) {
    const std::int32_t* const bond = s.bond.data();
    for (std::size_t t = 0; t < padded; ++t) {
      const double* from = bond_state.data() + static_cast<std::size_t>(bond[pending[t]]) * kState;
      for (std::size_t c = 0; c < kState; ++c) state[c * padded + t] = from[c];
    }
  }
  const auto stride = static_cast<std::ptrdiff_t>(padded);
  std::int64_t bounded = 0, held = 0;
  // Groups of exactly kCertifyLanes: a loop of constant trip count vectorises with no remainder.
  for (std::size_t t0 = 0; t0 < padded; t0 += kCertifyLanes)
#pragma omp simd reduction(+ : bounded, held)
    for (std::size_t t = t0; t < t0 + kCertifyLanes; ++t) {
      const std::int32_t k = pending[t];
      double speed_n = 0.0, speed_t = 0.0;
      L::rate_speeds(law, state + t, stride, VN[k], T0[k], T1[k], T2[k], speed_n, speed_t);
      const double s2 = (S0[k] * S0[k] + S1[k] * S1[k]) + S2[k] * S2[k];
      bool clipped = false;
      const bool holds = detail::surely_holds(law, FN[k], s2, speed_n, speed_t, clipped);
      // The verdict replaces the entry in the list: >= 0 holds, -1 goes to the full law.
      pending[t] = holds ? k : -1;
      const bool counted = holds & (t < m);
      bounded += counted & clipped;
      held += counted;
    }
  for (std::size_t t = 0; t < m; ++t)
    if (pending[t] >= 0) simple[pending[t]] = 1;
  totals.bounded += bounded;
  rate_held += held;
}

// Applies bonds [begin, end), whose intact members' fast-path results sit at scratch entries first,
// first + 1, ...: a simple bond's force, torques and shear force as computed (and its law state
// advanced with the speeds the kernel handed back); a dormant broken bond (update_neighbours) not at
// all; any other bond through the full law. A bond's flag changes only here, while it is applied,
// so `bonded` read before applying it is the kernel's.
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
  const bool advance = loop::state_advances<L>(law);  // then the kernel handed back the speeds
  if (advance) {
    VN = s.speed_n.data();
    T0 = s.speed_t[0].data();
    T1 = s.speed_t[1].data();
    T2 = s.speed_t[2].data();
  }
  Vec3* const f = particles.f.data();
  Vec3* const torque = particles.torque.data();
  Contact* const bond = bonds.data();
  const std::uint8_t* const dormant = bond_dormant_.size() == bonds.size() ? bond_dormant_.data() : nullptr;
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
    if (!c.h.bonded && dormant && dormant[b]) continue;  // cannot touch: the law would do nothing
    if (!c.h.bonded || !simple[k]) {
      flush();
      full_law_bond<L>(b, law, totals);
      continue;
    }
    if constexpr (L::kBondState > 0)
      if (advance) L::advance_bond_state(law, &bond_state[b * L::kBondState], VN[k], Vec3(T0[k], T1[k], T2[k]));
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
  const BreakMode mode =
      loop::contact_force<L>(law, particles, bonds[b], state, params.dt, params.rotation, totals, point);
  if (mode == BreakMode::none) return;
  events.push_back(BreakEvent{time, point, mode, static_cast<std::int32_t>(b)});
  (mode == BreakMode::tension ? broken_tension : broken_shear) += 1;
}

}  // namespace shpb::solver
