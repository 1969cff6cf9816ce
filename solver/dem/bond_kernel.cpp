// The intact-bond fast path: branch-free per bond, so that the compiler runs one bond per SIMD lane
// (`#pragma omp simd`, enabled by -fopenmp-simd, which needs no OpenMP runtime). The formulas and
// their order are those of loop::contact_force() and spring_bond_step() for a bonded contact; Eigen's fixed-size
// reductions are written out in its order ((x x + y y) + z z).
// GCC 12's AVX-512 intrinsics hand an undefined register (_mm512_undefined_pd) to their builtins and
// warn about it wherever they are inlined. The warnings point at the intrinsics header's lines, which
// the pragma covers when it precedes that header's first inclusion (Eigen's, through
// bond_kernel.hpp); it covers every header included here, so an uninitialised read in their inline
// code is not reported from this file (the other files that include them still report it).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include "solver/dem/bond_kernel.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <type_traits>
#include <stdexcept>
#include <string>

#include "solver/laws/linear_bond.hpp"
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

// The copies by register transposes need AVX-512 F, VL (the 256-bit masked loads and compress) and
// DQ (the 128-bit inserts); without them the kernel copies one entry at a time.
#if defined(__AVX512F__) && defined(__AVX512VL__) && defined(__AVX512DQ__)
#define SHPB_KERNEL_AVX512 1
#include <immintrin.h>
#endif

