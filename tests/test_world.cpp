// Tests of the World step on a small bonded specimen (the paper's 12.7 x 12.7 mm cylinder with radii
// x4, a few hundred spheres, genesis at 0.5 GPa): determinism by state hash, the critical time step
// and its refusal, stiff springs, extreme rate coefficients, energy conservation of a free elastic
// vibration, local damping in the energy ledger, and a NaN that stops the run with a diagnostic.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <cstdint>
#include <cstring>
#include <random>
#include <regex>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include "solver/dem/bond_kernel.hpp"
#include "solver/dem/packing.hpp"
#include "solver/dem/task_pool.hpp"
#include "solver/dem/particle_kernel.hpp"
#include "solver/laws/linear_bond.hpp"
#include "solver/io/run_output.hpp"
#include "solver/run_scene.hpp"
#include "solver/dem/timestep.hpp"

using namespace shpb::solver;

namespace {

constexpr double kCs = 3180.0;  // c_s of the specimen (m/s), docs/model.md

SpecimenSpec small_spec(std::uint64_t seed = 7) {
  SpecimenSpec s = paper_specimen();
  s.radius_min *= 4.0;
  s.radius_max *= 4.0;
  s.genesis_pressure = 0.5e9;
  s.seed = seed;
  return s;
}

const Packing& small_packing() {
  static const Packing packing = generate_packing(small_spec(), kTable2Kn);
  return packing;
}

ContactLaw table2_law() { return ContactLaw{10.4e6, 3.82e6, 0.9, 4.1, 0.5, 0.0, 0.0}; }

World specimen(const ContactLaw& law, double damping = 0.0) {
  WorldParams wp;
  wp.law = law;
  wp.law_style = &paper_law();  // the paper's bond as written (Eqs. 12-13), as these tests were made
  wp.damping = damping;
  return bonded_world(small_packing(), small_spec(), wp);
}

// Uniform random velocities in [-speed, speed]^3 and spins that give the same rim speed, from a
// fixed seed (mt19937_64 raw bits: the same on every platform).
void shake(World& w, double speed, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto unit = [&rng]() { return 2.0 * (static_cast<double>(rng() >> 11) * 0x1.0p-53) - 1.0; };
  for (std::size_t i = 0; i < w.particles.size(); ++i) {
    w.particles.v[i] = speed * Vec3(unit(), unit(), unit());
    w.particles.omega[i] = (speed / w.particles.radius[i]) * Vec3(unit(), unit(), unit());
  }
}

// Sets dt = safety * critical and starts the run.
TimeStepEstimate start_with_step(World& w, double safety) {
  const TimeStepEstimate est = choose_time_step(w, safety, 0.0);
  w.params.dt = est.chosen_s;
  w.start();
  return est;
}

bool all_finite(const World& w) {
  const Particles& p = w.particles;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (!p.x[i].allFinite() || !p.v[i].allFinite() || !p.omega[i].allFinite() || !p.f[i].allFinite() ||
        !p.torque[i].allFinite())
      return false;
  for (const auto& c : w.bonds)
    if (!c.h.fs.allFinite()) return false;
  const EnergyLedger& e = w.energy;
  for (double v : {e.initial, e.kinetic, e.elastic, e.damping, e.friction, e.released, e.wall_work})
    if (!std::isfinite(v)) return false;
  return true;
}

std::uint64_t hash_after(std::uint64_t velocity_seed, int steps) {
  World w = specimen(table2_law());
  shake(w, 0.05, velocity_seed);
  start_with_step(w, 0.8);
  for (int s = 0; s < steps; ++s) w.step();
  return w.state_hash();
}

}  // namespace

TEST(WorldDeterminism, SameSpecAndSeedGiveTheSameStateHash) {
  // Two runs from two independently generated packings of the same spec and seed.
  const Packing fresh = generate_packing(small_spec(), kTable2Kn);
  ASSERT_EQ(fresh.x.size(), small_packing().x.size());
  const std::uint64_t a = hash_after(42, 500);
  const std::uint64_t b = hash_after(42, 500);
  EXPECT_EQ(a, b);
  WorldParams wp;
  wp.law = table2_law();
  wp.law_style = &paper_law();
  World w = bonded_world(fresh, small_spec(), wp);
  shake(w, 0.05, 42);
  start_with_step(w, 0.8);
  for (int s = 0; s < 500; ++s) w.step();
  EXPECT_EQ(w.state_hash(), a) << "a regenerated packing must run to the same state";
  // The hash sees the state: another velocity seed, or one step fewer, gives another hash.
  EXPECT_NE(hash_after(43, 500), a);
  EXPECT_NE(hash_after(42, 499), a);
}

TEST(WorldDeterminism, PlatenPressDeterministic) {
  auto pressed = []() {
    World w = specimen(table2_law(), 0.1);
    PlaneWall top;
    top.point = Vec3(0, 0, 0.5 * small_spec().thickness);
    top.normal = -Vec3::UnitZ();
    top.velocity = Vec3(0, 0, -0.5);
    top.kn = 10.4e6;
    top.ks = 3.82e6;
    top.mu = 0.5;
    PlaneWall bottom = top;
    bottom.point = -top.point;
    bottom.normal = Vec3::UnitZ();
    bottom.velocity = -top.velocity;
    w.walls = {top, bottom};
    start_with_step(w, 0.5);
    for (int s = 0; s < 500; ++s) w.step();
    return std::make_pair(w.state_hash(), w.walls[0].force.z());
  };
  const auto [h1, f1] = pressed();
  const auto [h2, f2] = pressed();
  EXPECT_EQ(h1, h2);
  EXPECT_EQ(f1, f2);
  EXPECT_GT(std::abs(f1), 0.0) << "the platens must have reached the specimen";
}

TEST(TimeStep, StiffSpringsShrinkTheStepBySqrt1000) {
  World soft = specimen(table2_law());
  ContactLaw stiff_law = table2_law();
  stiff_law.kn *= 1000.0;
  stiff_law.ks *= 1000.0;
  World stiff = specimen(stiff_law);
  soft.params.dt = stiff.params.dt = 1e-9;
  soft.start();
  stiff.start();
  const TimeStepEstimate a = critical_time_step(soft), b = critical_time_step(stiff);
  ASSERT_GT(a.critical_s, 0.0);
  EXPECT_NEAR(a.critical_s / b.critical_s, std::sqrt(1000.0), 1e-9 * std::sqrt(1000.0));
  EXPECT_EQ(a.limited_by, b.limited_by);
  EXPECT_TRUE(a.limited_by == "particle_translation" || a.limited_by == "particle_rotation") << a.limited_by;
}

TEST(TimeStep, StiffSpringRunStaysFiniteWithBoundedEnergyError) {
  ContactLaw law = table2_law();
  law.kn *= 1000.0;
  law.ks *= 1000.0;
  World w = specimen(law);
  shake(w, 0.05, 3);
  const TimeStepEstimate est = start_with_step(w, 0.8);
  EXPECT_NEAR(est.margin, 1.0 / 0.8, 1e-12);
  const double e0 = w.energy.initial;
  for (int s = 0; s < 1000; ++s) w.step();
  w.refresh_energy();
  EXPECT_TRUE(all_finite(w));
  // Table 2 strengths with 1000x stiffer springs: the shaken specimen breaks apart, so this also
  // checks the ledger's break and slip terms. 0.8 dt_crit alone leaves ~0.6 % (see Energy tests).
  EXPECT_GT(w.broken_tension + w.broken_shear, 0);
  EXPECT_LT(w.energy.relative_error(), 0.02);
  EXPECT_LT(w.energy.kinetic + w.energy.elastic, 1.05 * e0) << "no energy from nowhere";
}

TEST(TimeStep, RefusesAStepAboveTheCriticalOne) {
  World w = specimen(table2_law());
  w.params.dt = 1e-9;
  w.start();
  const double critical = critical_time_step(w).critical_s;
  try {
    choose_time_step(w, 0.8, 1.5 * critical);
    FAIL() << "1.5x the critical step must be refused";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("critical"), std::string::npos) << e.what();
  }
  const TimeStepEstimate ok = choose_time_step(w, 0.8, 0.99 * critical);
  EXPECT_EQ(ok.chosen_s, 0.99 * critical);
  EXPECT_NEAR(ok.margin, 1.0 / 0.99, 1e-12);
  EXPECT_NEAR(choose_time_step(w, 0.8, 0.0).chosen_s, 0.8 * critical, 1e-15 * critical);
}

TEST(TimeStep, CriticalStepIsStableAndThreeTimesItIsNot) {
  // The bound is conservative: a free vibration at 0.99 dt_crit stays bounded; the critical step
  // is not far below the true limit either: at 3x the run blows up or throws.
  auto run = [](double factor) {
    World w = specimen(ContactLaw{10.4e6, 3.82e6, 1e30, 1e30, 0.5, 0.0, 0.0});
    shake(w, 0.05, 9);
    w.params.dt = 1e-9;
    w.start();
    w.params.dt = factor * critical_time_step(w).critical_s;
    w.start();
    const double e0 = w.energy.initial;
    try {
      for (int s = 0; s < 3000; ++s) w.step();
    } catch (const NumericalError&) {
      return std::numeric_limits<double>::infinity();
    }
    w.refresh_energy();
    return (w.energy.kinetic + w.energy.elastic) / e0;
  };
  EXPECT_LT(run(0.99), 1.05);
  EXPECT_GT(run(3.0), 10.0);
}

