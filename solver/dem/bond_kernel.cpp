// The intact-bond fast path: branch-free per bond, so that the compiler runs one bond per SIMD lane
// (`#pragma omp simd`, enabled by -fopenmp-simd, which needs no OpenMP runtime). The formulas and
// their order are those of loop::contact_force() and spring_bond_step() for a bonded contact; Eigen's fixed-size
// reductions are written out in its order ((x x + y y) + z z).
#include "solver/dem/bond_kernel.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "solver/laws/linear_bond.hpp"

namespace shpb::solver {

namespace {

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
  for (std::size_t t = begin; t < end; ++t) {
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

#pragma omp simd
  for (std::ptrdiff_t k = 0; k < n; ++k) {
    const std::int32_t ii = I[k], jj = J[k];
    const std::ptrdiff_t i = 3 * static_cast<std::ptrdiff_t>(ii), j = 3 * static_cast<std::ptrdiff_t>(jj);
    const double dx = X[j] - X[i], dy = X[j + 1] - X[i + 1], dz = X[j + 2] - X[i + 2];
    const double dist = std::sqrt((dx * dx + dy * dy) + dz * dz);
    const double inv = 1.0 / dist;
    const double nx = dx * inv, ny = dy * inv, nz = dz * inv;
    const double ri = R[ii], rj = R[jj];
    const double delta = ri + rj - dist;
    const double ai = ri - 0.5 * delta, aj = rj - 0.5 * delta;

    double vx = V[j] - V[i], vy = V[j + 1] - V[i + 1], vz = V[j + 2] - V[i + 2];
    if constexpr (kRotation) {
      const double wx = aj * W[j] + ai * W[i], wy = aj * W[j + 1] + ai * W[i + 1], wz = aj * W[j + 2] + ai * W[i + 2];
      vx -= wy * nz - wz * ny;
      vy -= wz * nx - wx * nz;
      vz -= wx * ny - wy * nx;
    }

    // rotate_into_plane, without its branches: fs = 0 gives fs_p = 0 and scale 1.
    const double gx = S0[k], gy = S1[k], gz = S2[k];
    const double g2 = (gx * gx + gy * gy) + gz * gz;
    const double gn = (gx * nx + gy * ny) + gz * nz;
    const double px = gx - gn * nx, py = gy - gn * ny, pz = gz - gn * nz;
    const double p2 = (px * px + py * py) + pz * pz;
    const double scale = p2 > 0.0 ? std::sqrt(g2 / (p2 > 0.0 ? p2 : 1.0)) : 1.0;
    const double rx = px * scale, ry = py * scale, rz = pz * scale;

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

void BondFrontPrefetch::before_block(const Particles& p, const Contact* bonds, std::size_t n, std::size_t block,
                                     std::size_t blk) {
  if (p.size() < kMinParticles) return;
  if (bonds != planned_for_ || n != planned_n_ || block != planned_block_) {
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
  }
  if (blk == 0) fetched_ = 0;
  if (blk >= front_.size()) return;
  // The records of the block after the next (the scatter writes their shear force).
  prefetch_lines(bonds, std::min(n, (blk + 2) * block), std::min(n, (blk + 3) * block), true);
  const std::size_t want = std::min(p.size(), front_[blk]);
  if (want <= fetched_) return;
  // Positions, velocities and spins are gathered by the kernel, forces and torques added to by
  // the scatter.
  prefetch_lines(p.x.data(), fetched_, want, false);
  prefetch_lines(p.v.data(), fetched_, want, false);
  prefetch_lines(p.omega.data(), fetched_, want, false);
  prefetch_lines(p.radius.data(), fetched_, want, false);
  prefetch_lines(p.f.data(), fetched_, want, true);
  prefetch_lines(p.torque.data(), fetched_, want, true);
  fetched_ = want;
}

}  // namespace shpb::solver