namespace shpb::solver {

namespace {

#if defined(SHPB_KERNEL_AVX512)
// Eight rows of four doubles (r[m] = (a_m, b_m, c_m, d_m)) as four registers of eight: column q holds
// lane q of rows 0, ..., 7, in order.
struct Columns {
  __m512d q[4];
};
inline Columns transpose_rows(const __m256d (&r)[8]) {
  const __m512i lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
  const __m512i hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
  // Rows m and m + 4 in one register: (a_m, b_m, c_m, d_m, a_m+4, ...).
  const __m512d a = _mm512_insertf64x4(_mm512_castpd256_pd512(r[0]), r[4], 1);
  const __m512d b = _mm512_insertf64x4(_mm512_castpd256_pd512(r[1]), r[5], 1);
  const __m512d c = _mm512_insertf64x4(_mm512_castpd256_pd512(r[2]), r[6], 1);
  const __m512d d = _mm512_insertf64x4(_mm512_castpd256_pd512(r[3]), r[7], 1);
  const __m512d ab_even = _mm512_unpacklo_pd(a, b);  // a0 a1 c0 c1 a4 a5 c4 c5
  const __m512d ab_odd = _mm512_unpackhi_pd(a, b);   // b0 b1 d0 d1 b4 b5 d4 d5
  const __m512d cd_even = _mm512_unpacklo_pd(c, d);
  const __m512d cd_odd = _mm512_unpackhi_pd(c, d);
  return {{_mm512_permutex2var_pd(ab_even, lo, cd_even), _mm512_permutex2var_pd(ab_odd, lo, cd_odd),
           _mm512_permutex2var_pd(ab_even, hi, cd_even), _mm512_permutex2var_pd(ab_odd, hi, cd_odd)}};
}
#endif

// Copies component c of rows idx[k0], ..., idx[k0 + 7] of `rows` (3 doubles a row) to out[c][k0 + m]
// for c = 0, 1, 2: with AVX-512 the eight rows are loaded whole (a masked load of 3 doubles each) and
// transposed in registers, in place of the three gathers that the SIMD loop would otherwise issue
// per eight entries.
inline void copy_eight_rows(const double* rows, const std::int32_t* idx, std::ptrdiff_t k0,
                            double (*out)[BondScratch::kEntries]) {
#if defined(SHPB_KERNEL_AVX512)
  __m256d r[8];  // (x, y, z, 0) of each row
  for (int m = 0; m < 8; ++m) r[m] = _mm256_maskz_loadu_pd(0x7, rows + 3 * static_cast<std::ptrdiff_t>(idx[k0 + m]));
  const Columns xyz = transpose_rows(r);
  for (int c = 0; c < 3; ++c) _mm512_storeu_pd(out[c] + k0, xyz.q[c]);
#else
  for (std::ptrdiff_t k = k0; k < k0 + 8; ++k) {
    const std::ptrdiff_t i = 3 * static_cast<std::ptrdiff_t>(idx[k]);
    out[0][k] = rows[i];
    out[1][k] = rows[i + 1];
    out[2][k] = rows[i + 2];
  }
#endif
}

// Copies component c of rows idx[0], ..., idx[count - 1] of `rows` to out[c][k], k < count, for c =
// 0, 1, 2; count a multiple of 8. With the records' copy below, the copies by transposes make the
// loop a fifth cheaper per contact-step than the gathers (docs/performance.md). The values are
// copied, not computed, so the results do not depend on which path ran.
void copy_rows(const double* rows, const std::int32_t* idx, std::ptrdiff_t count,
               double (*out)[BondScratch::kEntries]) {
  for (std::ptrdiff_t k = 0; k < count; k += 8) copy_eight_rows(rows, idx, k, out);
}

// Particle i's rows of positions, velocities and (with W) spins, and its radius, for entries [0,
// count), count a multiple of 8. The bonds are sorted by (i, j), so the i's of a block never
// decrease and eight entries name few particles, most often consecutive ones (a particle has about
// five bonds as i). With AVX-512, a group of eight entries whose i's lie in [lo, lo + kSpan) takes
// rows lo, ..., lo + 5 of each array as two registers of eight doubles and picks each component's
// eight values from them by one two-register permute (three permutes an array, against eight
// masked loads and a transpose), and the radii by one permute of R[lo], ..., R[lo + 7]; any other
// group (wider, or within 8 particles of the arrays' end, whose loads would read past it) takes the
// transposes and a gather of the radii. Copies only: the same values either way.
void copy_rows_i(const double* X, const double* V, const double* W, const double* R, std::size_t particles,
                 const std::int32_t* idx, std::ptrdiff_t count, BondScratch& s) {
  for (std::ptrdiff_t k = 0; k < count; k += 8) {
#if defined(SHPB_KERNEL_AVX512)
    constexpr int kSpan = 5;  // the rows lo, ..., lo + 4 in 16 doubles: components up to 3 * 4 + 2 = 14
    const std::int32_t lo = idx[k];
    const __m256i d =
        _mm256_sub_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(idx + k)), _mm256_set1_epi32(lo));
    // Unsigned: an i below lo (the block's padding) is far out of the span.
    const bool near = static_cast<std::size_t>(lo) + 8 <= particles &&
                      _mm256_cmp_epu32_mask(d, _mm256_set1_epi32(kSpan), _MM_CMPINT_LT) == 0xFF;
    if (near) {
      const __m512i d64 = _mm512_cvtepu32_epi64(d);
      const __m512i q0 = _mm512_add_epi64(d64, _mm512_add_epi64(d64, d64));  // 3 d: component 0 of each row
      const __m512i q1 = _mm512_add_epi64(q0, _mm512_set1_epi64(1)), q2 = _mm512_add_epi64(q0, _mm512_set1_epi64(2));
      const auto pick = [&](const double* rows, double (*out)[BondScratch::kEntries]) {
        const double* first = rows + 3 * static_cast<std::ptrdiff_t>(lo);
        const __m512d a = _mm512_loadu_pd(first), b = _mm512_loadu_pd(first + 8);
        _mm512_storeu_pd(out[0] + k, _mm512_permutex2var_pd(a, q0, b));
        _mm512_storeu_pd(out[1] + k, _mm512_permutex2var_pd(a, q1, b));
        _mm512_storeu_pd(out[2] + k, _mm512_permutex2var_pd(a, q2, b));
      };
      pick(X, s.x_i);
      pick(V, s.v_i);
      if (W) pick(W, s.w_i);
      _mm512_storeu_pd(s.r_i + k, _mm512_permutexvar_pd(d64, _mm512_loadu_pd(R + lo)));
      continue;
    }
#else
    (void)particles;
#endif
    copy_eight_rows(X, idx, k, s.x_i);
    copy_eight_rows(V, idx, k, s.v_i);
    if (W) copy_eight_rows(W, idx, k, s.w_i);
#if defined(SHPB_KERNEL_AVX512)
    _mm512_storeu_pd(s.r_i + k, _mm512_i32gather_pd(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(idx + k)), R, 8));
#else
    for (std::ptrdiff_t m = k; m < k + 8; ++m) s.r_i[m] = R[idx[m]];
#endif
  }
}

