// The bonded-particle world: particles, the contact arrays, walls, the energy ledger and the break
// events, advanced by one explicit velocity-Verlet step (central difference with half-step
// velocities). `step()` reads top to bottom as a pipeline (docs/design.md, section 4).
//
// Integrator contract: before step(), x and v are at time t and f, torque hold the forces at t.
// step() does v += dt/2 f/m, x += dt v (one pass, which also clears f and torque), rebuilds the neighbour list if the skin is exceeded,
// evaluates contact, bond and wall forces at t + dt (breaking bonds), applies local damping, then
// v += dt/2 f/m (fused with the finite check), freezes particles that left the domain: after it
// x, v, f are at t + dt.
//
// Forces come from the contact law the params name (law_table.hpp): compute_contact_forces() runs
// that law's contact pass (contact_loop.hpp), one indirect call per step.
//
// Contacts: `bonds` is the fixed list of pairs bonded at genesis (kept after breakage, because their
// reference overlap delta0 stays, docs/model.md); `contacts` holds every other pair within reach,
// rebuilt from the cell grid with its shear history carried over.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "solver/dem/bond_kernel.hpp"
#include "solver/laws/contact_law.hpp"
#include "solver/laws/law_table.hpp"
#include "solver/dem/neighbor.hpp"
#include "solver/dem/particles.hpp"
#include "solver/dem/walls.hpp"

namespace shpb::solver {

struct BreakEvent;
class TaskPool;
class StateWriter;
class StateReader;

// Sums of one contact-loop pass, booked into the ledger at its end. A segment of the threaded pass
// (World::segmented_pass) keeps each nonzero friction and release term in `terms` instead, in the
// loop's order, and the pass adds them up afterwards in the serial loop's order: the same sums, bit
// for bit, whatever the threads.
struct LoopTotals {
  double friction = 0.0;
  double released = 0.0;
  std::int64_t bounded = 0;
  std::int64_t held = 0;                                    // rate-certified bond-steps (World::rate_held)
  std::int64_t row_blocks = 0;                              // blocks scattered by rows (World::row_blocks)
  std::int64_t past_static = 0;  // intact bond-steps at or past a static strength that the full law took (not held)
  std::int64_t tension = 0, shear = 0;                      // bonds broken in this pass
  std::vector<BreakEvent>* events = nullptr;                // where breaks are recorded (never null in a pass)
  std::vector<std::pair<double, double>>* terms = nullptr;  // (friction, released); null: summed here

