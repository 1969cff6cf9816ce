// The intact-bond fast path of the contact loop. Most of a specimen's contacts, most of
// the time, are intact bonds well below their static strength: for them a law with kFastPath
// (contact_law.hpp; LinearBond and its rate variants) reduces to the spring pair of LinearBond (no
// exponential, no slip, no break, no energy terms). It is a specialisation of the law, not a second
// definition: it calls LinearBond::spring_normal and LinearBond::below_static_strength, and
// tests/test_world.cpp checks it bit for bit against the full law. This kernel evaluates a range of
// bonds that way, one SIMD lane per intact bond, writing each one's force, torques and new shear
// force to a scratch buffer with a flag `simple`; the caller then scatters the simple ones in bond
// order and sends every other bond (broken, or at or past a static strength and not held by the
// contact loop's rate certificate) through the full law. For a law with per-bond state the kernel
// also hands back each bond's normal and tangential relative speeds (`speeds`), with which the
// scatter advances the state. The arithmetic per bond is the full law's, operation for operation,
// so which path a bond takes does not change its numbers; the scatter order is the serial loop's,
// so results do not depend on the block size or on the number of threads (contact_loop.hpp).
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "solver/laws/contact_law.hpp"
#include "solver/dem/particles.hpp"

namespace shpb::solver {

// The contact loop's rate certificate pads its list of bonds to a multiple of this (AVX-512 doubles).
constexpr std::size_t kCertifyLanes = 8;

// Per-bond results of one block of at most kEntries bonds, structure of arrays (component-major),
// in one fixed-size record: each array sits at a constant offset from the record, so the scatter
// reaches all of them from one register (with one vector per array it held two dozen pointers, more
// than the registers, and reloaded them from the stack for every bond), and two threads' records
// share no cache line.
struct alignas(64) BondScratch {
  static constexpr std::size_t kEntries = 128;

  double force[3][kEntries] = {};     // on j (N); on i it is the negative. The kernel puts the unit normal first
  double torque_i[3][kEntries] = {};  // subtracted from particle i's torque (N m)
  double torque_j[3][kEntries] = {};  // subtracted from particle j's torque (N m)
  double shear[3][kEntries] = {};     // the bond's new shear force (N)
  double normal[kEntries] = {};       // the normal spring force fn (N, compression positive); first the overlap
  double delta0[kEntries] = {};       // the kernel's copy of the bonds' field
  // The kernel's copies of particle i's and j's position, velocity and spin (the spin only with
  // rotation) per entry, component major, copied from the particles' rows (with AVX-512 eight
  // entries at a time, by register transposes or, for i, by permutes of its few consecutive rows):
  // the SIMD loop loads them instead of gathering them.
  double x_i[3][kEntries] = {}, x_j[3][kEntries] = {};
  double v_i[3][kEntries] = {}, v_j[3][kEntries] = {};
  double w_i[3][kEntries] = {}, w_j[3][kEntries] = {};
  double r_i[kEntries] = {};          // particle i's radius, copied with its rows
  double speed_n[kEntries] = {};      // relative speeds (m/s), only when asked for
  double speed_t[3][kEntries] = {};
  std::int32_t index_i[kEntries] = {};  // the kernel's copies of the bonds' fields
  std::int32_t index_j[kEntries] = {};
  std::int32_t bond[kEntries] = {};                     // the entry's bond index
  std::int32_t pending[kEntries + kCertifyLanes] = {};  // the contact loop's entries to certify, padded
  std::uint8_t simple[kEntries] = {};                   // 1: a plain spring pair this step (0: the full law decides)
  std::vector<double> pending_state;                    // the pending entries' law state, by component