#if defined(SHPB_KERNEL_AVX512)
static_assert(std::is_standard_layout_v<Contact> && sizeof(Contact) == 48 && offsetof(Contact, j) == 4 &&
                  offsetof(Contact, h) == 8 && offsetof(ContactHistory, delta0) == 24 &&
                  offsetof(ContactHistory, bonded) == 32,
              "copy_records reads a Contact as (i, j; fs; delta0; bonded) at bytes 0, 4, 8, 32, 40");

// The fields of the intact bonds among eight records into scratch entries n, n + 1, ... in that
// order, as the scalar loop of the kernel would copy them; returns the new entry count. The records
// are bonds[t], ..., bonds[t + 7], or with kListed bonds[list[t]], ..., bonds[list[t + 7]]. Each is
// loaded as 32 bytes (i and j, fs) and 16 bytes (delta0, bonded), transposed in registers, and the
// broken bonds' lanes are squeezed out (compress): about a quarter of the instructions of the
// scalar copy. The stores write eight entries from n, the last ones past the intact bonds being
// overwritten or unused (n + 8 <= the block's bonds <= kEntries).
template <bool kListed, bool kBondIndex>
std::ptrdiff_t copy_records(const Contact* bonds, std::size_t t, const std::int32_t* list, std::ptrdiff_t n,
                            BondScratch& s) {
  const auto record = [&](int m) {
    const std::size_t b = kListed ? static_cast<std::size_t>(list[t + m]) : t + m;
    return reinterpret_cast<const double*>(bonds + b);
  };
  const auto tail = [&](int m) { return _mm_loadu_pd(record(m) + 4); };
  // (ij, fsx, fsy, fsz) of each record, with ij the 64 bits of i and j.
  __m256d head[8];
  for (int m = 0; m < 8; ++m) head[m] = _mm256_loadu_pd(record(m));
  const Columns h = transpose_rows(head);
  const __m512i ij = _mm512_castpd_si512(h.q[0]);
  const __m512d fsx = h.q[1], fsy = h.q[2], fsz = h.q[3];
  // (delta0_m, bonded_m) pairs, four to a register.
  __m512d e = _mm512_castpd128_pd512(tail(0)), f = _mm512_castpd128_pd512(tail(4));
  e = _mm512_insertf64x2(_mm512_insertf64x2(_mm512_insertf64x2(e, tail(1), 1), tail(2), 2), tail(3), 3);
  f = _mm512_insertf64x2(_mm512_insertf64x2(_mm512_insertf64x2(f, tail(5), 1), tail(6), 2), tail(7), 3);
  const __m512d delta0 = _mm512_permutex2var_pd(e, _mm512_setr_epi64(0, 2, 4, 6, 8, 10, 12, 14), f);
  const __m512i flags = _mm512_castpd_si512(_mm512_permutex2var_pd(e, _mm512_setr_epi64(1, 3, 5, 7, 9, 11, 13, 15), f));
  // The bool is the lowest byte of its 8 (the others are padding).
  const __mmask8 intact = _mm512_test_epi64_mask(flags, _mm512_set1_epi64(0xFF));
  const __m512i kept = _mm512_maskz_compress_epi64(intact, ij);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(s.index_i + n), _mm512_cvtepi64_epi32(kept));
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(s.index_j + n), _mm512_cvtepi64_epi32(_mm512_srli_epi64(kept, 32)));
  _mm512_storeu_pd(s.shear[0] + n, _mm512_maskz_compress_pd(intact, fsx));
  _mm512_storeu_pd(s.shear[1] + n, _mm512_maskz_compress_pd(intact, fsy));
  _mm512_storeu_pd(s.shear[2] + n, _mm512_maskz_compress_pd(intact, fsz));
  _mm512_storeu_pd(s.delta0 + n, _mm512_maskz_compress_pd(intact, delta0));
  if constexpr (kBondIndex) {
    const __m256i index = kListed ? _mm256_loadu_si256(reinterpret_cast<const __m256i*>(list + t))
                                  : _mm256_add_epi32(_mm256_set1_epi32(static_cast<std::int32_t>(t)),
                                                     _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(s.bond + n), _mm256_maskz_compress_epi32(intact, index));
  }
  return n + __builtin_popcount(intact);
}
#endif