TEST(ExtremeRate, NoInfOrNanAndBoundedExponentsAreCounted) {
  ContactLaw law = table2_law();
  law.beta_n_s_per_m = law.beta_s_s_per_m = 1e9 / kCs;  // beta' = 1e9
  World w = specimen(law);
  shake(w, 30.0, 11);  // tens of m/s
  start_with_step(w, 0.8);
  for (int s = 0; s < 2000; ++s) w.step();
  w.refresh_energy();
  EXPECT_TRUE(all_finite(w));
  EXPECT_GT(w.exponent_bounded, 0);
  // Bonds still break: where a contact's relative velocity passes through zero (a turning point of
  // its vibration, where the force peaks) the rate strength falls back to nb, sb.
  EXPECT_TRUE(std::isfinite(w.energy.relative_error()));
}

TEST(ExtremeRate, ZeroRateCoefficientBreaksBondsAtTheSameVelocities) {
  // The control of the test above: with beta' = 0 the same shaking breaks bonds, so the extreme
  // case was loaded past the static strengths.
  World w = specimen(table2_law());
  shake(w, 30.0, 11);
  start_with_step(w, 0.8);
  for (int s = 0; s < 2000; ++s) w.step();
  EXPECT_GT(w.broken_tension + w.broken_shear, 0);
  EXPECT_EQ(w.exponent_bounded, 0);
  w.refresh_energy();
  EXPECT_TRUE(all_finite(w));
}

// Velocity Verlet does not conserve E = KE(v_n) + PE(x_n) exactly but a nearby "shadow" energy: for
// a mode of frequency w the measured energy oscillates by about (w dt)^2 / 4 without drifting. Near
// the stability limit (w dt -> 2 at dt_crit) that is a few %: 2.6 % at 0.8 dt_crit on this specimen,
// 0.75 % at 0.4, 0.2 % at 0.2. The 1 % test runs at 0.3 dt_crit and checks the O(dt^2) scaling and
// the absence of drift separately.
static double worst_energy_error(double safety, int steps, double* first = nullptr) {
  World w = specimen(ContactLaw{10.4e6, 3.82e6, 1e30, 1e30, 0.5, 0.0, 0.0});  // unbreakable
  shake(w, 0.05, 5);
  start_with_step(w, safety);
  double worst = 0.0;
  for (int s = 1; s <= steps; ++s) {
    w.step();
    if (s % 500 == 0) {
      w.refresh_energy();
      worst = std::max(worst, w.energy.relative_error());
      if (first && s == 500) *first = w.energy.relative_error();
    }
  }
  EXPECT_EQ(w.broken_tension + w.broken_shear, 0);
  EXPECT_GT(w.energy.elastic, 0.1 * w.energy.initial) << "energy must move into the springs";
  return worst;
}

TEST(Energy, VerletEnergyErrorIsSecondOrderInTheStep) {
  const double coarse = worst_energy_error(0.8, 2000), fine = worst_energy_error(0.4, 2000);
  EXPECT_GT(coarse / fine, 2.5);
  EXPECT_LT(coarse / fine, 5.5);
}

TEST(Energy, UndampedElasticSpecimenKeepsItsEnergyOver10000Steps) {
  double early = 0.0;
  const double worst = worst_energy_error(0.3, 10000, &early);
  EXPECT_LT(worst, 0.01);
  EXPECT_LT(worst - early, 0.002) << "bounded oscillation, no secular drift";
}

TEST(Energy, FragmentingSpecimenLedgerCloses) {
  // Shaken at 0.3 m/s most bonds break and fragments slide: released and friction terms must
  // account for what the springs lose (at 0.3 dt_crit the integrator's own share is < 0.1 %).
  World w = specimen(table2_law());
  shake(w, 0.3, 5);
  start_with_step(w, 0.3);
  for (int s = 0; s < 4000; ++s) w.step();
  w.refresh_energy();
  EXPECT_GT(w.broken_tension + w.broken_shear, w.bonds.size() / 2);
  EXPECT_GT(w.energy.friction, 0.0);
  EXPECT_LT(w.energy.relative_error(), 0.01);
}

TEST(Energy, LocalDampingDissipatesAndTheLedgerCloses) {
  World w = specimen(ContactLaw{10.4e6, 3.82e6, 1e30, 1e30, 0.5, 0.0, 0.0}, 0.3);
  shake(w, 0.05, 5);
  start_with_step(w, 0.8);
  for (int s = 0; s < 5000; ++s) w.step();
  w.refresh_energy();
  EXPECT_GT(w.energy.damping, 0.3 * w.energy.initial) << "alpha = 0.3 over 5000 steps damps most of it";
  EXPECT_LT(w.energy.kinetic + w.energy.elastic, 0.7 * w.energy.initial);
  EXPECT_LT(w.energy.relative_error(), 0.03);
}

// The end-of-step particle pass in SIMD lanes (particle_kernel.hpp) against the scalar loop it
// replaced, written here as it was (Eigen expressions): every velocity, force and torque bit for
// bit, with and without damping and rotation, on random forces and velocities with exact zeros
// among them (sign 0). The damping work bit for bit in the pass's order (blocks of 64 particles;
// in a block, particle k's terms to lane k mod 8, the lanes joined pairwise), and within rounding
// of the particle-by-particle sum. A particle count that is not a multiple of the block, nor of
// the lanes, exercises the last partial block and its remainder.
TEST(ParticlePass, DampedKickIsTheScalarLoopBitForBit) {
  const World base = specimen(table2_law());
  std::mt19937_64 rng(21);
  auto unit = [&rng]() {
    const double u = 2.0 * (static_cast<double>(rng() >> 11) * 0x1.0p-53) - 1.0;
    return std::abs(u) < 0.1 ? 0.0 : u;  // a tenth of the components exactly zero
  };
  Particles start = base.particles;
  // A count that is no multiple of the lanes (8), hence none of the block (64) either.
  while (start.size() % 8 == 0) start.add(start.x[0] + Vec3(0.0, 0.0, 1e-3), start.radius[0], 2700.0);
  for (std::size_t i = 0; i < start.size(); ++i) {
    start.v[i] = 0.3 * Vec3(unit(), unit(), unit());
    start.omega[i] = (0.3 / start.radius[i]) * Vec3(unit(), unit(), unit());
    start.f[i] = 2.0 * Vec3(unit(), unit(), unit());
    start.torque[i] = 2e-4 * Vec3(unit(), unit(), unit());
  }
  const double dt = 3e-8;
  for (double alpha : {0.0, 0.7})
    for (bool rotation : {false, true}) {
      Particles ref = start, simd = start;
      std::vector<std::vector<double>> work(ref.size());  // each particle's terms, in the scalar loop's order
      auto sign = [](double v) { return static_cast<double>(v > 0.0) - static_cast<double>(v < 0.0); };
      for (std::size_t i = 0; i < ref.size(); ++i) {
        if (alpha > 0.0) {
          const double hm = 0.5 * dt * ref.inv_mass[i], hi = 0.5 * dt * ref.inv_inertia[i];
          for (int d = 0; d < 3; ++d) {
            const double fd = alpha * std::abs(ref.f[i][d]) * sign(ref.v[i][d]);
            ref.f[i][d] -= fd;
            work[i].push_back(fd * (ref.v[i][d] + hm * ref.f[i][d]) * dt);
            if (rotation) {
              const double w = ref.omega[i][d];
              const double td = alpha * std::abs(ref.torque[i][d]) * sign(w);
              ref.torque[i][d] -= td;
              work[i].push_back(td * (w + hi * ref.torque[i][d]) * dt);
            }
          }
        }
        ref.v[i] += (0.5 * dt * ref.inv_mass[i]) * ref.f[i];
        if (rotation) ref.omega[i] += (0.5 * dt * ref.inv_inertia[i]) * ref.torque[i];
      }
      double lost = 0.0, in_order = 0.0, magnitude = 0.0;
      std::size_t terms = 0;
      for (std::size_t b0 = 0; b0 < ref.size(); b0 += 64) {
        double lane[8] = {};
        for (std::size_t i = b0; i < std::min(ref.size(), b0 + 64); ++i)
          for (const double term : work[i]) {
            lane[(i - b0) % 8] += term;
            in_order += term;
            magnitude += std::abs(term);
            ++terms;
          }
        lost += ((lane[0] + lane[1]) + (lane[2] + lane[3])) + ((lane[4] + lane[5]) + (lane[6] + lane[7]));
      }
      const KickTotals t = damp_kick_check(simd, alpha, dt, 0.5 * dt, rotation);
      SCOPED_TRACE(testing::Message() << "alpha " << alpha << ", rotation " << rotation);
      EXPECT_EQ(simd.v, ref.v);
      EXPECT_EQ(simd.omega, ref.omega);
      EXPECT_EQ(simd.f, ref.f);
      EXPECT_EQ(simd.torque, ref.torque);
      EXPECT_EQ(t.lost, lost);  // exact: the same terms added in the same order
      // The particle-by-particle sum differs by rounding only: each order of n terms rounds by at
      // most (n - 1) eps sum |term|, so the two by twice that.
      EXPECT_NEAR(t.lost, in_order, 2.0 * static_cast<double>(terms) * 0x1.0p-52 * magnitude);
      if (alpha > 0.0) {
        EXPECT_GT(t.lost, 0.0);  // damping forces oppose the velocity: positive work lost
        EXPECT_NE(t.lost, in_order) << "the orders differ somewhere in the last bits, or the test sees nothing";
      }
      EXPECT_TRUE(std::isfinite(t.check));
    }
  // No particles: nothing to do, nothing read.
  Particles none;
  const KickTotals empty = damp_kick_check(none, 0.7, dt, 0.5 * dt, true);
  EXPECT_EQ(empty.check, 0.0);
  EXPECT_EQ(empty.lost, 0.0);
  kick_drift_range(none, 0, 0, dt, true);
  // The check sees a non-finite value in any of x, v, omega (omega without rotation too).
  for (int what = 0; what < 3; ++what) {
    Particles p = start;
    Vec3& q = what == 0 ? p.x[p.size() - 1] : what == 1 ? p.v[p.size() / 2] : p.omega[0];
    q.z() = what == 1 ? std::numeric_limits<double>::infinity() : std::numeric_limits<double>::quiet_NaN();
    EXPECT_FALSE(std::isfinite(damp_kick_check(p, 0.7, dt, 0.5 * dt, false).check)) << "field " << what;
  }
}