  std::size_t bytes() const { return sizeof(BondScratch) + pending_state.capacity() * sizeof(double); }
};

// The bonds per fast-path block for a specimen of `bonds` bonds (`asked` > 0: that many, within 8
// and BondScratch::kEntries; WorldParams::bond_block): half the scratch record from
// kHalfBlockMinBonds bonds, the whole record below. A block's scratch (313 B an entry) shares the
// 48 kB L1 with the particles' lines that the scatter adds to and that the particle front and the
// records' hint bring in; at a large specimen's size those come from further away, and half a
// record leaves them room. Measured within one process (the size switched every 32 contact
// passes; docs/performance.md): the contact pass with half a record took 0.94-0.98 of its time
// with the whole one on the paper bench (244,161 bonds), 0.86 at 8x, 0.956 at 183,010 bonds and
// 0.99 at 113,444, but 1.06 at 34,826 and 1.05 at 7,263, where the shorter blocks' per-block
// work costs more than the room gains. Between, the bench's intact specimens gained a little
// (0.92-1.01 from 62,312 to 98,365 bonds) and a breaking SHPB run of 76,020 bonds lost a little
// (0.999-1.016), so the threshold stays above them. Results do not depend on the size.
constexpr std::size_t kHalfBlockMinBonds = 100000;  // 4.8 MB of bond records
inline std::size_t bond_block_size(std::size_t bonds, int asked) {
  if (asked > 0) return std::clamp<std::size_t>(static_cast<std::size_t>(asked), 8, BondScratch::kEntries);
  return bonds >= kHalfBlockMinBonds ? BondScratch::kEntries / 2 : BondScratch::kEntries;
}

// Evaluates the intact bonds among [begin, end) (with `list`: among bonds list[begin], ...,
// list[end - 1], in that order), at most BondScratch::kEntries of them, as springs into scratch
// entries 0, 1, ... in that order (broken bonds take no entry); with `speeds` also their v_n and
// v_t; with `certify` also their normal force, for the contact loop's rate certificate; with
// `certify` or `list` each entry's bond index (scratch.bond). `simple` says whether the bond is
// below both static strengths. Pure: reads the particles and the bonds, writes only the scratch.
// Returns the number of entries.
std::size_t intact_bond_forces(const ContactLaw& law, const Particles& p, const Contact* bonds, std::size_t begin,
                               std::size_t end, const std::int32_t* list, double dt, bool rotation, bool speeds,
                               bool certify, BondScratch& scratch);

// The same for bonds list[0], ..., list[count - 1] (no speeds, no certificate).
std::size_t intact_bond_forces_listed(const ContactLaw& law, const Particles& p, const Contact* bonds,
                                      const std::int32_t* list, std::size_t count, double dt, bool rotation,
                                      BondScratch& scratch);

// Copies the law state of scratch entries pending[0], ..., pending[count - 1] (each entry's bond
// scratch.bond[entry], its `width` doubles at state[bond * width]) to columns: component c of
// entry t at out[c * count + t]. With AVX-512 and a width that is a multiple of 4, eight bonds'
// state at a time is loaded in rows of four doubles and transposed in registers (the certificate's
// list is padded to a multiple of 8); any other bond and width one value at a time. Copies only:
// the same values either way.
void copy_state_columns(const double* state, std::size_t width, const BondScratch& scratch,
                        const std::int32_t* pending, std::size_t count, double* out);

// Applies the fast-path results of bonds [begin, end) of `bonds`, every one intact and simple, bond b
// at scratch entry b - begin: its new shear force, its force added to particle j's and subtracted
// from particle i's, and with rotation its torques, bond after bond, the same operations in the same
// order as the scatter's loop (contact_loop.hpp), so the same bits; j's force and torque only for j
// < j_end. With AVX-512 the scratch's columns of eight entries are transposed to rows of three in
// registers and each bond's three components are read, added and written by one masked load, add and
// store, where the loop takes one component at a time (about 30 loads and stores a bond against
// 9). Only in a build with AVX-512 (row_scatter_built()). From kRowScatterMinBonds bonds
// (WorldParams::row_scatter) and where no law state advances (the scatter's loop advances it bond
// by bond; contact_loop.hpp): measured within one process (docs/performance.md), the contact pass
// took 0.94-0.97 of its time on the paper bench, 0.94 on the 8x tile, 0.97-0.99 at 62,312 and
// 98,365 bonds and 0.979 in the paper's static reference, but 1.003-1.075 at 34,826 bonds and
// 1.09-1.10 at 7,263, where the loop's loads and stores cost less than the transposes.
constexpr std::size_t kRowScatterMinBonds = 50000;
void scatter_simple_block(Contact* bonds, std::size_t begin, std::size_t end, const BondScratch& s, Vec3* f,
                          Vec3* torque, bool rotation, std::int32_t j_end);
bool row_scatter_built();

// The bond records [from, to) asked for ahead of time, with write intent (the scatter writes their
// shear force). The contact pass asks for the records of the block kRecordsAhead blocks ahead of
// the one it evaluates: the stream of records is regular, but the hardware prefetcher does not
// bring it in early enough. A hint: no value depends on it. Measured within one process, the hint
// on and off every 8 contact passes (docs/performance.md): 5 % less contact-pass time on the paper
// specimen (244,161 bonds) and 4-5 % in breaking Brazilian runs at resolution scale 1.6, but 1-3 %
// more from 35,000 bonds down, where the records stay in the caches; hence from kRecordsAheadMinBonds.
constexpr std::size_t kRecordsAhead = 2;
constexpr std::size_t kRecordsAheadMinBonds = 50000;  // 2.4 MB of records, over twice the 1 MB L2
void prefetch_bond_records(const Contact* bonds, std::size_t from, std::size_t to);
// The same for the records of bonds list[from], ..., list[to - 1] (the blocks of the intact list).
void prefetch_listed_records(const Contact* bonds, const std::int32_t* list, std::size_t from, std::size_t to);

// Asks the memory system ahead of time for the particles that the next blocks of bonds will touch.
// Bonds are sorted by (i, j) and never reordered, so the i's advance through the particle arrays
// and each block's j's reach a little further into particles that no block before has touched: a
// front, which is fixed for each block and computed once. Once the state is larger than the
// L2 those particles come from the last-level cache or from memory, and the hardware prefetcher,
// which follows sequential streams, does not fetch this irregular front ahead (docs/performance.md).
// Hints only: no value that the contact loop computes depends on them. Measured within one process
// (the hints on and off every 8 contact passes), the contact pass with them took 0.85-0.94 of its
// time without on the paper specimen's bench (49,012 particles), 0.85 in the elastic stretch of the
// paper's static Brazilian reference and 0.905-0.907 over whole breaking SHPB Brazilian runs at the
// paper's resolution (57,653 particles), where they pay in the intact list's blocks too; 0.87-0.99
// at 36,110 particles and 0.94-0.99 at 21,866, but 1.01 at 13,832 and 1.006-1.02 from 6,358 down,
// where the state stays in the caches and the hints cost instructions: hence kMinParticles. The
// two-thread pass on the paper bench, each segment with its own cursor: 0.87-0.96.
class BondFrontPrefetch {
 public:
  static constexpr std::size_t kParticlesAhead = 32;  // past the largest j so far
  // Smaller specimens get no hints.
  static constexpr std::size_t kMinParticles = 20000;