// kListed: bonds list[begin], ..., list[end - 1] instead of bonds begin, ..., end - 1.
template <bool kRotation, bool kSpeeds, bool kCertify, bool kListed = false>
std::size_t intact_bond_forces_impl(const ContactLaw& law, const Particles& p, const Contact* bonds, std::size_t begin,
                                    std::size_t end, double dt, BondScratch& s, const std::int32_t* list) {
  const double* X = p.x.data()->data();
  const double* V = p.v.data()->data();
  const double* W = p.omega.data()->data();
  const double* R = p.radius.data();
  const ContactLaw springs = law;  // a local copy: the stores below cannot alias it
  const double ks_dt = law.ks * dt, nb = law.nb, sb2 = law.sb * law.sb;
  // Each scratch array through its own pointer (the SIMD loop addressed from &s is about 15 % slower).
  double *F0 = s.force[0], *F1 = s.force[1], *F2 = s.force[2];
  double *A0 = s.torque_i[0], *A1 = s.torque_i[1], *A2 = s.torque_i[2];
  double *B0 = s.torque_j[0], *B1 = s.torque_j[1], *B2 = s.torque_j[2];
  double *S0 = s.shear[0], *S1 = s.shear[1], *S2 = s.shear[2];
  std::uint8_t* simple = s.simple;
  double* FN = s.normal;
  double *VN = nullptr, *T0 = nullptr, *T1 = nullptr, *T2 = nullptr;
  if constexpr (kSpeeds) {
    VN = s.speed_n;
    T0 = s.speed_t[0];
    T1 = s.speed_t[1];
    T2 = s.speed_t[2];
  }
  // The intact bonds' fields, copied to flat arrays in bond order (the vectoriser does not gather
  // from the 48-byte Contact records, and broken bonds need no lane); the shear output arrays hold
  // the old shear force until the kernel overwrites it.
  std::int32_t* I = s.index_i;
  std::int32_t* J = s.index_j;
  std::int32_t* Bi = s.bond;
  double* D0 = s.delta0;
  std::ptrdiff_t n = 0;
  std::size_t t = begin;
#if defined(SHPB_KERNEL_AVX512)
  for (; t + 8 <= end; t += 8) n = copy_records<kListed, (kCertify || kListed)>(bonds, t, list, n, s);
#endif
  for (; t < end; ++t) {
    std::size_t b = t;
    if constexpr (kListed) b = static_cast<std::size_t>(list[t]);
    const Contact& c = bonds[b];
    if (!c.h.bonded) continue;
    if constexpr (kCertify || kListed) Bi[n] = static_cast<std::int32_t>(b);
    I[n] = c.i;
    J[n] = c.j;
    S0[n] = c.h.fs.x();
    S1[n] = c.h.fs.y();
    S2[n] = c.h.fs.z();
    D0[n] = c.h.delta0;
    ++n;
  }
  if (n == 0) return 0;
  // The particles' rows, eight entries at a time (the entries past n repeat the last entry's i, so
  // that the i's still never decrease, and entry 0's j).
  const std::ptrdiff_t padded = (n + 7) / 8 * 8;
  for (std::ptrdiff_t k = n; k < padded; ++k) {
    I[k] = I[n - 1];
    J[k] = J[0];
  }
  copy_rows_i(X, V, kRotation ? W : nullptr, R, p.size(), I, padded, s);
  copy_rows(X, J, padded, s.x_j);
  copy_rows(V, J, padded, s.v_j);
  if constexpr (kRotation) copy_rows(W, J, padded, s.w_j);
  const double *Xi0 = s.x_i[0], *Xi1 = s.x_i[1], *Xi2 = s.x_i[2], *Xj0 = s.x_j[0], *Xj1 = s.x_j[1], *Xj2 = s.x_j[2];
  const double *Vi0 = s.v_i[0], *Vi1 = s.v_i[1], *Vi2 = s.v_i[2], *Vj0 = s.v_j[0], *Vj1 = s.v_j[1], *Vj2 = s.v_j[2];
  const double *Wi0 = s.w_i[0], *Wi1 = s.w_i[1], *Wi2 = s.w_i[2], *Wj0 = s.w_j[0], *Wj1 = s.w_j[1], *Wj2 = s.w_j[2];
  const double* Ri = s.r_i;

  // Three SIMD loops over the entries, each a part of the one bond's arithmetic in the full law's
  // order, so the same bits as one loop. The work per bond is a chain of two square roots and two
  // divisions (the distance and its inverse, then the shear force's rescaling into the new plane),
  // and with the whole chain in one loop an iteration is so long that few overlap and the core
  // waits on the chain (leaving out the rescaling's square root and division alone took the contact
  // pass to 0.89-0.92 of its time); split, each loop's chain is short and its iterations overlap
  // (the contact pass took 0.957-0.975 of its time on the paper bench and 0.956-0.958 on the 1/8
  // bench, within one process; docs/performance.md). Between the loops the entries' columns hold the parts:
  // force[] the unit normal n, normal[] the overlap delta, torque_i[0] and torque_j[0] the lever arms
  // ai and aj, shear[] the old shear force rotated into the plane; the last loop overwrites each
  // with the entry's results.
  double *Nx = F0, *Ny = F1, *Nz = F2, *Delta = FN, *Ai = A0, *Aj = B0;

  // The normal and the overlap.
#pragma omp simd
  for (std::ptrdiff_t k = 0; k < n; ++k) {
    const double dx = Xj0[k] - Xi0[k], dy = Xj1[k] - Xi1[k], dz = Xj2[k] - Xi2[k];
    const double dist = std::sqrt((dx * dx + dy * dy) + dz * dz);
    const double inv = 1.0 / dist;
    Nx[k] = dx * inv;
    Ny[k] = dy * inv;
    Nz[k] = dz * inv;
    const double ri = Ri[k], rj = R[J[k]];
    const double delta = ri + rj - dist;
    Delta[k] = delta;
    if constexpr (kRotation) {
      Ai[k] = ri - 0.5 * delta;
      Aj[k] = rj - 0.5 * delta;
    }
  }

  // rotate_into_plane, without its branches: fs = 0 gives fs_p = 0 and scale 1.
#pragma omp simd
  for (std::ptrdiff_t k = 0; k < n; ++k) {
    const double nx = Nx[k], ny = Ny[k], nz = Nz[k];
    const double gx = S0[k], gy = S1[k], gz = S2[k];
    const double g2 = (gx * gx + gy * gy) + gz * gz;
    const double gn = (gx * nx + gy * ny) + gz * nz;
    const double px = gx - gn * nx, py = gy - gn * ny, pz = gz - gn * nz;
    const double p2 = (px * px + py * py) + pz * pz;
    const double scale = p2 > 0.0 ? std::sqrt(g2 / (p2 > 0.0 ? p2 : 1.0)) : 1.0;
    S0[k] = px * scale;
    S1[k] = py * scale;
    S2[k] = pz * scale;
  }

  // The relative velocity at the contact, the springs and the outputs.
#pragma omp simd
  for (std::ptrdiff_t k = 0; k < n; ++k) {
    const double nx = Nx[k], ny = Ny[k], nz = Nz[k];
    const double delta = Delta[k];
    double ai = 0.0, aj = 0.0;
    double vx = Vj0[k] - Vi0[k], vy = Vj1[k] - Vi1[k], vz = Vj2[k] - Vi2[k];
    if constexpr (kRotation) {
      ai = Ai[k];
      aj = Aj[k];
      const double wx = aj * Wj0[k] + ai * Wi0[k], wy = aj * Wj1[k] + ai * Wi1[k], wz = aj * Wj2[k] + ai * Wi2[k];
      vx -= wy * nz - wz * ny;
      vy -= wz * nx - wx * nz;
      vz -= wx * ny - wy * nx;
    }
    const double rx = S0[k], ry = S1[k], rz = S2[k];

    const double vn = (vx * nx + vy * ny) + vz * nz;
    const double tx = vx - vn * nx, ty = vy - vn * ny, tz = vz - vn * nz;
    const double sx = rx - ks_dt * tx, sy = ry - ks_dt * ty, sz = rz - ks_dt * tz;
    const double fn = LinearBond::spring_normal(springs, delta - D0[k]);
    const double s2 = (sx * sx + sy * sy) + sz * sz;
    simple[k] = static_cast<std::uint8_t>(LinearBond::below_static_strength(fn, s2, nb, sb2));
    if constexpr (kCertify) FN[k] = fn;
    if constexpr (kSpeeds) {
      VN[k] = vn;
      T0[k] = tx;
      T1[k] = ty;
      T2[k] = tz;
    }

    F0[k] = fn * nx + sx;
    F1[k] = fn * ny + sy;
    F2[k] = fn * nz + sz;
    S0[k] = sx;
    S1[k] = sy;
    S2[k] = sz;
    if constexpr (kRotation) {
      const double cx = ny * sz - nz * sy, cy = nz * sx - nx * sz, cz = nx * sy - ny * sx;
      A0[k] = ai * cx;
      A1[k] = ai * cy;
      A2[k] = ai * cz;
      B0[k] = aj * cx;
      B1[k] = aj * cy;
      B2[k] = aj * cz;
    }
  }
  return static_cast<std::size_t>(n);
}

}  // namespace