TEST(Diagnostics, NanVelocityStopsTheStepNamingParticleAndStep) {
  // On one thread and on two (the end-of-step check then runs in chunks on the pool).
  for (int threads : {1, 2}) {
    if (threads > 1 && !threads_available()) continue;
    World w = specimen(table2_law());
    w.params.threads = threads;
    shake(w, 0.05, 5);
    start_with_step(w, 0.8);
    for (int s = 0; s < 10; ++s) w.step();
    const std::size_t victim = w.particles.size() / 2;
    w.particles.v[victim].y() = std::numeric_limits<double>::quiet_NaN();
    try {
      w.step();
      FAIL() << "a NaN velocity must stop the run (" << threads << " threads)";
    } catch (const NumericalError& e) {
      const std::string msg = e.what();
      EXPECT_TRUE(std::regex_search(msg, std::regex("particle " + std::to_string(victim) + "([^0-9]|$)"))) << msg;
      EXPECT_TRUE(std::regex_search(msg, std::regex("step 1[01]([^0-9]|$)"))) << msg;
    }
  }
}

TEST(Domain, ParticleLeavingTheDomainIsFrozenAndItsEnergyBooked) {
  World w = specimen(table2_law());
  shake(w, 0.05, 5);
  // The surface particle farthest from the specimen's centre, shot radially outward at 100 m/s:
  // its bonds break at once and it crosses a domain sphere of 1.5x the specimen's corner distance.
  const Particles& p = w.particles;
  Vec3 centre = Vec3::Zero();
  for (const auto& x : p.x) centre += x;
  centre /= static_cast<double>(p.size());
  std::size_t shot = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    if ((p.x[i] - centre).squaredNorm() > (p.x[shot] - centre).squaredNorm()) shot = i;
  const Vec3 out = (p.x[shot] - centre).normalized();
  w.particles.v[shot] = 100.0 * out;
  w.params.domain_center = centre;
  w.params.domain_radius = 1.5 * (p.x[shot] - centre).norm();
  start_with_step(w, 0.3);
  const double travel = w.params.domain_radius - (p.x[shot] - centre).norm();
  const int steps = static_cast<int>(2.0 * travel / (100.0 * w.params.dt));
  for (int s = 0; s < steps; ++s) w.step();

  EXPECT_EQ(w.particles_lost, 1);
  EXPECT_GT((p.x[shot] - centre).norm(), w.params.domain_radius);
  EXPECT_EQ(p.v[shot], Vec3::Zero());
  EXPECT_EQ(p.omega[shot], Vec3::Zero());
  EXPECT_EQ(p.inv_mass[shot], 0.0);
  EXPECT_EQ(p.inv_inertia[shot], 0.0);
  const Vec3 frozen_at = p.x[shot];
  for (int s = 0; s < 100; ++s) w.step();
  EXPECT_EQ(p.x[shot], frozen_at) << "a frozen particle stays where it left the domain";
  EXPECT_EQ(w.particles_lost, 1) << "counted once";
  w.refresh_energy();
  EXPECT_TRUE(all_finite(w));
  // The shot particle carried almost all the energy; the ledger books it as lost.
  EXPECT_GT(w.energy.lost, 0.9 * w.energy.initial);
  EXPECT_LT(w.energy.relative_error(), 0.01);
}

// The intact-bond fast path (bond_kernel.hpp) against the full law for every bond: a specimen
// shaken hard enough that bonds break mid-run (so both paths and the hand-over between them are
// exercised) must follow the same trajectory. The arithmetic is the same operation for operation
// (and no build contracts multiply-adds: -ffp-contract=off), so the states are bit-identical.
namespace {

// 400 steps of a specimen shaken hard enough that a few hundred bonds break, rate law on.
World breaking_run(bool fast_bonds, int threads, int segments = 0, int bond_block = 0, int row_scatter = 0,
                   bool rotation = true, const LawStyle* style = nullptr, const PassAlternation& alternate = {}) {
  World w = specimen(ContactLaw{10.4e6, 3.82e6, 0.9, 4.1, 0.5, 40.0, 40.0});
  if (style) w.params.law_style = style;
  w.params.fast_bonds = fast_bonds;
  w.params.threads = threads;
  w.params.segments = segments;  // many segments on this small specimen: their borders are exercised
  w.params.bond_block = bond_block;
  w.params.row_scatter = row_scatter;
  w.params.rotation = rotation;
  w.params.alternate = alternate;
  shake(w, 0.25, 11);
  start_with_step(w, 0.8);
  for (int s = 0; s < 400; ++s) w.step();
  return w;
}

// Two breaking runs in the same state to the bit: the kernel's paths, the breaks, the rate holds,
// the particles, bonds and law state, and the energy released.
void expect_same_breaking_run(const World& other, const World& reference) {
  EXPECT_EQ(other.listed_passes, reference.listed_passes);
  EXPECT_EQ(other.broken_tension, reference.broken_tension);
  EXPECT_EQ(other.broken_shear, reference.broken_shear);
  EXPECT_EQ(other.rate_held, reference.rate_held);
  EXPECT_EQ(other.exponent_bounded, reference.exponent_bounded);
  EXPECT_EQ(other.state_hash(), reference.state_hash());
  EXPECT_EQ(other.energy.released, reference.energy.released);
}

}  // namespace

TEST(BondFastPath, SameTrajectoryAsTheFullLawThroughBreakage) {
  const World full = breaking_run(false, 1), fast = breaking_run(true, 1);
  ASSERT_GT(full.broken_tension + full.broken_shear, 20);
  // Bonds past a static strength were held by the rate term and went through the certificate
  // (contact_loop.hpp certify_rate_holds), so that path is compared here too.
  EXPECT_GT(fast.rate_held, 1000);
  EXPECT_EQ(full.rate_held, 0);
  ASSERT_LT(full.broken_tension + full.broken_shear, static_cast<std::int64_t>(full.bonds.size() / 2));
  EXPECT_EQ(fast.broken_tension, full.broken_tension);
  EXPECT_EQ(fast.broken_shear, full.broken_shear);
  EXPECT_GT(fast.listed_passes, 0) << "past a thirty-second of the bonds broken, the kernel read the intact list";
  EXPECT_EQ(fast.exponent_bounded, full.exponent_bounded);
  double worst = 0.0, scale = 0.0;
  for (std::size_t i = 0; i < full.particles.size(); ++i) {
    worst = std::max(worst, (fast.particles.x[i] - full.particles.x[i]).norm());
    scale = std::max(scale, full.particles.x[i].norm());
  }
  EXPECT_LE(worst, 1e-12 * scale);
  EXPECT_EQ(fast.state_hash(), full.state_hash());
  EXPECT_EQ(fast.energy.released, full.energy.released);
}