  void add(const ContactResult& r) {
    bounded += r.exponent_bounded ? 1 : 0;
    if (terms) {
      if (r.dissipated != 0.0 || r.released != 0.0) terms->emplace_back(r.dissipated, r.released);
    } else {
      friction += r.dissipated;
      released += r.released;
    }
  }
};

// A contact's force on j and the torque subtracted from j, for the particle's own segment.
struct JSideForce {
  std::int32_t j = 0;
  Vec3 force, torque;
};

struct BreakEvent {
  double time = 0.0;  // (s)
  Vec3 position;      // contact point (m)
  BreakMode mode = BreakMode::none;
  std::int32_t bond = 0;  // index into World::bonds
};

// The threaded contact pass's plan (World::plan_segments): the particles cut into contiguous
// segments, each one task. Bonds and contacts are sorted by (i, j) with i < j, so segment s owns
// bonds [bond_begin[s], bond_begin[s + 1]) (those whose i is in it), and the earlier segments'
// bonds that reach one of its particles as j, its border, are listed in bond_border[s] in bond
// order; contacts likewise. A segment's own bonds before bond_split[s] are in no later segment's
// border, so they run in the same task as its border (the border phase), the rest after every
// border is read. The cut gives each segment about equal work, a border bond counted as
// kBorderCost own bonds (from the last plan's borders; made twice the first time).
struct PassSegments {
  // A border bond's cost in own bonds. Through the listed kernel, each force stored for its
  // particle j, a border bond took 38 ns against an own bond's 24 ns (the paper bench at 2
  // segments), but the two tasks' times in one pass differ by more than that from pass to pass on
  // this VM, and 0.5, 0.75, 1 and 1.5 left the same idle time within its spread
  // (docs/performance.md, Threads).
  static constexpr double kBorderCost = 1.0;
  struct Work {                                 // one segment's outputs of one pass
    std::vector<JSideForce> bond_j, contact_j;  // earlier segments' bonds and contacts on its particles, in order
    std::vector<BreakEvent> events;
    std::vector<std::pair<double, double>> bond_terms, contact_terms;  // LoopTotals::terms
    LoopTotals totals;
    bool missed = false;  // an intact bond missing from the intact list (World::intact_list)
    BondFrontPrefetch::Cursor front;  // its particle front's cursor, from the border phase to the rest
  };
  std::vector<std::int32_t> particle_begin;                            // segments + 1
  std::vector<std::size_t> bond_begin, contact_begin;                  // segments + 1
  std::vector<std::size_t> bond_split;                                 // segments
  std::vector<std::vector<std::int32_t>> bond_border, contact_border;  // segments
  std::vector<Work> work;                                              // segments
  bool usable = false;  // false: the bonds or contacts are not sorted so, and the serial pass runs
  // What the plan was made for.
  std::int64_t builds = -1;
  const Contact *bonds = nullptr, *contacts = nullptr;
  std::size_t n_bonds = 0, n_contacts = 0, particles = 0, count = 0;
  std::size_t bytes() const;
};

// Energies (J). Closed when initial + wall_work + coupled_input = kinetic + elastic + dissipated +
// released + lost. A body coupled to the particles above dem/ (the SHPB bars) books its own energies
// into kinetic and elastic, and the work of its load into coupled_input.
struct EnergyLedger {
  double initial = 0.0;        // kinetic + elastic when the ledger was started
  double kinetic = 0.0;        // translational + rotational, of the particles (and coupled bodies)
  double elastic = 0.0;        // spring energy of contacts, bonds, walls (and coupled bodies)
  double damping = 0.0;        // dissipated by local damping
  double friction = 0.0;       // dissipated by Coulomb slip
  double released = 0.0;       // spring energy lost when bonds broke
  double wall_work = 0.0;      // work of the walls on the particles
  double coupled_input = 0.0;  // work of the load applied to a coupled body (the SHPB's incident stress)
  double lost = 0.0;           // kinetic energy of particles frozen on leaving the domain
  double relative_error() const;
};

struct StepProfile {  // wall-clock seconds spent in each stage since the world was made
  double integrate = 0.0, neighbours = 0.0, contacts = 0.0, walls = 0.0;
  double coupled = 0.0;  // the stage of a coupled body (the SHPB bars), booked by its stepper
  // With WorldParams::alternate: the timed contact passes at each of its two values and their
  // seconds (also in `contacts`, with the passes left out).
  std::int64_t alternate_passes[2] = {0, 0};
  double alternate_s[2] = {0.0, 0.0};
};

// A measurement within one process: the contact pass switches one of WorldParams' knobs that change
// no bit (threads, bond_block, row_scatter, prefetch) between two values every `every` passes, and
// StepProfile times the passes at each value apart, leaving out the first pass after each switch
// (it makes the plans the new value needs: the segments, the particle front). Each run is then its
// own pair: the VM's drifts, which move the same binary by 10-60 % between minutes, fall out of the
// ratio of the two sides' mean pass times (docs/performance.md). Results do not depend on it.
struct PassAlternation {
  enum class Knob { none, threads, bond_block, row_scatter, prefetch };
  Knob knob = Knob::none;
  int values[2] = {0, 0};
  int every = 8;  // at least 2: the first pass after each switch is not timed
  // The side (0 or 1) of the contact pass numbered `call` (from 0), and whether that pass is timed
  // (not the first after a switch, which makes the new value's plans).
  int side(std::int64_t call) const { return static_cast<int>((call / period()) % 2); }
  bool timed(std::int64_t call) const { return call % period() != 0; }
  std::int64_t period() const { return every < 2 ? 2 : every; }
};
const char* knob_name(PassAlternation::Knob knob);
// "KNOB=A,B" (`shpb bench` and `shpb run --alternate`): the knob and two different values in its
// range (threads: 1 or max_threads, the run's own, so that no pass makes a new pool; bond_block: 0
// or 8 to BondScratch::kEntries; row_scatter: -1, 0 or 1; prefetch: -1 or 0). Otherwise
// std::invalid_argument, whose text names the text and what was expected.
PassAlternation parse_alternation(const std::string& text, int max_threads);

struct WorldParams {
  ContactLaw law;                              // the parameters every law reads
  const LawStyle* law_style = &default_law();  // which law (never null): the scenes' default unless set
  std::vector<double> law_options;             // values of law_style->keys, SI
  double density = 2700.0;                     // particle density (kg/m^3)
  double damping = 0.0;                        // local non-viscous damping coefficient alpha, 0..1
  double skin = 0.0;                           // Verlet skin (m); 0 picks 0.2 r_max
  double dt = 0.0;                             // time step (s)
  bool rotation = true;                        // integrate spins (off only for frictionless genesis)
  // Particles leaving the domain: one farther than domain_radius (m) from domain_center is frozen
  // (v, omega := 0, inv_mass, inv_inertia := 0; its kinetic energy goes to EnergyLedger::lost and
  // World::particles_lost counts it). 0: no limit.
  double domain_radius = 0.0;
  Vec3 domain_center = Vec3::Zero();
  // Intact bonds below their static strengths go through the SIMD fast path (bond_kernel.hpp);
  // false sends every bond through the full law (the reference the fast path is tested against).
  bool fast_bonds = true;
  // Threads for the contact pass and the particle drift (builds with SHPB_THREADS only; else 1).
  // Results do not depend on it: each particle's forces are summed in the serial loop's order.
  int threads = 1;
  // Segments of the threaded contact pass (contiguous particle ranges, each one task); 0: one per
  // thread (each border costs about 1.5 % of the bonds again at the paper's size; docs/performance.md).
  // Results do not depend on it either.
  int segments = 0;
  // Bonds per block of the fast path, 8 to BondScratch::kEntries; 0: by the bond count
  // (bond_block_size, bond_kernel.hpp). Results do not depend on it either (the tests set it).
  int bond_block = 0;
  // The scatter of blocks whose bonds are all intact and simple by rows in registers
  // (scatter_simple_block, bond_kernel.hpp): 0 from kRowScatterMinBonds bonds, 1 always, -1 never.
  // Results do not depend on it (the tests set it).
  int row_scatter = 0;
  // The contact pass's hints to the memory system (the bond records ahead, the particle front, the
  // j's of the contacts that are not bonds, the law state of a block): 0 each from its own size
  // (docs/performance.md), -1 none. Hints only: results do not depend on it.
  int prefetch = 0;
  // See PassAlternation: none unless a measurement asks for it (`shpb bench` and `shpb run
  // --alternate`).
  PassAlternation alternate;
};

// True in builds with threads (SHPB_THREADS): WorldParams::threads > 1 takes effect.
bool threads_available();

class World {
 public:
  World();
  ~World();
  World(World&&) noexcept;
  World& operator=(World&&) noexcept;

