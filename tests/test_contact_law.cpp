// Closed-form tests of the contact bond law (contact_law.hpp) and of two-particle dynamics: head-on
// collision time and restitution, bond breakage at nb, nb exp(beta_n V), sb, sb exp(beta_s V),
// Coulomb sliding after breakage, spin and angular momentum conservation.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "solver/dem/world.hpp"

using namespace shpb::solver;

namespace {

constexpr double kRadius = 1e-3, kDensity = 2700.0, kKn = 1e6, kKs = 4e5;

World pair_world(double gap, double dt) {
  World w;
  w.particles.add(Vec3(0, 0, 0), kRadius, kDensity);
  w.particles.add(Vec3(2 * kRadius + gap, 0, 0), kRadius, kDensity);
  w.params.law = ContactLaw{kKn, kKs, 0.9, 4.1, 0.5, 0.0, 0.0};
  w.params.law_style = &paper_law();  // the paper's bond as written (Eqs. 12-13)
  w.params.dt = dt;
  w.params.skin = 0.1 * kRadius;
  return w;
}

// A bonded pair with both particles kinematically driven (infinite mass, prescribed velocity).
World driven_bond(const ContactLaw& law, const Vec3& v_j, double dt) {
  World w = pair_world(0.0, dt);
  w.params.law = law;
  w.bond_touching_pairs(1e-9);
  for (std::size_t i = 0; i < 2; ++i) {
    w.particles.inv_mass[i] = 0.0;
    w.particles.inv_inertia[i] = 0.0;
  }
  w.particles.v[1] = v_j;
  w.start();
  return w;
}

// Runs until the bond breaks; returns the break time.
double break_time(World& w, std::int64_t max_steps) {
  for (std::int64_t s = 0; s < max_steps; ++s) {
    w.step();
    if (!w.events.empty()) return w.events.front().time;
  }
  return -1.0;
}

}  // namespace

TEST(HeadOnCollision, DurationAndSpeedMatchClosedForm) {
  const double m = kDensity * 4.0 / 3.0 * std::numbers::pi * std::pow(kRadius, 3);
  const double duration = std::numbers::pi * std::sqrt(0.5 * m / kKn);  // pi sqrt(m*/kn)
  const double dt = duration / 20000.0;
  World w = pair_world(1e-5, dt);
  const double v0 = 0.5;
  w.particles.v[0] = Vec3(v0, 0, 0);
  w.particles.v[1] = Vec3(-v0, 0, 0);
  w.start();
  double first = -1.0, last = -1.0;
  for (int s = 0; s < 200000 && (last < 0.0 || w.particles.v[0].x() > 0.0 || first < 0.0); ++s) {
    w.step();
    const bool touching = w.particles.f[0].norm() > 0.0;
    if (touching && first < 0.0) first = w.time;
    if (first > 0.0 && !touching && last < 0.0) last = w.time;
  }
  ASSERT_GT(first, 0.0);
  ASSERT_GT(last, first);
  EXPECT_NEAR(last - first, duration, 0.01 * duration);
  // Elastic, undamped: the speeds after equal those before.
  EXPECT_NEAR(-w.particles.v[0].x() / v0, 1.0, 1e-6);
  EXPECT_NEAR(w.particles.v[1].x() / v0, 1.0, 1e-6);
}

TEST(BondBreakage, TensionAtStaticStrength) {
  const double V = 0.01, dt = 1e-9;
  ContactLaw law{kKn, kKs, 0.9, 4.1, 0.5, 0.0, 0.0};
  World w = driven_bond(law, Vec3(V, 0, 0), dt);
  const double t = break_time(w, 10'000'000);
  ASSERT_GT(t, 0.0);
  EXPECT_EQ(w.events.front().mode, BreakMode::tension);
  // The tensile force kn V t at the break step is the first above nb: within one step's increment.
  const double increment = kKn * V * dt;
  EXPECT_GT(kKn * V * t, law.nb);
  EXPECT_LE(kKn * V * t, law.nb + increment * (1.0 + 1e-6));
  EXPECT_EQ(w.broken_tension, 1);
}