  // Where one pass, or one thread's segment of it, has got to; each pass begins with a new one. A
  // segment writes the forces and torques of its own particles only (the threaded pass,
  // contact_loop.hpp), so it asks for those lines with write intent only below `end`: lines that
  // another thread writes would go back and forth between the cores.
  struct Cursor {
    std::size_t fetched = 0;     // particles below it asked for, or not to be (at first: 0, or a segment's first)
    std::size_t end = SIZE_MAX;  // forces and torques asked for below this particle only
  };

  // Plans the fronts of the n `bonds` in blocks of `block` unless already planned for them. False:
  // the specimen gets no hints (fewer than kMinParticles particles).
  bool plan(const Particles& p, const Contact* bonds, std::size_t n, std::size_t block);
  // Before a block of bonds is evaluated and scattered whose bonds lie in [0, (blk + 1) * block) of
  // the planned bonds (a block of `block` bond indices is its blk; a block of the intact list is
  // the blk of its last bond): asks for the particles from the cursor up to front(blk). Reads the
  // plan only, so threads may share it, each with its own cursor.
  void ask(const Particles& p, std::size_t blk, Cursor& c) const;
  std::size_t bytes() const { return front_.capacity() * sizeof(front_[0]); }
  // A pass's cursor has asked for the particles from its start up to front(blk) (forces and torques
  // below its end only) by the end of block blk; 0 past the last block.
  std::size_t front(std::size_t blk) const { return blk < front_.size() ? front_[blk] : 0; }

 private:
  std::vector<std::size_t> front_;  // per block: particles [0, front_) asked for by its end
  const Contact* planned_for_ = nullptr;
  std::size_t planned_n_ = 0, planned_block_ = 0;
};

}  // namespace shpb::solver