std::size_t intact_bond_forces(const ContactLaw& law, const Particles& p, const Contact* bonds, std::size_t begin,
                               std::size_t end, const std::int32_t* list, double dt, bool rotation, bool speeds,
                               bool certify, BondScratch& scratch) {
  using Impl = std::size_t (*)(const ContactLaw&, const Particles&, const Contact*, std::size_t, std::size_t, double,
                               BondScratch&, const std::int32_t*);
  static constexpr Impl kImpl[16] = {
      intact_bond_forces_impl<false, false, false>,      intact_bond_forces_impl<false, false, true>,
      intact_bond_forces_impl<false, true, false>,       intact_bond_forces_impl<false, true, true>,
      intact_bond_forces_impl<true, false, false>,       intact_bond_forces_impl<true, false, true>,
      intact_bond_forces_impl<true, true, false>,        intact_bond_forces_impl<true, true, true>,
      intact_bond_forces_impl<false, false, false, true>, intact_bond_forces_impl<false, false, true, true>,
      intact_bond_forces_impl<false, true, false, true>,  intact_bond_forces_impl<false, true, true, true>,
      intact_bond_forces_impl<true, false, false, true>,  intact_bond_forces_impl<true, false, true, true>,
      intact_bond_forces_impl<true, true, false, true>,   intact_bond_forces_impl<true, true, true, true>};
  const int variant = (list ? 8 : 0) + (rotation ? 4 : 0) + (speeds ? 2 : 0) + (certify ? 1 : 0);
  if (end - begin > BondScratch::kEntries)
    throw std::logic_error("intact_bond_forces: " + std::to_string(end - begin) + " bonds for a scratch block of " +
                           std::to_string(BondScratch::kEntries));
  return kImpl[variant](law, p, bonds, begin, end, dt, scratch, list);
}