// A measurement within one process (PassAlternation): each knob that changes no bit, switched every
// 8 contact passes through a breaking run, gives the run without it to the bit. Every pass but the
// first after each switch is timed, on its value's side (401 passes: start() and 400 steps; 51 of
// them follow a switch), and the knob is the world's own again between passes.
TEST(PassAlternation, EachKnobSwitchedEvery8PassesChangesNoBit) {
  using Knob = PassAlternation::Knob;
  const World plain = breaking_run(true, 1);
  struct Case {
    Knob knob;
    int a, b, threads;
  };
  std::vector<Case> cases = {{Knob::row_scatter, -1, 1, 1}, {Knob::bond_block, 40, 0, 1}, {Knob::prefetch, 0, -1, 1}};
  if (threads_available()) cases.push_back({Knob::threads, 2, 1, 2});
  for (const Case& c : cases) {
    SCOPED_TRACE(knob_name(c.knob));
    PassAlternation alternate;
    alternate.knob = c.knob;
    alternate.values[0] = c.a;
    alternate.values[1] = c.b;
    const World w = breaking_run(true, c.threads, 0, 0, 0, true, nullptr, alternate);
    expect_same_breaking_run(w, plain);
    const std::int64_t* passes = w.profile.alternate_passes;
    EXPECT_EQ(passes[0], 175);  // calls 1-7, 17-23, ..., 385-391: 25 runs of 7 (call 400 follows a switch)
    EXPECT_EQ(passes[1], 175);  // calls 9-15, 25-31, ..., 393-399
    EXPECT_GT(w.profile.alternate_s[0], 0.0);
    EXPECT_GT(w.profile.alternate_s[1], 0.0);
    EXPECT_EQ(w.params.threads, c.threads);
    EXPECT_EQ(w.params.row_scatter, 0);
    EXPECT_EQ(w.params.bond_block, 0);
    EXPECT_EQ(w.params.prefetch, 0);
    const nlohmann::json j = alternation_json(w.params.alternate, w.profile);
    EXPECT_EQ(j["knob"], knob_name(c.knob));
    EXPECT_EQ(j["passes"], nlohmann::json::array({175, 175}));
    ASSERT_TRUE(j["ratio"].is_number());
    EXPECT_NEAR(j["ratio"].get<double>(),
                (w.profile.alternate_s[1] / 175.0) / (w.profile.alternate_s[0] / 175.0), 1e-12);
  }
  // With no timed pass on a side there is no ratio to give.
  StepProfile none;
  none.alternate_passes[0] = 3;
  none.alternate_s[0] = 1.0;
  EXPECT_TRUE(alternation_json(PassAlternation{}, none)["ratio"].is_null());
}

// With the threads switched, a step's particle passes (the drift and the end-of-step pass) take
// the threads of its contact pass, so that the one-thread side is a whole one-thread step (with
// the drift on two threads, its contact pass read half the particles from the other core's cache,
// 1.2-1.5x a plain one-thread pass on the paper bench). Without an alternation they take the run's.
TEST(PassAlternation, TheThreadsKnobSwitchesTheWholeStep) {
  if (!threads_available()) GTEST_SKIP() << "built without SHPB_THREADS";
  PassAlternation alternate;
  alternate.knob = PassAlternation::Knob::threads;
  alternate.values[0] = 2;
  alternate.values[1] = 1;
  World w = breaking_run(true, 2, 0, 0, 0, true, nullptr, alternate);
  // 401 contact passes so far (calls 0-400), of which 350 timed: every 8th follows a switch.
  ASSERT_EQ(w.profile.alternate_passes[0] + w.profile.alternate_passes[1], 350);
  for (std::int64_t call = 401; call < 421; ++call) {
    const int side = alternate.values[(call / 8) % 2];
    EXPECT_EQ(w.particle_threads(false), side) << "the drift before contact pass " << call;
    w.step();
    EXPECT_EQ(w.particle_threads(true), side) << "the end-of-step pass after contact pass " << call;
    EXPECT_EQ(w.params.threads, 2);
  }
  w.params.alternate = PassAlternation{};
  EXPECT_EQ(w.particle_threads(false), 2);
  EXPECT_EQ(w.particle_threads(true), 2);
}

// The rate certificate's exponential (contact_law.hpp exp_lower_bound): below std::exp over the
// whole range of exponents, and within 1e-10 relative of it, ten times inside the 1e-9 margin that
// makes its verdicts certain.
TEST(RateCertificate, ExpLowerBoundIsBelowExpAndWithin1e10) {
  double worst = 0.0;
  for (int i = 0; i <= 400000; ++i) {
    const double x = ContactLaw::kMaxExponent * i / 400000.0;
    const double exact = std::exp(x), bound = detail::exp_lower_bound(x);
    ASSERT_LT(bound, exact) << "x = " << x;
    worst = std::max(worst, std::abs(bound / (1.0 - detail::kExpMargin) / exact - 1.0));
  }
  EXPECT_LT(worst, 1e-10);
}

