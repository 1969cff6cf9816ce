// The contact loop, the hot path of World::step: one pass over the bonds (intact ones through the
// SIMD fast path of bond_kernel.hpp where the law allows it, the rest through the law) and one over
// the other contacts, each a pure law evaluation and a scatter of forces and torques. A template
// over the law type L (contact_law.hpp), instantiated once per law by its table entry
// (law_style.hpp): the law's evaluate is inlined into the loop, no call per contact.
//
// Determinism: every particle's sums are taken in bond order, then contact order, whatever the
// path, block size or thread count (with threads, each segment of particles sums its own in that
// order: segmented_pass). Pairs that carry nothing (open, unbonded, no shear history) are skipped after
// the distance test.
#pragma once

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <limits>

#include "solver/dem/bond_kernel.hpp"
#include "solver/dem/task_pool.hpp"
#include "solver/dem/world.hpp"

namespace shpb::solver {

namespace loop {

constexpr std::size_t kBondBlock = BondScratch::kEntries;  // the most bonds per fast-path block: 40 kB of scratch

// The fast path's blocks of bonds [lo, hi) when the kernel reads the intact list (World::intact_list,
// sorted): blocks of up to `block` of the listed bonds in [lo, hi). Calls fn(b0, b1, k0, k1, k_end)
// for each, in order: list entries [k0, k1), and the bonds [b0, b1) the scatter walks, from the
// block's first listed bond (lo for the first block) to the next block's (hi after the last); k_end
// is the end of the entries of [lo, hi) (the records' hint stays below it).
template <class Fn>
void listed_blocks(const std::vector<std::int32_t>& list, std::size_t lo, std::size_t hi, std::size_t block, Fn&& fn) {
  const auto at = [&](std::size_t b) {
    return static_cast<std::size_t>(std::lower_bound(list.begin(), list.end(), static_cast<std::int32_t>(b)) -
                                    list.begin());
  };
  const std::size_t k_lo = at(lo), k_hi = at(hi);
  for (std::size_t k0 = k_lo;; k0 += block) {
    const std::size_t k1 = std::min(k_hi, k0 + block);
    const std::size_t b0 = k0 == k_lo ? lo : static_cast<std::size_t>(list[k0]);
    const std::size_t b1 = k1 == k_hi ? hi : static_cast<std::size_t>(list[k1]);
    fn(b0, b1, k0, k1, k_hi);
    if (k1 == k_hi) return;
  }
}

// What one particle-particle contact through law L gives its two particles (contact_evaluate).
struct ContactOutcome {
  Vec3 n, force, nxfs;  // the normal (i to j), the force on j, n x fs (the torques' direction)
  double ai = 0.0, aj = 0.0;
  ContactResult r;
};

// Whether a pair carries nothing this step, so that its law would return at once: not bonded, not
// closer than its reach r_i + r_j - delta0 (dist2 the squared distance), and no shear memory.
[[gnu::always_inline]] inline bool carries_nothing(const ContactHistory& h, double dist2, double reach) {
  return !h.bonded && dist2 >= reach * reach && h.fs.squaredNorm() == 0.0;
}

// Evaluates one particle-particle contact through law L on history h and law state `state`
// (NoState's zeros for a non-bond contact, never read), which it advances; writes no particle.
// False: the pair carries nothing (o untouched). Always inlined (see spring_bond_step()).
template <class L>
[[gnu::always_inline]] inline bool contact_evaluate(const typename L::Params& law, const Particles& p, const Contact& c,
                                                    ContactHistory& h, double* state, double dt, bool rotation,
                                                    ContactOutcome& o) {
  const Vec3 d = p.x[c.j] - p.x[c.i];
  const double dist2 = d.squaredNorm();
  const double ri = p.radius[c.i], rj = p.radius[c.j];
  const double reach = ri + rj - h.delta0;
  if (carries_nothing(h, dist2, reach)) return false;

  const double dist = std::sqrt(dist2);
  o.n = d * (1.0 / dist);  // one division, not three
  const Vec3& n = o.n;
  const double delta = ri + rj - dist;
  o.ai = ri - 0.5 * delta;  // lever arms to the contact point
  o.aj = rj - 0.5 * delta;

  // Contact-point velocity of j relative to i: v_j - v_i - (aj w_j + ai w_i) x n (one cross product).
  Vec3 v_rel = p.v[c.j] - p.v[c.i];
  if (rotation) v_rel -= (o.aj * p.omega[c.j] + o.ai * p.omega[c.i]).cross(n);

  o.r = L::evaluate(law, ContactKinematics{n, delta, v_rel, dt}, h, state);
  o.force = o.r.fn * n + h.fs;  // on j
  if (rotation) o.nxfs = n.cross(h.fs);
  return true;
}

// Evaluates one particle-particle contact through law L and scatters its force and torques (to j
// only where `to_j`; i is always the caller's). Returns the break mode for the caller to record as
// an event. Always inlined into the contact loop. `state`: the bond's law state (NoState's zeros for
// a contact that is not a bond).
template <class L>
[[gnu::always_inline]] inline BreakMode contact_force(const typename L::Params& law, Particles& p, Contact& c,
                                                      double* state, double dt, bool rotation, LoopTotals& totals,
                                                      Vec3& point, bool to_j = true) {
  ContactOutcome o;
  if (!contact_evaluate<L>(law, p, c, c.h, state, dt, rotation, o)) return BreakMode::none;
  totals.add(o.r);
  if (to_j) p.f[c.j] += o.force;
  p.f[c.i] -= o.force;
  if (rotation) {
    p.torque[c.i] -= o.ai * o.nxfs;
    if (to_j) p.torque[c.j] -= o.aj * o.nxfs;
  }
  if (o.r.broke != BreakMode::none) point = p.x[c.i] + o.ai * o.n;
  return o.r.broke;
}

// The contacts that are not bonds are sorted by (i, j) like the bonds, and their j's lie in the
// same band of particles, but no plan brings them in (the particle front follows the bonds' blocks):
// from the front's size on, the loop over them asks for pair m + kPairsAhead's j as it evaluates
// pair m. Measured within one process (on and off every 8 contact passes; docs/performance.md): the
// contact pass took 0.978-0.999 of its time without on the paper specimen's bench, 0.919-0.963 on
// its 8x tile and 0.992 over a breaking SHPB run at the paper's resolution, but 0.996-1.001 over one
// at resolution scale 1.6 (13,832 particles) and 0.997-1.009 from 6,358 particles down, where the
// particles stay in the caches: hence the front's size.
constexpr std::size_t kPairsAhead = 16;

// Asks for what the distance test of pair c reads of particle j: its position (24 bytes, which may
// straddle two lines) and its radius. A hint: nothing computed depends on it.
[[gnu::always_inline]] inline void prefetch_pair(const Particles& p, const Contact& c) {
  const char* const x = reinterpret_cast<const char*>(p.x.data() + c.j);
  __builtin_prefetch(x);
  __builtin_prefetch(x + sizeof(Vec3) - 1);
  __builtin_prefetch(p.radius.data() + c.j);
}

// The law state handed to a contact that is not a bond: zeros that its law never reads (it reads and
// advances a state only for a bond), so that no null pointer reaches a law that reads its state.
template <class L>
struct NoState {
  double v[L::kBondState > 0 ? L::kBondState : 1] = {};
};

// The contacts [begin, end) of `pairs` through law L (contact_force), the j of each one kPairsAhead
// on asked for ahead where `ahead` (loop::prefetch_pair); to_j: whether a pair's j is the caller's.
template <class L, class ToJ>
[[gnu::always_inline]] inline void contact_range(const typename L::Params& law, Particles& p, Contact* pairs,
                                                 std::size_t begin, std::size_t end, bool ahead, double dt,
                                                 bool rotation, LoopTotals& totals, ToJ&& to_j) {
  NoState<L> none;
  Vec3 point;
  for (std::size_t m = begin; m < end; ++m) {
    if (ahead && m + kPairsAhead < end) prefetch_pair(p, pairs[m + kPairsAhead]);
    Contact& c = pairs[m];
    contact_force<L>(law, p, c, none.v, dt, rotation, totals, point, to_j(c));
  }
}

// What contact c would add to particle j this step, evaluated on copies of its history and law
// state (nothing is written): the numbers contact_force gives j, for a thread that owns j but not
// the contact (World::segmented_pass). False: the pair carries nothing.
template <class L>
[[gnu::always_inline]] inline bool contact_force_on_j(const typename L::Params& law, const Particles& p,
                                                      const Contact& c, const double* state, double dt, bool rotation,
                                                      JSideForce& out) {
  ContactHistory h = c.h;
  double copy[L::kBondState > 0 ? L::kBondState : 1] = {};
  if (state)
    for (std::size_t k = 0; k < L::kBondState; ++k) copy[k] = state[k];
  ContactOutcome o;
  // Always the copy (zeros for a contact that is not a bond, whose law reads no state): no null
  // path for the compiler to follow into a law that reads its state.
  if (!contact_evaluate<L>(law, p, c, h, copy, dt, rotation, o)) return false;
  out.j = c.j;
  out.force = o.force;
  out.torque = rotation ? Vec3(o.aj * o.nxfs) : Vec3::Zero();
  return true;
}

// Whether every one of flags[0], ..., flags[n - 1] is 1 (BondScratch::simple).
inline bool all_set(const std::uint8_t* flags, std::size_t n) {
  std::uint8_t all = 1;
  for (std::size_t k = 0; k < n; ++k) all &= flags[k];
  return all != 0;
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
  totals.events = &events;
  const std::size_t events_before = events.size();
  intact_used_ = false;
  const std::size_t n = bonds.size();
  const bool threaded = params.fast_bonds && L::kFastPath && params.threads > 1 && threads_available();
  if (threaded) plan_segments(static_cast<std::size_t>(params.segments > 0 ? params.segments : params.threads));
  if (threaded && segments_.usable) {
    segmented_pass<L>(law, totals);
  } else if (!params.fast_bonds || !L::kFastPath) {
    for (std::size_t b = 0; b < n; ++b) full_law_bond<L>(b, law, totals);
  } else {
    // Blocks small enough for the buffer to stay in L1 between the kernel and the scatter.
    const bool certify = rate_certificate<L>();
    const bool speeds = loop::fast_path_speeds<L>(law, certify);
    BondFrontPrefetch::Cursor front;
    const bool hints = prefetching() && bond_front_.plan(particles, bonds.data(), n, bond_block());
    if (bond_blocks<L, false>(0, n, intact_list(), law, totals, bond_scratch_, certify, speeds, 0,
                              hints ? &front : nullptr))
      intact_stale_ = true;
  }
  if (!(threaded && segments_.usable))
    loop::contact_range<L>(law, particles, contacts.data(), 0, contacts.size(), pairs_ahead(), dt, rotation, totals,
                           [](const Contact&) { return true; });
  energy.friction += totals.friction;
  energy.released += totals.released;
  exponent_bounded += totals.bounded;
  rate_held += totals.held;
  row_blocks += totals.row_blocks;
  past_static += totals.past_static + totals.held;
  broken_tension += totals.tension;
  broken_shear += totals.shear;
  keep_intact_list(events_before);
}

// The contact pass on threads, one task per segment of particles (PassSegments): a task sums every
// force and torque on its own particles, in the serial loop's order, and on no other particle; it
// alone writes its own bonds and contacts (those whose i is in it). So each particle's sums are
// the serial loop's, bit for bit, whatever the threads or the segments, with no barrier between
// tasks but one: first every task evaluates, on copies, the earlier segments' bonds and contacts
// that reach its particles as j (the border, a few per cent of the bonds), applies the bonds'
// forces and runs its own bonds up to the first that a later border reads; then, once all have,
// each runs the rest of its bonds, applies its border's contacts and runs its own contacts. The
// events and the friction and release terms are joined in segment order afterwards: the serial
// loop's order.
template <class L>
void World::segmented_pass(const typename L::Params& law, LoopTotals& totals) {
  using loop::kBondBlock;
  const bool certify = rate_certificate<L>();
  const bool speeds = loop::fast_path_speeds<L>(law, certify);
  const double dt = params.dt;
  const bool rotation = params.rotation;
  const std::size_t count = segments_.work.size();
  TaskPool& pool = task_pool();
  const auto threads = static_cast<std::size_t>(pool.workers());
  if (thread_scratch_.size() < threads) thread_scratch_.resize(threads);
  const std::uint8_t* const dormant = bond_dormant_.size() == bonds.size() ? bond_dormant_.data() : nullptr;
  const std::vector<std::int32_t>* const intact = intact_list();  // null: blocks of bond indices
  // The particle front's plan is made before the tasks share it.
  const bool hints = prefetching() && bond_front_.plan(particles, bonds.data(), bonds.size(), bond_block());
  const bool ahead = pairs_ahead();
  // A border's forces on its segment's particles, in the serial loop's order.
  auto apply = [&](const std::vector<JSideForce>& list) {
    for (const JSideForce& e : list) {
      particles.f[e.j] += e.force;
      if (rotation) particles.torque[e.j] -= e.torque;
    }
  };
  // The border phase. Each task evaluates, on copies, the earlier segments' bonds and contacts on
  // its particles (its border), applies the bonds' forces, and runs its own bonds before its split
  // (which no later border reads), while the other tasks read their borders.
  pool.run(count, [&](std::size_t s, int worker) {
    BondScratch& scratch = thread_scratch_[static_cast<std::size_t>(worker)];
    PassSegments::Work& w = segments_.work[s];
    w.bond_j.clear();
    w.contact_j.clear();
    JSideForce js;
    const std::vector<std::int32_t>& border = segments_.bond_border[s];
    for (std::size_t t0 = 0; t0 < border.size(); t0 += kBondBlock) {
      const std::size_t t1 = std::min(border.size(), t0 + kBondBlock);
      intact_bond_forces_listed(params.law, particles, bonds.data(), border.data() + t0, t1 - t0, dt, rotation,
                                scratch);
      std::size_t e = 0;  // broken bonds have no scratch entry; each intact one takes the next
      for (std::size_t t = t0; t < t1; ++t) {
        const auto b = static_cast<std::size_t>(border[t]);
        const Contact& c = bonds[b];
        if (c.h.bonded && scratch.simple[e]) {
          js.j = c.j;
          js.force = Vec3(scratch.force[0][e], scratch.force[1][e], scratch.force[2][e]);
          js.torque =
              rotation ? Vec3(scratch.torque_j[0][e], scratch.torque_j[1][e], scratch.torque_j[2][e]) : Vec3::Zero();
          w.bond_j.push_back(js);
          ++e;
          continue;
        }
        e += c.h.bonded ? 1 : 0;
        if (!c.h.bonded && dormant && dormant[b]) continue;
        const double* state = L::kBondState > 0 ? &bond_state[b * L::kBondState] : nullptr;
        if (loop::contact_force_on_j<L>(law, particles, c, state, dt, rotation, js)) w.bond_j.push_back(js);
      }
    }
    for (const std::int32_t m : segments_.contact_border[s])
      if (loop::contact_force_on_j<L>(law, particles, contacts[static_cast<std::size_t>(m)], nullptr, dt, rotation, js))
        w.contact_j.push_back(js);
    const std::int32_t hi = segments_.particle_begin[s + 1];
    w.events.clear();
    w.bond_terms.clear();
    w.contact_terms.clear();
    w.totals = LoopTotals{};
    w.totals.events = &w.events;
    w.totals.terms = &w.bond_terms;
    apply(w.bond_j);
    w.front = BondFrontPrefetch::Cursor{static_cast<std::size_t>(segments_.particle_begin[s]),
                                        static_cast<std::size_t>(hi)};
    w.missed = bond_blocks<L, true>(segments_.bond_begin[s], segments_.bond_split[s], intact, law, w.totals, scratch,
                                    certify, speeds, hi, hints ? &w.front : nullptr);
  });
  // The rest of each segment's own bonds, then its contacts (every border is read: run() returned).
  pool.run(count, [&](std::size_t s, int worker) {
    BondScratch& scratch = thread_scratch_[static_cast<std::size_t>(worker)];
    PassSegments::Work& w = segments_.work[s];
    const std::int32_t hi = segments_.particle_begin[s + 1];
    w.missed |= bond_blocks<L, true>(segments_.bond_split[s], segments_.bond_begin[s + 1], intact, law, w.totals,
                                     scratch, certify, speeds, hi, hints ? &w.front : nullptr);
    w.totals.terms = &w.contact_terms;
    apply(w.contact_j);
    loop::contact_range<L>(law, particles, contacts.data(), segments_.contact_begin[s], segments_.contact_begin[s + 1],
                           ahead, dt, rotation, w.totals, [hi](const Contact& c) { return c.j < hi; });
  });
  // The serial loop's order: every bond's terms, segment by segment, then every contact's.
  for (const auto& w : segments_.work)
    for (const auto& [friction, released] : w.bond_terms) {
      totals.friction += friction;
      totals.released += released;
    }
  for (const auto& w : segments_.work) {
    for (const auto& [friction, released] : w.contact_terms) {
      totals.friction += friction;
      totals.released += released;
    }
    totals.bounded += w.totals.bounded;
    totals.held += w.totals.held;
    totals.row_blocks += w.totals.row_blocks;
    totals.past_static += w.totals.past_static;
    totals.tension += w.totals.tension;
    totals.shear += w.totals.shear;
    intact_stale_ = intact_stale_ || w.missed;
    events.insert(events.end(), w.events.begin(), w.events.end());
  }
}

template <class L, bool kSegment>
bool World::bond_blocks(std::size_t lo, std::size_t hi, const std::vector<std::int32_t>* intact,
                        const typename L::Params& law, LoopTotals& totals, BondScratch& s, bool certify, bool speeds,
                        std::int32_t j_end, BondFrontPrefetch::Cursor* front) {
  bool missed = false;
  const std::size_t block = bond_block();
  // The records' hint stays within [lo, hi): with threads, the bonds past hi are another segment's.
  // It asks for the records of the block that begins kRecordsAhead whole records' blocks on (the
  // same distance in bonds whatever the block).
  const bool ahead = records_ahead();  // the records beyond the caches
  constexpr std::size_t kAhead = kRecordsAhead * loop::kBondBlock;
  if (intact) {
    loop::listed_blocks(*intact, lo, hi, block, [&](std::size_t b0, std::size_t b1, std::size_t k0, std::size_t k1,
                                                    std::size_t m) {
      if (front && b1 > b0) bond_front_.ask(particles, (b1 - 1) / block, *front);
      if (ahead)
        prefetch_listed_records(bonds.data(), intact->data(), std::min(m, k0 + kAhead), std::min(m, k0 + kAhead + block));
      missed |= bond_block<L, kSegment>(b0, b1, intact->data() + k0, k1 - k0, law, totals, s, certify, speeds, j_end);
    });
    return missed;
  }
  for (std::size_t b0 = lo; b0 < hi; b0 += block) {
    if (ahead) prefetch_bond_records(bonds.data(), std::min(hi, b0 + kAhead), std::min(hi, b0 + kAhead + block));
    const std::size_t b1 = std::min(hi, b0 + block);
    // The plan's block of the block's last bond: a segment's blocks need not begin at a multiple of the block.
    if (front) bond_front_.ask(particles, (b1 - 1) / block, *front);
    bond_block<L, kSegment>(b0, b1, nullptr, 0, law, totals, s, certify, speeds, j_end);
  }
  return false;
}

template <class L, bool kSegment>
bool World::bond_block(std::size_t b0, std::size_t b1, const std::int32_t* listed, std::size_t count,
                       const typename L::Params& law, LoopTotals& totals, BondScratch& s, bool certify, bool speeds,
                       std::int32_t j_end) {
  // The certificate reads the law state of the block's bonds past a static strength, a sparse walk
  // the hardware prefetcher does not follow, and the scatter then advances every intact bond's:
  // ask for the block's state lines now, a kernel pass ahead (measured -1 to -2 % of the contact time
  // of a wave 3 / 159e4 run). A bond's state (64 bytes for the filtered law) begins anywhere in a
  // line and mostly ends in the next: the intact list's bonds are sparse, so both lines of each are
  // asked for (the second took the contact pass to 0.979-0.990 of its time without it, in breaking
  // runs at the paper's resolution and at scale 1.6; docs/performance.md), while the states of a
  // block of bond indices tile their lines and each bond's first line covers them all.
  if constexpr (L::kBondState > 0)
    if (certify && prefetching()) {
      if (listed)
        for (std::size_t t = 0; t < count; ++t) {
          const double* const state = bond_state.data() + static_cast<std::size_t>(listed[t]) * L::kBondState;
          __builtin_prefetch(state);
          __builtin_prefetch(state + L::kBondState - 1);
        }
      else
        for (std::size_t b = b0; b < b1; ++b) __builtin_prefetch(bond_state.data() + b * L::kBondState);
    }
  const std::size_t intact =
      intact_bond_forces(params.law, particles, bonds.data(), listed ? 0 : b0, listed ? count : b1, listed, params.dt,
                         params.rotation, speeds, certify, s);
  if (certify) certify_rate_holds<L>(intact, law, totals, s);
  if (listed) return scatter_bonds<L, kSegment, true, false>(b0, b1, intact, law, totals, s, j_end);
  // A block of bond indices with no broken bond and every bond a plain spring (most blocks of an
  // intact specimen): the scatter needs none of its per-bond tests.
  if (intact == b1 - b0 && loop::all_set(s.simple, intact))
    return scatter_bonds<L, kSegment, false, true>(b0, b1, intact, law, totals, s, j_end);
  return scatter_bonds<L, kSegment, false, false>(b0, b1, intact, law, totals, s, j_end);
}

// Whether the contact pass of law L certifies rate holds (certify_rate_holds): the law allows it
// and a rate coefficient is not zero (with both zero the rate strengths are the static ones, and
// no bond past them holds).
template <class L>
bool World::rate_certificate() const {
  if constexpr (!L::kRateFastPath) return false;
  return params.law.beta_n_s_per_m != 0.0 || params.law.beta_s_s_per_m != 0.0;
}

// The intact bonds among scratch entries [0, count) that the kernel left to the full
// law because they are past a static strength, looked at again in SIMD lanes: those whose rate
// strengths surely hold (detail::surely_holds at L::rate_speeds) are marked simple, and the scatter
// applies them as the springs the full law would leave (the same force, shear force and state
// advance; no break, nothing dissipated or released). The exponents the full law would have
// clipped for them are counted here, as it would count them. Results are bit-identical to the full
// law's; only the path changes. Reads the scratch and the bond state, writes `simple`.
template <class L>
void World::certify_rate_holds(std::size_t count, const typename L::Params& law_in, LoopTotals& totals,
                               BondScratch& s) {
  // A local copy: the list's int stores could alias the law's fields as far as the compiler knows,
  // and a reload inside the loop keeps it scalar.
  const typename L::Params law = law_in;
  std::uint8_t* const simple = s.simple;
  std::int32_t* const pending = s.pending;
  std::size_t m = 0;
  for (std::size_t k = 0; k < count; ++k) {  // branch-free: the flags are unpredictable
    pending[m] = static_cast<std::int32_t>(k);
    m += simple[k] == 0;
  }
  if (m == 0) return;
  // A whole number of SIMD lanes: the list is padded with copies of its last entry, whose verdicts
  // are not counted, so that a block with few pending bonds does not run them one by one (the
  // loop's scalar remainder).
  const std::size_t padded = (m + kCertifyLanes - 1) / kCertifyLanes * kCertifyLanes;
  for (std::size_t t = m; t < padded; ++t) pending[t] = pending[m - 1];
  const double *FN = s.normal, *VN = s.speed_n;
  const double *T0 = s.speed_t[0], *T1 = s.speed_t[1], *T2 = s.speed_t[2];
  const double *S0 = s.shear[0], *S1 = s.shear[1], *S2 = s.shear[2];
  // The pending bonds' law state, copied to columns (component c of list entry t at
  // c * padded + t): the vectoriser does not gather from the bonds' interleaved records.
  constexpr std::size_t kState = L::kBondState;
  if (s.pending_state.size() < kState * padded) s.pending_state.resize(kState * padded);
  double* const state = s.pending_state.data();
  if constexpr (kState > 0) copy_state_columns(bond_state.data(), kState, s, pending, padded, state);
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
  totals.held += held;
}

// Applies bonds [begin, end), whose intact members' fast-path results sit at scratch entries 0, 1,
// ..., entries - 1 (with kListed, scratch.bond names each entry's bond): a simple bond's force,
// torques and shear force as computed (and its law state advanced with the speeds the kernel handed
// back); a dormant broken bond (update_neighbours) not at all; any other bond through the full law.
// Returns whether an intact bond had no entry (a stale intact list). A bond's flag changes only
// here, while it is applied, so `bonded` read before applying it is the kernel's.
//
// Particle i's force and torque stay in registers over a run of consecutive simple bonds with the
// same i (bonds are sorted by (i, j), so a particle's bonds as i are one run): the same subtractions
// in the same order as p.f[i] -= force bond by bond, hence bit-identical, without the store and
// reload through memory that chained one bond's update to the next. No bond of the run has i as its
// j (j != i), and the registers go back to memory before any full-law bond and at the end.
template <class L, bool kSegment, bool kListed, bool kAllSimple>
bool World::scatter_bonds(std::size_t begin, std::size_t end, std::size_t entries, const typename L::Params& law,
                          LoopTotals& totals, const BondScratch& s, std::int32_t j_end) {
  // The scratch arrays as s.array[k], all from the one register that holds &s; the particles' and
  // the bonds' data pointers in locals (through the vectors' members the compiler would reload them
  // after each store of a force, since a double store might alias them).
  const bool advance = loop::state_advances<L>(law);  // then the kernel handed back the speeds
  // By rows only where no law state advances: in a breaking beta' > 0 run, where the scatter
  // advances every intact bond's state, the blocks by rows with the states in a pass of their own
  // took the contact pass to 1.019 of its time (docs/performance.md).
  if constexpr (kAllSimple)
    if (!advance && row_scatter()) {
      scatter_simple_block(bonds.data(), begin, end, s, particles.f.data(), particles.torque.data(), params.rotation,
                           kSegment ? j_end : std::numeric_limits<std::int32_t>::max());
      ++totals.row_blocks;
      return false;
    }
  Vec3* const f = particles.f.data();
  Vec3* const torque = particles.torque.data();
  Contact* const bond = bonds.data();
  const std::uint8_t* const dormant = bond_dormant_.size() == bonds.size() ? bond_dormant_.data() : nullptr;
  const bool rotation = params.rotation;
  std::size_t next = 0;
  bool missed = false;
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
    // The bond's scratch entry; kAllSimple: every bond of the range is intact and simple, entry b - begin.
    const std::size_t k = kAllSimple ? b - begin : next;
    if constexpr (!kAllSimple) {
      // Broken bonds have no scratch entry; each intact one the kernel saw takes the next. Without a
      // list the kernel saw every intact bond; an intact bond missing from the intact list
      // (intact_list()) has no entry either, and the full law applies it.
      bool entry = c.h.bonded;
      if constexpr (kListed) {
        entry = entry && next < entries && s.bond[next] == static_cast<std::int32_t>(b);
        missed |= c.h.bonded && !entry;
      }
      next += entry ? 1 : 0;
      if (!c.h.bonded) {
        if (dormant && dormant[b]) continue;  // cannot touch: the law would do nothing
        // Open without shear memory: the law would return at once (contact_evaluate's first test), so
        // neither the call nor the flush of particle i's registers is needed.
        const double dist2 = (particles.x[c.j] - particles.x[c.i]).squaredNorm();
        if (loop::carries_nothing(c.h, dist2, particles.radius[c.i] + particles.radius[c.j] - c.h.delta0)) continue;
      }
      if (!entry || !s.simple[k]) {
        // The kernel left `simple` 0 exactly for the intact bonds at or past a static strength; the
        // certificate set it again for those it held (counted in totals.held).
        totals.past_static += entry ? 1 : 0;
        flush();
        full_law_bond<L>(b, law, totals, !kSegment || c.j < j_end);
        continue;
      }
    }
    if constexpr (L::kBondState > 0)
      if (advance)
        L::advance_bond_state(law, &bond_state[b * L::kBondState], s.speed_n[k],
                              Vec3(s.speed_t[0][k], s.speed_t[1][k], s.speed_t[2][k]));
    c.h.fs = Vec3(s.shear[0][k], s.shear[1][k], s.shear[2][k]);
    if (c.i != run_i) {
      flush();
      run_i = c.i;
      fi = f[run_i];
      if (rotation) ti = torque[run_i];
    }
    const Vec3 force(s.force[0][k], s.force[1][k], s.force[2][k]);
    const bool to_j = !kSegment || c.j < j_end;
    if (to_j) f[c.j] += force;
    fi -= force;
    if (rotation) {
      ti -= Vec3(s.torque_i[0][k], s.torque_i[1][k], s.torque_i[2][k]);
      if (to_j) torque[c.j] -= Vec3(s.torque_j[0][k], s.torque_j[1][k], s.torque_j[2][k]);
    }
  }
  flush();
  return missed;
}

// bonds[b] through the full law, its break (if any) recorded as an event. `law` is the caller's
// local copy (see contact_pass).
template <class L>
void World::full_law_bond(std::size_t b, const typename L::Params& law, LoopTotals& totals, bool to_j) {
  Vec3 point;
  double* state = L::kBondState > 0 ? &bond_state[b * L::kBondState] : nullptr;
  const BreakMode mode =
      loop::contact_force<L>(law, particles, bonds[b], state, params.dt, params.rotation, totals, point, to_j);
  if (mode == BreakMode::none) return;
  totals.events->push_back(BreakEvent{time, point, mode, static_cast<std::int32_t>(b)});
  (mode == BreakMode::tension ? totals.tension : totals.shear) += 1;
}

}  // namespace shpb::solver