  Particles particles;
  std::vector<Contact> bonds;
  std::vector<Contact> contacts;
  // The law's per-bond state (LawStyle::bond_state doubles per bond, bond b's at b * that); set
  // when bonds are made, and by start() when it does not match the bonds.
  std::vector<double> bond_state;
  std::vector<PlaneWall> walls;
  std::vector<CylinderWall> cylinders;

  WorldParams params;
  EnergyLedger energy;
  std::vector<BreakEvent> events;  // appended by breaks; drained by the caller
  StepProfile profile;
  double time = 0.0;
  std::int64_t steps = 0;
  std::int64_t exponent_bounded = 0;  // rate exponents clipped at ContactLaw::kMaxExponent
  std::int64_t rate_held = 0;         // bond-steps past a static strength that the rate certificate applied as springs
  // Intact bond-steps the fast path found at or past a static strength (held or not): until the
  // first, no bond's rate term has been asked, so the run is the same for every beta'
  // (scenes/bar_rig.cpp, the shared start). Counted by the fast path's passes only
  // (counts_past_static()).
  std::int64_t past_static = 0;
  std::int64_t broken_tension = 0;
  std::int64_t broken_shear = 0;
  std::int64_t neighbour_builds = 0;
  std::int64_t listed_passes = 0;       // contact passes whose kernel read the intact list (intact_list())
  std::int64_t intact_list_builds = 0;  // times that list was made from the bonds
  std::int64_t row_blocks = 0;          // blocks of all-simple bonds scattered by rows (row_scatter()); not state
  std::int64_t particles_lost = 0;  // frozen on leaving the domain (WorldParams::domain_radius)
  bool particles_awake = true;      // false: skip all particle work (set by a coupled body's stepper)

  // Forces a neighbour rebuild at the next step (radii changed, particles were moved by hand).
  void invalidate_neighbours() {
    verlet_ = VerletTracker(params.skin);
    for (auto& w : walls) w.near_builds = -1;  // the radii may have changed (WallReach)
  }

  // Makes the current state the start of the run: forces at t, ledger initial energy.
  void start();
  // One step: begin_step(), particle_forces(), end_step(). A body coupled to the particles (the SHPB
  // bars, stepped above dem/ by scenes/bar_rig.cpp) steps around these stages: its drift before
  // begin_step, its forces on the particles after particle_forces, its last kick after end_step.
  void step();
  void begin_step();       // v(t + dt/2), x(t + dt) (f, torque cleared), time += dt
  void particle_forces();  // neighbours, contact, bond and wall forces at t + dt
  void end_step();         // damping, v(t + dt), the finite check, escaped particles frozen; ++steps