std::size_t intact_bond_forces_listed(const ContactLaw& law, const Particles& p, const Contact* bonds,
                                      const std::int32_t* list, std::size_t count, double dt, bool rotation,
                                      BondScratch& scratch) {
  return intact_bond_forces(law, p, bonds, 0, count, list, dt, rotation, false, false, scratch);
}

void copy_state_columns(const double* state, std::size_t width, const BondScratch& scratch,
                        const std::int32_t* pending, std::size_t count, double* out) {
  const auto row = [&](std::size_t t) {
    return state + static_cast<std::size_t>(scratch.bond[pending[t]]) * width;
  };
  std::size_t t0 = 0;
#if defined(SHPB_KERNEL_AVX512)
  if (width % 4 == 0)
    for (; t0 + 8 <= count; t0 += 8) {
      const double* from[8];
      for (int m = 0; m < 8; ++m) from[m] = row(t0 + static_cast<std::size_t>(m));
      for (std::size_t c0 = 0; c0 < width; c0 += 4) {
        __m256d r[8];  // components c0, ..., c0 + 3 of each bond's state
        for (int m = 0; m < 8; ++m) r[m] = _mm256_loadu_pd(from[m] + c0);
        const Columns q = transpose_rows(r);
        for (std::size_t c = 0; c < 4; ++c) _mm512_storeu_pd(out + (c0 + c) * count + t0, q.q[c]);
      }
    }
#endif
  for (std::size_t t = t0; t < count; ++t)
    for (std::size_t c = 0; c < width; ++c) out[c * count + t] = row(t)[c];
}