TEST(BondBreakage, TensionAtRateEnhancedStrength) {
  const double V = 0.02, dt = 1e-9;
  ContactLaw law{kKn, kKs, 0.9, 4.1, 0.5, 0.0, 0.0};
  law.beta_n_s_per_m = std::log(2.5) / V;  // nb_dyn = 2.5 nb
  World w = driven_bond(law, Vec3(V, 0, 0), dt);
  const double t = break_time(w, 10'000'000);
  ASSERT_GT(t, 0.0);
  const double strength = law.nb * std::exp(law.beta_n_s_per_m * V), increment = kKn * V * dt;
  EXPECT_GT(kKn * V * t, strength);
  EXPECT_LE(kKn * V * t, strength + increment * (1.0 + 1e-6));
}

TEST(BondBreakage, ShearAtStaticAndRateEnhancedStrength) {
  const double V = 0.02, dt = 1e-9;
  for (const double factor : {1.0, 1.8}) {
    ContactLaw law{kKn, kKs, 1e9, 4.1, 0.5, 0.0, std::log(factor) / V};
    World w = driven_bond(law, Vec3(0, V, 0), dt);
    const double t = break_time(w, 10'000'000);
    ASSERT_GT(t, 0.0) << "factor " << factor;
    EXPECT_EQ(w.events.front().mode, BreakMode::shear);
    // The shear spring has been loaded at ks V per unit time (the small rotation of the normal
    // changes that by < 1e-5).
    EXPECT_NEAR(kKs * V * t, law.sb * factor, kKs * V * dt + 1e-4 * law.sb * factor) << "factor " << factor;
  }
}

TEST(Friction, SlidingPairCarriesMuTimesNormalForce) {
  ContactLaw law{kKn, kKs, 0.9, 4.1, 0.5, 0.0, 0.0};
  World w = pair_world(-1e-6, 1e-8);  // 1 um overlap, unbonded
  w.params.law = law;
  for (std::size_t i = 0; i < 2; ++i) {
    w.particles.inv_mass[i] = 0.0;
    w.particles.inv_inertia[i] = 0.0;
  }
  w.particles.v[1] = Vec3(0, 0, 0.05);  // slide tangentially
  w.start();
  for (int s = 0; s < 4000; ++s) w.step();  // 2 um of slip: past the 1.25 um that mu Fn allows
  const Contact& c = w.contacts.at(0);
  const Vec3 d = w.particles.x[1] - w.particles.x[0];
  const double fn = kKn * (2 * kRadius - d.norm());
  EXPECT_NEAR(c.h.fs.norm(), law.mu * fn, 1e-9 * law.mu * fn);
  EXPECT_GT(w.energy.friction, 0.0);
}

TEST(Spin, FreeSphereKeepsAngularVelocity) {
  World w;
  w.particles.add(Vec3::Zero(), kRadius, kDensity);
  w.params.law = ContactLaw{kKn, kKs, 0.9, 4.1, 0.5, 0.0, 0.0};
  w.params.law_style = &paper_law();
  w.params.dt = 1e-7;
  const Vec3 omega(3.0, -2.0, 7.0);
  w.particles.omega[0] = omega;
  w.start();
  for (int s = 0; s < 1000; ++s) w.step();
  EXPECT_EQ(w.particles.omega[0], omega);
}

TEST(Spin, FrictionalContactConservesTotalAngularMomentum) {
  World w = pair_world(1e-5, 0.0);
  const double m = w.particles.mass[0];
  w.params.dt = 0.02 * std::sqrt(m / kKn);
  w.particles.x[1] += Vec3(0, 0.3 * kRadius, 0.1 * kRadius);  // off-centre impact
  w.particles.v[0] = Vec3(0.3, 0, 0);
  w.particles.omega[0] = Vec3(0, 0, 400.0);
  w.particles.omega[1] = Vec3(50.0, 0, 0);
  auto angular_momentum = [&w]() {
    Vec3 L = Vec3::Zero();
    for (std::size_t i = 0; i < 2; ++i)
      L += w.particles.mass[i] * w.particles.x[i].cross(w.particles.v[i]) +
           w.particles.omega[i] / w.particles.inv_inertia[i];
    return L;
  };
  w.start();
  const Vec3 L0 = angular_momentum();
  const Vec3 spin0 = w.particles.omega[1];
  for (int s = 0; s < 20000; ++s) w.step();
  EXPECT_GT((w.particles.omega[1] - spin0).norm(), 1.0) << "the contact must exchange spin";
  EXPECT_LT((angular_momentum() - L0).norm(), 1e-9 * L0.norm());
}