// surely_holds against the exact strength test on states drawn around the strengths (forces up to
// 3x the static strengths, exponents 0-45 so that clipping is crossed, 1 in 8 states within 1e-8 of
// the exact rate strength): it never says "holds" where the exact test breaks, it counts the clipped
// exponents the exact test would count, and it does hold most bonds that hold by more than 1e-6.
TEST(RateCertificate, NeverHoldsABondTheExactTestBreaks) {
  const ContactLaw law{10.4e6, 3.82e6, 0.9, 4.1, 0.5, 40.0, 60.0};
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  long held = 0, clear = 0, wrong = 0, clip_mismatch = 0;
  for (int i = 0; i < 400000; ++i) {
    const double speed_n = (u(rng) - 0.5) * 2.0 * 45.0 / law.beta_n_s_per_m,
                 speed_t = u(rng) * 45.0 / law.beta_s_s_per_m;
    double fn = -3.0 * law.nb * u(rng), fs = 3.0 * law.sb * u(rng);
    if (i % 8 == 0) {  // at the exact rate strength, to within 1e-8
      fn = -law.nb * std::exp(std::min(law.beta_n_s_per_m * std::abs(speed_n), ContactLaw::kMaxExponent)) *
           (1.0 + 1e-8 * (2.0 * u(rng) - 1.0));
      fs = law.sb * std::exp(std::min(law.beta_s_s_per_m * speed_t, ContactLaw::kMaxExponent)) *
           (1.0 + 1e-8 * (2.0 * u(rng) - 1.0));
    }
    bool clipped_exact = false, clipped = false;
    const BreakMode exact =
        LinearBond::strength_test(law, fn, fs * fs, speed_n, Vec3(speed_t, 0.0, 0.0), nullptr, clipped_exact);
    const bool holds = detail::surely_holds(law, fn, fs * fs, speed_n, speed_t, clipped);
    if (holds && exact != BreakMode::none) ++wrong;
    if (holds && clipped != clipped_exact) ++clip_mismatch;
    held += holds;
    const bool margin =
        -fn < law.nb * std::exp(std::min(law.beta_n_s_per_m * std::abs(speed_n), 40.0)) * (1.0 - 1e-6) &&
        fs < law.sb * std::exp(std::min(law.beta_s_s_per_m * speed_t, 40.0)) * (1.0 - 1e-6);
    if (margin && !holds) ++clear;
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(clip_mismatch, 0);
  EXPECT_GT(held, 100000);
  EXPECT_EQ(clear, 0) << "a bond that holds by 1e-6 is certified";
}

// At beta' = 1e9 nearly every exponent is clipped: the certificate's count of them and its
// trajectory are the full law's.
TEST(RateCertificate, ExtremeRateCountsTheClippedExponentsLikeTheFullLaw) {
  auto run = [](bool fast) {
    ContactLaw law = table2_law();
    law.beta_n_s_per_m = law.beta_s_s_per_m = 1e9 / kCs;
    World w = specimen(law);
    w.params.fast_bonds = fast;
    shake(w, 30.0, 11);
    start_with_step(w, 0.8);
    for (int s = 0; s < 300; ++s) w.step();
    return w;
  };
  const World full = run(false), fast = run(true);
  ASSERT_GT(full.exponent_bounded, 1000);
  EXPECT_GT(fast.rate_held, 1000);
  EXPECT_EQ(fast.exponent_bounded, full.exponent_bounded);
  EXPECT_EQ(fast.broken_tension + fast.broken_shear, full.broken_tension + full.broken_shear);
  EXPECT_EQ(fast.state_hash(), full.state_hash());
}

// The kernel writes into one fixed-size scratch record: a full record's bonds take one entry each,
// and a range of more bonds than the record holds is refused with both counts, not written past it.
TEST(BondFastPath, TheKernelTakesAtMostOneScratchRecordOfBonds) {
  World w = specimen(ContactLaw{10.4e6, 3.82e6, 0.9, 4.1, 0.5, 40.0, 40.0});
  start_with_step(w, 0.8);
  constexpr std::size_t kFull = BondScratch::kEntries;
  ASSERT_GT(w.bonds.size(), kFull);
  std::size_t intact = 0;
  for (std::size_t b = 0; b < kFull; ++b) intact += w.bonds[b].h.bonded ? 1 : 0;
  ASSERT_EQ(intact, kFull) << "a fresh specimen: every bond intact";
  auto scratch = std::make_unique<BondScratch>();
  EXPECT_EQ(intact_bond_forces(w.params.law, w.particles, w.bonds.data(), 0, kFull, nullptr, w.params.dt, true, true,
                               true, *scratch),
            kFull);
  EXPECT_EQ(scratch->bond[kFull - 1], static_cast<std::int32_t>(kFull - 1));
  try {
    intact_bond_forces(w.params.law, w.particles, w.bonds.data(), 0, kFull + 1, nullptr, w.params.dt, true, false,
                       false, *scratch);
    ADD_FAILURE() << "a range of " << kFull + 1 << " bonds was accepted";
  } catch (const std::logic_error& e) {
    const std::string expected = std::to_string(kFull + 1) + " bonds for a scratch block of " + std::to_string(kFull);
    EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
  }
}

// The kernel copies the bonds' fields eight records at a time, squeezing out the broken ones (the
// last few records one by one), and the particles' rows eight entries at a time. Over a range that starts and
// ends off a multiple of eight, with broken bonds at every lane position of the eight (and a run of
// eight broken ones), its entries are the intact bonds' fields and their particles' values, bit for
// bit, in bond order; the same range named in a list (a stale one, broken bonds included) gives the
// same entries and the same forces.
TEST(BondFastPath, TheBlockCopyOfRecordsAndRowsGivesTheIntactBondsEntries) {
  World w = specimen(ContactLaw{10.4e6, 3.82e6, 0.9, 4.1, 0.5, 40.0, 40.0});
  shake(w, 30.0, 7);
  start_with_step(w, 0.8);
  for (int s = 0; s < 20; ++s) w.step();
  const std::size_t begin = 5, end = 5 + 123;
  ASSERT_GT(w.bonds.size(), end);
  std::vector<std::int32_t> list, intact;
  for (std::size_t b = begin; b < end; ++b) {
    const bool broken = b % 9 == 4 || b % 13 == 0 || (b >= 40 && b < 48);
    if (broken) w.bonds[b].h.bonded = false;
    list.push_back(static_cast<std::int32_t>(b));
    if (w.bonds[b].h.bonded) intact.push_back(static_cast<std::int32_t>(b));
  }
  ASSERT_GT(intact.size(), 80u);
  ASSERT_LT(intact.size(), end - begin - 15);
  auto block = std::make_unique<BondScratch>(), listed = std::make_unique<BondScratch>();
  const std::size_t n = intact_bond_forces(w.params.law, w.particles, w.bonds.data(), begin, end, nullptr, w.params.dt,
                                           true, false, true, *block);
  const std::size_t m = intact_bond_forces(w.params.law, w.particles, w.bonds.data(), 0, list.size(), list.data(),
                                           w.params.dt, true, false, true, *listed);
  ASSERT_EQ(n, intact.size());
  ASSERT_EQ(m, intact.size());
  const auto bits = [](double x) {
    std::uint64_t u = 0;
    std::memcpy(&u, &x, sizeof u);
    return u;
  };
  for (std::size_t k = 0; k < n; ++k) {
    const Contact& c = w.bonds[static_cast<std::size_t>(intact[k])];
    ASSERT_EQ(block->bond[k], intact[k]) << "entry " << k;
    ASSERT_EQ(listed->bond[k], intact[k]) << "entry " << k;
    EXPECT_EQ(block->index_i[k], c.i) << "entry " << k;
    EXPECT_EQ(block->index_j[k], c.j) << "entry " << k;
    EXPECT_EQ(bits(block->delta0[k]), bits(c.h.delta0)) << "entry " << k;
    EXPECT_EQ(block->simple[k], listed->simple[k]) << "entry " << k;
    EXPECT_EQ(bits(block->normal[k]), bits(listed->normal[k])) << "entry " << k;
    EXPECT_EQ(listed->index_i[k], c.i) << "entry " << k;
    EXPECT_EQ(listed->index_j[k], c.j) << "entry " << k;
    EXPECT_EQ(bits(listed->delta0[k]), bits(c.h.delta0)) << "entry " << k;
    for (int d = 0; d < 3; ++d) {
      for (const BondScratch* e : {block.get(), listed.get()}) {
        EXPECT_EQ(bits(e->x_i[d][k]), bits(w.particles.x[c.i][d])) << "entry " << k;
        EXPECT_EQ(bits(e->x_j[d][k]), bits(w.particles.x[c.j][d])) << "entry " << k;
        EXPECT_EQ(bits(e->v_i[d][k]), bits(w.particles.v[c.i][d])) << "entry " << k;
        EXPECT_EQ(bits(e->v_j[d][k]), bits(w.particles.v[c.j][d])) << "entry " << k;
        EXPECT_EQ(bits(e->w_i[d][k]), bits(w.particles.omega[c.i][d])) << "entry " << k;
        EXPECT_EQ(bits(e->w_j[d][k]), bits(w.particles.omega[c.j][d])) << "entry " << k;
      }
      EXPECT_EQ(bits(block->force[d][k]), bits(listed->force[d][k])) << "entry " << k << " component " << d;
      EXPECT_EQ(bits(block->shear[d][k]), bits(listed->shear[d][k])) << "entry " << k << " component " << d;
      EXPECT_EQ(bits(block->torque_i[d][k]), bits(listed->torque_i[d][k])) << "entry " << k;
      EXPECT_EQ(bits(block->torque_j[d][k]), bits(listed->torque_j[d][k])) << "entry " << k;
    }
  }
  double most = 0.0;
  for (std::size_t k = 0; k < n; ++k) most = std::max(most, std::abs(block->shear[0][k]));
  EXPECT_GT(most, 0.0) << "the bonds carry shear, so the copied shear force is exercised";
}

// Particle i's rows and radius reach the kernel's entries by one of two copies (copy_rows_i): for
// eight entries whose i's lie within five consecutive particles, permutes of those particles' rows;
// for any other eight (wider, or within eight particles of the arrays' end), transposes and a
// gather. Three lists of a shaken specimen's intact bonds take them: the first 120 (the i's advance
// a particle every few entries, so nearly every group is near), every 17th (each group spans far
// more than five particles: every group by the transposes) and the last 120 (whose last groups'
// i's are within eight particles of the end). Each entry's position, velocity, spin and radius of i are
// the particle's, bit for bit, and the forces are those of the same bonds evaluated in a list.
TEST(BondFastPath, ParticleIsRowsReachTheEntriesAlikeByPermutesAndByTransposes) {
  World w = specimen(ContactLaw{10.4e6, 3.82e6, 0.9, 4.1, 0.5, 40.0, 40.0});
  shake(w, 30.0, 9);
  start_with_step(w, 0.8);
  for (int s = 0; s < 5; ++s) w.step();
  const std::size_t nb = w.bonds.size(), np = w.particles.size();
  constexpr std::size_t kBlock = 120;  // entries: a block of bond indices over them, broken bonds included, fits the scratch
  ASSERT_GT(nb, 17 * kBlock);
  const auto bits = [](double x) {
    std::uint64_t u = 0;
    std::memcpy(&u, &x, sizeof u);
    return u;
  };
  // How many groups of eight entries have i's within five particles, for the test's own claims.
  const auto near_groups = [&](const BondScratch& e, std::size_t n) {
    std::size_t near = 0;
    for (std::size_t k = 0; k + 8 <= n; k += 8) {
      const auto lo = static_cast<std::size_t>(e.index_i[k]);
      bool all = lo + 8 <= np;
      for (std::size_t m = k; m < k + 8; ++m) all = all && static_cast<std::size_t>(e.index_i[m]) - lo < 5;
      near += all ? 1 : 0;
    }
    return near;
  };
  struct Case {
    const char* name;
    std::vector<std::int32_t> bonds;
  };
  enum Which : std::size_t { kFirst, kEvery17th, kLast };  // the cases' indices
  std::vector<Case> cases(3);
  cases[kFirst].name = "the first 120 intact bonds";
  cases[kEvery17th].name = "every 17th intact bond";
  cases[kLast].name = "the last 120 intact bonds";
  std::vector<std::int32_t> intact;
  for (std::size_t b = 0; b < nb; ++b)
    if (w.bonds[b].h.bonded) intact.push_back(static_cast<std::int32_t>(b));
  ASSERT_GT(intact.size(), 17 * kBlock);
  for (std::size_t k = 0; k < kBlock; ++k) {
    cases[kFirst].bonds.push_back(intact[k]);
    cases[kEvery17th].bonds.push_back(intact[17 * k]);
    cases[kLast].bonds.push_back(intact[intact.size() - kBlock + k]);
  }
  for (std::size_t which = kFirst; which <= kLast; ++which) {
    const Case& c = cases[which];
    SCOPED_TRACE(c.name);
    auto listed = std::make_unique<BondScratch>(), block = std::make_unique<BondScratch>();
    const std::size_t n = intact_bond_forces(w.params.law, w.particles, w.bonds.data(), 0, c.bonds.size(),
                                             c.bonds.data(), w.params.dt, true, false, false, *listed);
    ASSERT_EQ(n, kBlock);
    const std::size_t near = near_groups(*listed, n);
    if (which == kFirst) {
      EXPECT_GE(near, kBlock / 8 - 2);
    }
    if (which == kEvery17th) {
      EXPECT_EQ(near, 0u);
    }
    if (which == kLast) {
      EXPECT_GT(static_cast<std::size_t>(listed->index_i[n - 1]) + 8, np) << "the last group is near the end";
      EXPECT_LT(near, kBlock / 8);
      EXPECT_GT(near, 0u);
    }
    // The consecutive intact bonds also as a block of bond indices (its broken bonds take no entry):
    // the same entries and forces.
    const bool consecutive = which != kEvery17th;
    if (consecutive) {
      ASSERT_LE(static_cast<std::size_t>(c.bonds.back() - c.bonds.front()) + 1, BondScratch::kEntries);
      ASSERT_EQ(intact_bond_forces(w.params.law, w.particles, w.bonds.data(), c.bonds.front(), c.bonds.back() + 1,
                                   nullptr, w.params.dt, true, false, false, *block),
                n);
    }
    for (std::size_t k = 0; k < n; ++k) {
      const Contact& b = w.bonds[static_cast<std::size_t>(c.bonds[k])];
      ASSERT_EQ(listed->index_i[k], b.i) << "entry " << k;
      EXPECT_EQ(bits(listed->r_i[k]), bits(w.particles.radius[b.i])) << "entry " << k;
      for (int d = 0; d < 3; ++d) {
        EXPECT_EQ(bits(listed->x_i[d][k]), bits(w.particles.x[b.i][d])) << "entry " << k << " component " << d;
        EXPECT_EQ(bits(listed->v_i[d][k]), bits(w.particles.v[b.i][d])) << "entry " << k << " component " << d;
        EXPECT_EQ(bits(listed->w_i[d][k]), bits(w.particles.omega[b.i][d])) << "entry " << k << " component " << d;
        if (consecutive) {
          EXPECT_EQ(bits(block->x_i[d][k]), bits(listed->x_i[d][k])) << "entry " << k;
          EXPECT_EQ(bits(block->force[d][k]), bits(listed->force[d][k])) << "entry " << k;
          EXPECT_EQ(bits(block->torque_i[d][k]), bits(listed->torque_i[d][k])) << "entry " << k;
        }
      }
    }
  }
}

// The rate certificate's copy of its pending bonds' law state to columns (copy_state_columns): with
// AVX-512 eight bonds' rows are transposed in registers, four components at a time, and a remainder
// of bonds, or a width that is not a multiple of 4, is copied one value at a time. Each column
// value is checked against the state it came from, bit for bit, for pending lists that repeat an
// entry (the certificate pads its list with copies of the last entry) and skip others, and nothing
// past the columns is written. The transposes run only in a build with AVX-512 F, VL and DQ (the
// default native build on this project's machines); elsewhere the test checks the scalar copy.
TEST(BondFastPath, TheCertificatesCopyOfTheLawStateGivesEachPendingBondsComponents) {
  auto scratch = std::make_unique<BondScratch>();
  constexpr std::size_t kBonds = 300;
  for (std::size_t k = 0; k < BondScratch::kEntries; ++k)
    scratch->bond[k] = static_cast<std::int32_t>((k * 37 + 11) % kBonds);  // entries name scattered bonds
  for (const std::size_t width : {std::size_t{8}, std::size_t{4}, std::size_t{3}}) {
    std::vector<double> state(kBonds * width);
    for (std::size_t i = 0; i < state.size(); ++i) state[i] = std::ldexp(static_cast<double>(i) + 0.25, -7) - 3.0;
    for (const std::size_t count : {std::size_t{8}, std::size_t{24}, std::size_t{13}}) {
      std::vector<std::int32_t> pending(count);
      for (std::size_t t = 0; t < count; ++t)
        pending[t] = static_cast<std::int32_t>(t + 4 < count ? (t * 5 + 2) % BondScratch::kEntries : 9);
      std::vector<double> out(width * count + 8, std::nan(""));  // 8 past the end must stay untouched
      copy_state_columns(state.data(), width, *scratch, pending.data(), count, out.data());
      for (std::size_t e = width * count; e < out.size(); ++e)
        ASSERT_TRUE(std::isnan(out[e])) << "width " << width << ", count " << count << ": wrote past the end";
      for (std::size_t t = 0; t < count; ++t)
        for (std::size_t c = 0; c < width; ++c) {
          const std::size_t bond = static_cast<std::size_t>(scratch->bond[pending[t]]);
          ASSERT_EQ(out[c * count + t], state[bond * width + c])
              << "width " << width << ", count " << count << ", entry " << t << ", component " << c;
        }
    }
  }
}

// Broken bonds whose gap exceeds the Verlet skin are skipped until the next neighbour build
// (World::update_neighbours): a specimen shattered at tens of m/s has many, and its trajectory is the
// full law's, which evaluates every bond every step.
TEST(BondFastPath, DormantBrokenBondsAreSkippedWithoutChangingTheTrajectory) {
  auto run = [](bool fast) {
    World w = specimen(table2_law());
    w.params.fast_bonds = fast;
    shake(w, 30.0, 11);
    start_with_step(w, 0.8);
    std::size_t most = 0;
    for (int s = 0; s < 1500; ++s) {
      w.step();
      most = std::max(most, w.dormant_bonds());
    }
    return std::make_pair(std::move(w), most);
  };
  const auto [full, full_most] = run(false);
  const auto [fast, fast_most] = run(true);
  ASSERT_GT(full.broken_tension + full.broken_shear, static_cast<std::int64_t>(full.bonds.size() / 2));
  EXPECT_GT(fast_most, full.bonds.size() / 10) << "a tenth of the bonds dormant at some step";
  EXPECT_GT(fast.listed_passes, 1000) << "the kernel read the intact list";
  EXPECT_EQ(full.listed_passes, 0);
  EXPECT_EQ(fast.state_hash(), full.state_hash());
  EXPECT_EQ(fast.energy.friction, full.energy.friction);
  EXPECT_EQ(fast.energy.released, full.energy.released);
}

// Once a thirty-second of the bonds are broken, the kernel reads a list of the intact bonds
// (World::intact_list) instead of passing over the broken ones. The list is a hint: an intact bond
// it lacks goes through the full law, whose numbers are the kernel's. Here every bond is made whole
// again behind the list's back (the same count, so nothing remakes the list), and the run still
// follows the full law's trajectory; the list is made anew once the scatter has found its gaps.
TEST(BondFastPath, AnIntactBondMissingFromTheIntactListTakesTheFullLaw) {
  auto run = [](bool fast) {
    World w = specimen(ContactLaw{10.4e6, 3.82e6, 0.9, 4.1, 0.5, 40.0, 40.0});
    w.params.fast_bonds = fast;
    const std::vector<Contact> whole = w.bonds;
    shake(w, 0.25, 11);
    start_with_step(w, 0.8);
    for (int s = 0; s < 400; ++s) w.step();
    const std::int64_t listed = w.listed_passes, builds = w.intact_list_builds;
    const std::int64_t broken = w.broken_tension + w.broken_shear;
    w.bonds = whole;
    for (int s = 0; s < 300; ++s) w.step();
    return std::make_tuple(std::move(w), listed, builds, broken);
  };
  const auto [full, full_listed, full_builds, full_broken] = run(false);
  const auto [fast, listed, builds, broken] = run(true);
  ASSERT_GT(broken * 32, static_cast<std::int64_t>(fast.bonds.size())) << "the list was in use before the repair";
  EXPECT_GT(listed, 100);
  EXPECT_EQ(builds, 1);
  EXPECT_EQ(fast.intact_list_builds, 2) << "made again after the repair, once";
  EXPECT_EQ(fast.listed_passes, listed + 300);
  EXPECT_EQ(full.listed_passes, 0);
  EXPECT_EQ(fast.broken_tension + fast.broken_shear, full.broken_tension + full.broken_shear);
  EXPECT_GT(fast.broken_tension + fast.broken_shear, broken) << "the repaired bonds break again";
  EXPECT_EQ(fast.state_hash(), full.state_hash());
  EXPECT_EQ(fast.energy.released, full.energy.released);
}

// The contact pass's prefetch plan (bond_kernel.hpp BondFrontPrefetch): each block's front is one
// past the largest j of the bonds up to its end, plus the margin, and a new bond list is planned
// again; a cursor asks for each block's front from where it stands, whatever block its pass begins
// at (the intact list's blocks name the block of their last bond) and from a segment's first
// particle; specimens below kMinParticles get no plan. Hints only: no value depends on them, and the
// trajectory tests above (small specimens) do not reach them; whole runs at the paper's resolution
// give every result the same to the bit with and without (docs/performance.md).
TEST(BondFrontPrefetch, EachBlocksFrontIsTheLargestJSoFarPlusTheMarginAndACursorAsksUpToIt) {
  constexpr std::size_t kBlock = 4, kAhead = BondFrontPrefetch::kParticlesAhead;
  Particles p;
  for (std::size_t i = 0; i < BondFrontPrefetch::kMinParticles + 100; ++i) p.add(Vec3::Zero(), 1e-3, 2700.0);
  auto bond = [](std::int32_t i, std::int32_t j) {
    Contact c;
    c.i = i;
    c.j = j;
    return c;
  };
  // Sorted by (i, j); block 1's largest j (900) is below block 0's (1000).
  std::vector<Contact> bonds = {bond(0, 5), bond(0, 1000), bond(1, 7), bond(2, 3),   bond(3, 900),
                                bond(4, 6), bond(5, 8),    bond(6, 9), bond(7, 2000)};
  BondFrontPrefetch plan;
  ASSERT_TRUE(plan.plan(p, bonds.data(), bonds.size(), kBlock));
  EXPECT_EQ(plan.front(0), 1001 + kAhead);
  EXPECT_EQ(plan.front(1), 1001 + kAhead);
  EXPECT_EQ(plan.front(2), 2001 + kAhead);
  EXPECT_EQ(plan.front(3), 0u);
  BondFrontPrefetch::Cursor pass;
  plan.ask(p, 0, pass);
  EXPECT_EQ(pass.fetched, 1001 + kAhead);
  plan.ask(p, 1, pass);
  EXPECT_EQ(pass.fetched, 1001 + kAhead) << "block 1 reaches no further";
  plan.ask(p, 2, pass);
  EXPECT_EQ(pass.fetched, 2001 + kAhead);
  plan.ask(p, 3, pass);
  EXPECT_EQ(pass.fetched, 2001 + kAhead) << "past the last block: nothing";
  // A pass that begins at block 2 (a later segment's, or the intact list's first block ending there).
  BondFrontPrefetch::Cursor later;
  plan.ask(p, 2, later);
  EXPECT_EQ(later.fetched, 2001 + kAhead);
  // A segment that begins at particle 1,500 (the threaded pass) asks from there.
  BondFrontPrefetch::Cursor segment{1500, 1800};
  plan.ask(p, 1, segment);
  EXPECT_EQ(segment.fetched, 1500u) << "block 1's front is below the segment's first particle";
  plan.ask(p, 2, segment);
  EXPECT_EQ(segment.fetched, 2001 + kAhead);
  bonds.pop_back();  // another list: planned again
  ASSERT_TRUE(plan.plan(p, bonds.data(), bonds.size(), kBlock));
  EXPECT_EQ(plan.front(1), 1001 + kAhead);
  EXPECT_EQ(plan.front(2), 0u);
  // The plan may reach past the last particle; a cursor asks for lines up to the last one only.
  bonds = {bond(0, static_cast<std::int32_t>(p.size() - 1))};
  ASSERT_TRUE(plan.plan(p, bonds.data(), bonds.size(), kBlock));
  EXPECT_EQ(plan.front(0), p.size() + kAhead);
  BondFrontPrefetch::Cursor last;
  plan.ask(p, 0, last);
  EXPECT_EQ(last.fetched, p.size());
  // A small specimen: no plan at all.
  Particles small;
  for (int i = 0; i < 100; ++i) small.add(Vec3::Zero(), 1e-3, 2700.0);
  BondFrontPrefetch none;
  EXPECT_FALSE(none.plan(small, bonds.data(), bonds.size(), kBlock));
  EXPECT_EQ(none.front(0), 0u);
}

// The fast path's block size (WorldParams::bond_block; by default half the scratch record from
// kHalfBlockMinBonds bonds, the whole record below, which this specimen is): blocks of 64,
// of 40 (not a multiple of the copies' eight) and of 8 bonds give the state of the whole record's
// blocks to the bit, breaks, rate holds and the intact list's passes included, at one thread and,
// cut into 7 segments, at two.
TEST(BondFastPath, TheBlockSizeChangesNoBit) {
  const World whole = breaking_run(true, 1);
  ASSERT_LT(whole.bonds.size(), kHalfBlockMinBonds);
  EXPECT_EQ(bond_block_size(whole.bonds.size(), 0), BondScratch::kEntries);
  EXPECT_EQ(bond_block_size(kHalfBlockMinBonds, 0), BondScratch::kEntries / 2);
  EXPECT_EQ(bond_block_size(10, 500), BondScratch::kEntries);
  EXPECT_EQ(bond_block_size(10, 3), 8u);
  ASSERT_GT(whole.broken_tension + whole.broken_shear, 20);
  ASSERT_GT(whole.listed_passes, 0);
  ASSERT_GT(whole.rate_held, 0);
  std::vector<std::pair<int, int>> cases = {{64, 1}, {40, 1}, {8, 1}};
  if (threads_available()) cases.push_back({40, 2});
  for (const auto& [block, threads] : cases) {
    SCOPED_TRACE(testing::Message() << "blocks of " << block << " bonds, " << threads << " threads");
    expect_same_breaking_run(breaking_run(true, threads, threads > 1 ? 7 : 0, block), whole);
  }
}

// The scatter of blocks of all-simple bonds by rows in registers (scatter_simple_block): each bond's
// shear force, forces and torques as the scatter's loop applies them, so runs with it on every such
// block and with it off reach the same state to the bit through breakage (the paper's law, whose
// rate term the certificate holds), at one thread, in segments on two threads (j's sums only within
// a segment) and without rotation. A wrong row (a permute index), a component left out or j's sum
// past its segment each fail it. This specimen is below kRowScatterMinBonds: by default it is off.
// A law whose state advances (the default filtered law at beta' > 0) keeps the loop.
TEST(BondFastPath, TheScatterByRowsChangesNoBit) {
  if (!row_scatter_built()) GTEST_SKIP() << "a build without AVX-512 has only the loop";
  const World loop = breaking_run(true, 1, 0, 0, -1);
  ASSERT_GT(loop.broken_tension + loop.broken_shear, 20);
  ASSERT_GT(loop.rate_held, 0);
  EXPECT_EQ(loop.row_blocks, 0);
  EXPECT_LT(loop.bonds.size(), kRowScatterMinBonds);
  EXPECT_EQ(breaking_run(true, 1).row_blocks, 0) << "off below kRowScatterMinBonds bonds";
  const World rows = breaking_run(true, 1, 0, 0, 1);
  // 240 blocks: the all-simple blocks of the steps before the breaks begin.
  EXPECT_GT(rows.row_blocks, 200);
  expect_same_breaking_run(rows, loop);
  // Blocks of 40 bonds: groups of eight that end part-way through the scratch's columns.
  expect_same_breaking_run(breaking_run(true, 1, 0, 40, 1), loop);
  if (threads_available()) {
    const World two = breaking_run(true, 2, 7, 0, 1);
    EXPECT_GT(two.row_blocks, 200);
    expect_same_breaking_run(two, loop);
  }
  const World still = breaking_run(true, 1, 0, 0, -1, false), still_rows = breaking_run(true, 1, 0, 0, 1, false);
  ASSERT_GT(still_rows.row_blocks, 200);
  expect_same_breaking_run(still_rows, still);
  const World filtered = breaking_run(true, 1, 0, 0, 1, true, &default_law());
  ASSERT_GT(filtered.rate_held, 0);
  EXPECT_EQ(filtered.row_blocks, 0);
  expect_same_breaking_run(filtered, breaking_run(true, 1, 0, 0, -1, true, &default_law()));
}

// The threads (SHPB_THREADS): each segment of particles sums its own forces in the serial loop's order, so a
// run on two or three threads, cut into any number of segments, is bit-identical to a run on one,
// breaks, events and the ledger's sums included.
TEST(Threads, TwoThreadsGiveTheStateOfOne) {
  if (!threads_available()) GTEST_SKIP() << "built without SHPB_THREADS";
  const World one = breaking_run(true, 1);
  ASSERT_GT(one.broken_tension + one.broken_shear, 20);
  ASSERT_GT(one.rate_held, 0);
  ASSERT_GT(one.listed_passes, 0) << "the segments' blocks of the intact list are compared too";
  for (const auto& [threads, segments] : {std::pair{2, 0}, std::pair{2, 7}, std::pair{3, 5}, std::pair{2, 31}}) {
    const World two = breaking_run(true, threads, segments);
    SCOPED_TRACE(testing::Message() << threads << " threads, " << segments << " segments");
    expect_same_breaking_run(two, one);
    EXPECT_EQ(two.energy.friction, one.energy.friction);
    ASSERT_EQ(two.events.size(), one.events.size());
    for (std::size_t e = 0; e < one.events.size(); ++e) {
      EXPECT_EQ(two.events[e].bond, one.events[e].bond);
      EXPECT_EQ(two.events[e].time, one.events[e].time);
    }
  }
}

// The threaded pass's plan (PassSegments). In the border phase each task reads its border on
// copies while the other tasks run their own bonds before their splits, so none of those may be
// in a later border: each segment's split is its first bond that a later border reads (the last
// segment's leaves it as many bonds after the phase as the others keep on average), and at two
// segments most of the bonds run in that phase. The cut gives the segments equal work, a border
// bond counted as kBorderCost own bonds, to within the bonds of one particle and 5 % (the borders
// move with the cut, and the cut uses the borders of the plan before). A split past a bond that a
// later border reads fails it.
TEST(Threads, TheBorderPhaseRunsNoBondThatALaterBorderReads) {
  if (!threads_available()) GTEST_SKIP() << "built without SHPB_THREADS";
  for (const int segments : {2, 3, 7}) {
    SCOPED_TRACE(testing::Message() << segments << " segments");
    const World w = breaking_run(true, 2, segments);
    const PassSegments& g = w.pass_segments();
    ASSERT_TRUE(g.usable);
    const std::size_t segs = g.work.size();
    ASSERT_EQ(segs, static_cast<std::size_t>(segments));
    ASSERT_EQ(g.bond_split.size(), segs);
    auto owner = [&](std::size_t k) {
      return static_cast<std::size_t>(std::upper_bound(g.bond_begin.begin(), g.bond_begin.end(), k) -
                                      g.bond_begin.begin()) -
             1;
    };
    std::vector<std::size_t> first_read(g.bond_begin.begin() + 1, g.bond_begin.end());
    for (std::size_t s = 1; s < segs; ++s)
      for (const std::int32_t k : g.bond_border[s]) {
        const std::size_t o = owner(static_cast<std::size_t>(k));
        ASSERT_LT(o, s);
        first_read[o] = std::min(first_read[o], static_cast<std::size_t>(k));
      }
    std::size_t in_phase = 0, after = 0;
    for (std::size_t s = 0; s < segs; ++s) {
      EXPECT_LE(g.bond_begin[s], g.bond_split[s]);
      EXPECT_LE(g.bond_split[s], g.bond_begin[s + 1]);
      in_phase += g.bond_split[s] - g.bond_begin[s];
      if (s + 1 < segs) {
        EXPECT_EQ(g.bond_split[s], first_read[s]);
        after += g.bond_begin[s + 1] - g.bond_split[s];
      }
    }
    EXPECT_EQ(g.bond_begin[segs] - g.bond_split[segs - 1], after / (segs - 1));
    // At 2 segments 70 % of this small specimen's bonds (at 7 the borders reach across most of each
    // segment); at the paper's size the phase takes about 88 % of the pass.
    if (segments == 2) {
      EXPECT_GT(in_phase, w.bonds.size() * 6 / 10);
    }
    std::size_t per_particle = 0;  // the most bonds with one particle as i: a cut's step
    for (std::size_t k = 0, run = 0; k < w.bonds.size(); ++k) {
      run = k > 0 && w.bonds[k].i == w.bonds[k - 1].i ? run + 1 : 1;
      per_particle = std::max(per_particle, run);
    }
    std::vector<double> work(segs);
    double mean = 0.0;
    for (std::size_t s = 0; s < segs; ++s) {
      work[s] = static_cast<double>(g.bond_begin[s + 1] - g.bond_begin[s]) +
                PassSegments::kBorderCost * static_cast<double>(g.bond_border[s].size());
      mean += work[s] / static_cast<double>(segs);
    }
    for (std::size_t s = 0; s < segs; ++s) {
      EXPECT_NEAR(work[s], mean, static_cast<double>(per_particle) + 0.05 * mean);
    }
  }
}

// The threaded pass's pool: every task of every run exactly once, on workers in range, run after
// run (a helper that wakes late must not take a task of the next run or run one twice), including
// more workers than this machine has cores.
TEST(TaskPool, EveryTaskOnceEveryRun) {
  for (int workers : {1, 2, 5}) {
    TaskPool pool(workers);
    EXPECT_EQ(pool.workers(), workers);
    std::vector<std::atomic<int>> hits(64);
    std::atomic<int> bad_worker{0};
    for (int run = 0; run < 300; ++run) {
      const std::size_t count = 1 + static_cast<std::size_t>(run % 64);
      for (auto& h : hits) h.store(0);
      pool.run(count, [&](std::size_t k, int w) {
        hits[k].fetch_add(1);
        if (w < 0 || w >= workers) bad_worker.fetch_add(1);
      });
      for (std::size_t k = 0; k < hits.size(); ++k) ASSERT_EQ(hits[k].load(), k < count ? 1 : 0) << run << " " << k;
    }
    EXPECT_EQ(bad_worker.load(), 0);
    // A task that throws: the others still run, the caller gets the exception, the pool goes on.
    std::atomic<int> ran{0};
    EXPECT_THROW(pool.run(8,
                          [&](std::size_t k, int) {
                            ran.fetch_add(1);
                            if (k == 5) throw std::runtime_error("task 5");
                          }),
                 std::runtime_error);
    EXPECT_EQ(ran.load(), 8);
    ran.store(0);
    pool.run(3, [&](std::size_t, int) { ran.fetch_add(1); });
    EXPECT_EQ(ran.load(), 3);
  }
}

// Each worker takes its own tasks first (task k belongs to worker k % workers): two tasks that
// each wait for the other to start run on workers 0 and 1, run after run. The caller, stuck in
// task 0 until task 1 starts, cannot take task 1, so the helper's claim is the only way on.
TEST(TaskPool, EachWorkerTakesItsOwnTaskFirst) {
  TaskPool pool(2);
  for (int run = 0; run < 50; ++run) {
    std::atomic<int> started{0};
    std::atomic<bool> timed_out{false};
    int on[2] = {-1, -1};
    pool.run(2, [&](std::size_t k, int worker) {
      on[k] = worker;
      started.fetch_add(1);
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
      while (started.load() < 2)
        if (std::chrono::steady_clock::now() > deadline) {
          timed_out = true;
          return;
        }
    });
    ASSERT_FALSE(timed_out.load()) << "run " << run;
    EXPECT_EQ(on[0], 0) << "run " << run;
    EXPECT_EQ(on[1], 1) << "run " << run;
  }
}

// A wall's near list (WallReach) visits only the particles that can touch it, and gives the full
// loop's numbers bit for bit: forces, torques, shear histories, the slip lost, the wall's force and
// work. Here a frictional wall advances into a column of moving spheres for several skins, the
// spheres' neighbour epoch advancing whenever one has moved past skin / 2 (VerletTracker's rule),
// so the list is made again for both reasons.
TEST(PlaneWallNearList, VisitsTheNearParticlesOnlyAndGivesTheFullLoopsNumbers) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Particles full;
  for (int i = 0; i < 2000; ++i)
    full.add(Vec3(5e-3 * u(rng), 5e-3 * u(rng), 5e-3 + 5e-3 * u(rng)), 2e-4 * (1.2 + 0.2 * u(rng)), 2700.0);
  for (std::size_t i = 0; i < full.size(); ++i) {
    full.v[i] = Vec3(u(rng), u(rng), u(rng));
    full.omega[i] = 1e3 * Vec3(u(rng), u(rng), u(rng));
  }
  Particles listed = full;
  PlaneWall w_full;
  w_full.point = Vec3(0, 0, -1e-4);
  w_full.normal = Vec3::UnitZ();
  w_full.velocity = Vec3(0, 0, 2.0);
  w_full.kn = 1e6;
  w_full.ks = 4e5;
  w_full.mu = 0.5;
  PlaneWall w_listed = w_full;
  const double dt = 2e-7, skin = 4e-5;
  std::vector<Vec3> built = full.x;
  WallReach reach{1, skin};
  int remade = 0;
  std::size_t smallest = full.size();
  std::int64_t last_builds = -1;
  double last_offset = 0;
  for (int step = 0; step < 600; ++step) {
    for (Particles* p : {&full, &listed}) {
      for (std::size_t i = 0; i < p->size(); ++i) {
        p->x[i] += dt * p->v[i];
        p->f[i].setZero();
        p->torque[i].setZero();
      }
    }
    w_full.point += dt * w_full.velocity;
    w_listed.point += dt * w_listed.velocity;
    bool moved = false;
    for (std::size_t i = 0; i < full.size(); ++i) moved |= (full.x[i] - built[i]).squaredNorm() > 0.25 * skin * skin;
    if (moved) {
      built = full.x;
      ++reach.builds;
    }
    const double lost_full = apply_plane_wall(w_full, full, dt, true);
    const double lost_listed = apply_plane_wall(w_listed, listed, dt, true, &reach);
    ASSERT_EQ(lost_listed, lost_full) << "step " << step;
    if (w_listed.near_builds != last_builds || w_listed.near_offset != last_offset) ++remade;
    last_builds = w_listed.near_builds;
    last_offset = w_listed.near_offset;
    smallest = std::min(smallest, w_listed.near.size());
    ASSERT_EQ(w_listed.force, w_full.force) << "step " << step;
    ASSERT_EQ(w_listed.work, w_full.work) << "step " << step;
    ASSERT_EQ(w_listed.touching, w_full.touching) << "step " << step;
    for (std::size_t i = 0; i < full.size(); ++i) {
      ASSERT_EQ(listed.f[i], full.f[i]) << "step " << step << " particle " << i;
      ASSERT_EQ(listed.torque[i], full.torque[i]) << "step " << step << " particle " << i;
      ASSERT_EQ(w_listed.shear[i], w_full.shear[i]) << "step " << step << " particle " << i;
    }
  }
  EXPECT_GT(w_full.touching, 20);        // the wall is pressing into the column
  EXPECT_LT(smallest, full.size() / 5);  // and visits a small part of it
  EXPECT_GE(remade, 5);                  // remade for the epochs and the wall's advance
  EXPECT_LT(remade, 300);                // but not every step
}