bool row_scatter_built() {
#if defined(SHPB_KERNEL_AVX512)
  return true;
#else
  return false;
#endif
}

void scatter_simple_block(Contact* bonds, std::size_t begin, std::size_t end, const BondScratch& s, Vec3* f,
                          Vec3* torque, bool rotation, std::int32_t j_end) {
#if defined(SHPB_KERNEL_AVX512)
  static_assert(sizeof(Vec3) == 3 * sizeof(double), "a particle's row is three doubles");
  const std::size_t count = end - begin;
  const __mmask8 xyz = 0x7;
  // Columns c[0..2][k0, k0 + 8) as four registers of two rows each: out[q] holds rows q and q + 4,
  // each (c0, c1, c2, c2); the fourth lane is masked off wherever a row is used.
  const __m512i lo = _mm512_set_epi64(13, 12, 5, 4, 9, 8, 1, 0), hi = _mm512_set_epi64(15, 14, 7, 6, 11, 10, 3, 2);
  const auto rows = [&](const double (*c)[BondScratch::kEntries], std::size_t k0, __m512d* out) {
    const __m512d a = _mm512_loadu_pd(c[0] + k0), b = _mm512_loadu_pd(c[1] + k0), z = _mm512_loadu_pd(c[2] + k0);
    const __m512d t0 = _mm512_unpacklo_pd(a, b), t1 = _mm512_unpackhi_pd(a, b);  // a0 b0 a2 b2 ..., a1 b1 ...
    const __m512d t2 = _mm512_unpacklo_pd(z, z), t3 = _mm512_unpackhi_pd(z, z);
    out[0] = _mm512_permutex2var_pd(t0, lo, t2);
    out[2] = _mm512_permutex2var_pd(t0, hi, t2);
    out[1] = _mm512_permutex2var_pd(t1, lo, t3);
    out[3] = _mm512_permutex2var_pd(t1, hi, t3);
  };
  double* const F = f->data();
  double* const T = torque->data();
  std::int32_t run_i = -1;  // the particle whose force and torque fi and ti hold (-1: none)
  __m256d fi = _mm256_setzero_pd(), ti = _mm256_setzero_pd();
  const auto flush = [&] {
    if (run_i < 0) return;
    _mm256_mask_storeu_pd(F + 3 * run_i, xyz, fi);
    if (rotation) _mm256_mask_storeu_pd(T + 3 * run_i, xyz, ti);
  };
  const auto apply = [&](Contact& c, __m256d force, __m256d shear, __m256d ta, __m256d tb, bool rot) {
    _mm256_mask_storeu_pd(c.h.fs.data(), xyz, shear);
    if (c.i != run_i) {
      flush();
      run_i = c.i;
      fi = _mm256_maskz_loadu_pd(xyz, F + 3 * run_i);
      if (rot) ti = _mm256_maskz_loadu_pd(xyz, T + 3 * run_i);
    }
    const bool to_j = c.j < j_end;
    if (to_j) {
      double* const fj = F + 3 * c.j;
      _mm256_mask_storeu_pd(fj, xyz, _mm256_add_pd(_mm256_maskz_loadu_pd(xyz, fj), force));
    }
    fi = _mm256_sub_pd(fi, force);
    if (rot) {
      ti = _mm256_sub_pd(ti, ta);
      if (to_j) {
        double* const tj = T + 3 * c.j;
        _mm256_mask_storeu_pd(tj, xyz, _mm256_sub_pd(_mm256_maskz_loadu_pd(xyz, tj), tb));
      }
    }
  };
  const auto half = [](__m512d z, int h) { return h ? _mm512_extractf64x4_pd(z, 1) : _mm512_castpd512_pd256(z); };
  const auto groups = [&](auto rot) {
    constexpr bool kRot = decltype(rot)::value;
    for (std::size_t k0 = 0; k0 < count; k0 += 8) {
      __m512d fr[4], sr[4], ar[4] = {}, br[4] = {};  // the torques' rows only with rotation
      rows(s.force, k0, fr);
      rows(s.shear, k0, sr);
      if constexpr (kRot) {
        rows(s.torque_i, k0, ar);
        rows(s.torque_j, k0, br);
      }
      const std::size_t g = std::min<std::size_t>(8, count - k0);
      Contact* const c = bonds + begin + k0;
#pragma GCC unroll 8
      for (int m = 0; m < 8; ++m) {
        if (static_cast<std::size_t>(m) >= g) break;
        apply(c[m], half(fr[m % 4], m / 4), half(sr[m % 4], m / 4), half(ar[m % 4], m / 4), half(br[m % 4], m / 4),
              kRot);
      }
    }
  };
  if (rotation) groups(std::true_type{});
  else groups(std::false_type{});
  flush();
#else
  (void)bonds, (void)begin, (void)end, (void)s, (void)f, (void)torque, (void)rotation, (void)j_end;
  throw std::logic_error("scatter_simple_block: a build without AVX-512");
#endif
}