  // Bond every pair whose gap is below `gap_tolerance` (m), storing delta0 = current overlap.
  void bond_touching_pairs(double gap_tolerance);
  std::size_t active_contacts() const;  // bonded bonds + touching contacts
  std::size_t intact_bonds() const;
  std::size_t dormant_bonds() const;   // broken bonds the contact loop skips until the next neighbour build
  double coordination_number() const;  // 2 * intact bonds / particles
  std::uint64_t state_hash() const;    // FNV-1a over x, v, omega, bond flags, law bond state
  // Bytes the world holds on the heap (vector capacities: particles, bonds, contacts, law state,
  // scratch, neighbour bookkeeping); the state a step streams through, without the allocator's slack.
  std::size_t state_bytes() const;
  const PassSegments& pass_segments() const { return segments_; }  // the threaded pass's plan
  // The threads of this step's particle passes, before or after its contact pass: params.threads,
  // or with params.alternate switching the threads, the side of the step's contact pass.
  int particle_threads(bool contact_pass_done) const;
  // Whether the contact pass counts `past_static` (the fast path: params.fast_bonds and a law with
  // one); without it the count stays 0 whatever the bonds carry.
  bool counts_past_static() const;

  // The dynamic state (particles, bonds and contacts with their histories, the law state, walls,
  // ledger, clock and counters, the neighbour list's reference positions) to `out`, and back from
  // `in` into a world made from the same scene and packing (load_state checks the particle and bond
  // counts; StateStreamError otherwise). After load_state the world steps on as the one saved would
  // have, to the bit: what is not stored (scratch, segment plans, the intact list, the prefetch
  // plan, the timings in `profile`) is a cache or a measurement.
  void save_state(StateWriter& out) const;
  void load_state(StateReader& in);
  // The fields both of them stream, in one list (Stream: StateWriter with a const Self, or StateReader).
  template <class Stream, class Self>
  static void state_fields(Stream& s, Self& world);

  // Brings the ledger's state terms (kinetic, elastic, wall work) up to the current state.
  void refresh_energy();

  // Energies of the current state (J).
  double kinetic_energy() const;
  double elastic_energy() const;

  // Every bond and contact through law L (contact_loop.hpp); called through the law's table entry.
  template <class L>
  void contact_pass();

 private:
  void kick_drift(double dt);
  void update_neighbours();
  void compute_contact_forces();
  void compute_wall_forces();
  void damp_kick_and_check(double half_dt);
  void report_non_finite() const;  // throws NumericalError naming the first non-finite particle
  void freeze_escaped();

  // The contact pass of law L and its parts (contact_loop.hpp).
  template <class L>
  void segmented_pass(const typename L::Params& law, LoopTotals& totals);  // threads > 1 (the task pool)
  // Bonds [lo, hi) in blocks: of the intact list where `intact` is not null, otherwise of
  // bond_block() bond indices (the particle front's hints with `front`'s cursor where not null, and the records'
  // hint from kRecordsAheadMinBonds bonds, in either kind of block). True: an intact bond was not listed.
  template <class L, bool kSegment>
  bool bond_blocks(std::size_t lo, std::size_t hi, const std::vector<std::int32_t>* intact,
                   const typename L::Params& law, LoopTotals& totals, BondScratch& s, bool certify, bool speeds,
                   std::int32_t j_end, BondFrontPrefetch::Cursor* front);
  // Bonds [b0, b1): the state prefetch, the SIMD kernel (over the intact bonds among them, or over
  // the `count` bonds `listed` when not null), the rate certificate and the scatter. True: an intact
  // bond of [b0, b1) was not listed (the full law applied it; the list is stale).
  template <class L, bool kSegment>
  bool bond_block(std::size_t b0, std::size_t b1, const std::int32_t* listed, std::size_t count,
                  const typename L::Params& law, LoopTotals& totals, BondScratch& s, bool certify, bool speeds,
                  std::int32_t j_end);
  // kSegment: particle j only below j_end (segmented_pass); kListed: the kernel read an intact list;
  // kAllSimple: bonds [begin, end) are entries 0, 1, ... and each is intact and simple.
  template <class L, bool kSegment, bool kListed, bool kAllSimple>
  bool scatter_bonds(std::size_t begin, std::size_t end, std::size_t entries, const typename L::Params& law,
                     LoopTotals& totals, const BondScratch& s, std::int32_t j_end);
  // The intact bonds' indices in bond order, brought up to date, once at least 1 / kListedBroken of
  // the bonds (and at least one) are broken; null before (blocks of bond indices are then the cheaper
  // walk).
  const std::vector<std::int32_t>* intact_list();
  // After a contact pass: the bonds that broke in it (events from `events_from` on) leave the
  // intact list, if the pass used it; otherwise it is made anew at its next use.
  void keep_intact_list(std::size_t events_from);
  template <class L>
  void full_law_bond(std::size_t b, const typename L::Params& law, LoopTotals& totals, bool to_j = true);
  template <class L>
  bool rate_certificate() const;
  template <class L>
  void certify_rate_holds(std::size_t count, const typename L::Params& law, LoopTotals& totals, BondScratch& s);
  void plan_segments(std::size_t count);  // segments_ for the current bonds and contacts
  struct ParticleRanges {                 // the tasks of a threaded particle pass
    static constexpr std::size_t kChunk = 1024;
    bool threaded = false;
    std::size_t count = 1;
    const std::vector<std::int32_t>* begin = nullptr;  // segment bounds; null: chunks of kChunk
    std::pair<std::size_t, std::size_t> range(std::size_t c, std::size_t n) const {
      if (begin) return {static_cast<std::size_t>((*begin)[c]), static_cast<std::size_t>((*begin)[c + 1])};
      if (!threaded) return {0, n};
      return {c * kChunk, std::min(n, (c + 1) * kChunk)};
    }
  };
  ParticleRanges particle_ranges(int threads) const;
  TaskPool& task_pool();  // params.threads workers, made on first use