namespace {

// The cache lines holding elements [from, to) of `array`; `write`: the caller will store to them.
template <class T>
void prefetch_lines(const T* array, std::size_t from, std::size_t to, bool write) {
  const char* base = reinterpret_cast<const char*>(array);
  for (std::size_t o = from * sizeof(T) & ~std::size_t{63}; o < to * sizeof(T); o += 64) {
    if (write) __builtin_prefetch(base + o, 1);
    else __builtin_prefetch(base + o, 0);
  }
}

}  // namespace

void prefetch_bond_records(const Contact* bonds, std::size_t from, std::size_t to) {
  if (from < to) prefetch_lines(bonds, from, to, true);
}

void prefetch_listed_records(const Contact* bonds, const std::int32_t* list, std::size_t from, std::size_t to) {
  for (std::size_t t = from; t < to; ++t) {
    const char* record = reinterpret_cast<const char*>(bonds + list[t]);
    __builtin_prefetch(record, 1);
    __builtin_prefetch(record + sizeof(Contact) - 1, 1);  // a 48-byte record may end on the next line
  }
}

bool BondFrontPrefetch::plan(const Particles& p, const Contact* bonds, std::size_t n, std::size_t block) {
  if (p.size() < kMinParticles) return false;
  if (bonds == planned_for_ && n == planned_n_ && block == planned_block_) return true;
  const std::size_t blocks = (n + block - 1) / block;
  front_.assign(blocks, 0);
  std::size_t reach = 0;
  for (std::size_t k = 0; k < blocks; ++k) {
    for (std::size_t b = k * block; b < std::min(n, (k + 1) * block); ++b)
      reach = std::max(reach, static_cast<std::size_t>(bonds[b].j) + 1);
    front_[k] = reach + kParticlesAhead;
  }
  planned_for_ = bonds;
  planned_n_ = n;
  planned_block_ = block;
  return true;
}

void BondFrontPrefetch::ask(const Particles& p, std::size_t blk, Cursor& c) const {
  if (blk >= front_.size()) return;
  const std::size_t want = std::min(p.size(), front_[blk]);
  if (want <= c.fetched) return;
  // Positions, velocities and spins are copied by the kernel, radii gathered, forces and torques
  // added to by the scatter.
  prefetch_lines(p.x.data(), c.fetched, want, false);
  prefetch_lines(p.v.data(), c.fetched, want, false);
  prefetch_lines(p.omega.data(), c.fetched, want, false);
  prefetch_lines(p.radius.data(), c.fetched, want, false);
  const std::size_t written = std::min(want, c.end);
  if (c.fetched < written) {
    prefetch_lines(p.f.data(), c.fetched, written, true);
    prefetch_lines(p.torque.data(), c.fetched, written, true);
  }
  c.fetched = want;
}

}  // namespace shpb::solver