  VerletTracker verlet_;
  BondScratch bond_scratch_;
  std::vector<BondScratch> thread_scratch_;  // the threaded pass's, one block per thread
  PassSegments segments_;                    // the threaded pass's plan and per-segment buffers
  std::unique_ptr<TaskPool> pool_;           // the threaded pass's helpers (null: none yet)
  std::vector<double> kick_checks_;          // the threaded end-of-step pass's per-chunk checks
  std::vector<std::uint8_t> drift_moved_;    // per drift task: a particle moved past skin/2 (VerletTracker::moved)
  std::int64_t drift_checked_step_ = -1;     // the step whose drift filled drift_moved_ (-1: none)
  std::int64_t alternate_calls_ = 0;         // contact passes under WorldParams::alternate so far
  // The bonds per fast-path block of this world (bond_block_size: by the bond count unless asked).
  std::size_t bond_block() const { return bond_block_size(bonds.size(), params.bond_block); }
  // Whether the loop over the contacts that are not bonds asks for their j's ahead (loop::prefetch_pair):
  // from the particle front's size, where the particles are beyond the caches.
  bool pairs_ahead() const { return prefetching() && particles.size() >= BondFrontPrefetch::kMinParticles; }
  // Whether the contact pass gives the memory system any hint (WorldParams::prefetch): the particle
  // front, a block's law state (World::bond_block) and those below.
  bool prefetching() const { return params.prefetch >= 0; }
  // Whether it asks for the bond records ahead (from kRecordsAheadMinBonds bonds).
  bool records_ahead() const { return prefetching() && bonds.size() >= kRecordsAheadMinBonds; }
  // Whether blocks of all-simple bonds are scattered by rows (WorldParams::row_scatter).
  bool row_scatter() const {
    return row_scatter_built() &&
           (params.row_scatter > 0 || (params.row_scatter == 0 && bonds.size() >= kRowScatterMinBonds));
  }
  BondFrontPrefetch bond_front_;             // the particle front's plan (bond_kernel.hpp)
  std::vector<std::uint64_t> bond_keys_;     // sorted (i << 32 | j) of bonds, to exclude from contacts
  // 1: a broken bond that cannot touch before the next neighbour build (update_neighbours); the
  // contact loop skips it. Empty or stale (another size than `bonds`): none is skipped.
  std::vector<std::uint8_t> bond_dormant_;
  // intact_list(): the kernel of a breaking specimen reads only the intact bonds' records, in blocks
  // of bond_block() intact bonds, instead of passing over every broken one (the scatter still walks
  // every bond, in order). A hint: the scatter applies an intact bond missing from it through the full
  // law, and a listed bond that has broken is skipped by the kernel, so no number depends on it.
  static constexpr std::size_t kListedBroken = 32;
  std::vector<std::int32_t> intact_;
  std::size_t intact_for_ = 0;  // bonds.size() when intact_ was made
  bool intact_used_ = false;    // by this contact pass
  bool intact_stale_ = true;    // made anew at the next use (new bonds; an intact bond found missing)
};

}  // namespace shpb::solver
