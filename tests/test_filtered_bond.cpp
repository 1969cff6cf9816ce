// test_filtered_bond.cpp: closed-form tests of the filtered rate law (solver/laws/filtered_bond.hpp).
// The filter's step response (exact for a speed held constant over each step), its attenuation of a
// rattle against the continuous transfer function of 1 and 2 stages, and the strength test at a
// settled filter: nb exp(beta_n V) and sb exp(beta_s |V_t|), the paper's Eqs. 12-13 at a steady speed.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "solver/laws/filtered_bond.hpp"

using namespace shpb::solver;

namespace {

FilteredBond::Params filter(double tau_s, int order, double dt, double beta = 50.0) {
  const ContactLaw law{1e6, 4e5, 1.0, 3.0, 0.5, beta, beta};
  return FilteredBond::params(law, {tau_s, static_cast<double>(order)}, dt);
}

}  // namespace

TEST(FilteredBond, StepResponseIsTheClosedFormOfEachStage) {
  const double tau = 8e-6, dt = 5e-8, v = 0.03;
  for (int order : {1, 2}) {
    const auto p = filter(tau, order, dt);
    const double a = std::exp(-dt * order / tau);
    std::vector<double> s(FilteredBond::kBondState);
    FilteredBond::init_bond_state(p, s.data());
    const int n = 400;
    for (int k = 0; k < n; ++k) FilteredBond::advance_bond_state(p, s.data(), v, Vec3(0.0, -2.0 * v, 0.0));
    const double stage1 = v * (1.0 - std::pow(a, n));
    EXPECT_NEAR(s[0], stage1, 1e-15);
    EXPECT_NEAR(s[2], -2.0 * stage1, 1e-15);
    if (order == 2) {  // y2_n = V (1 - a^n - n (1 - a) a^n)
      EXPECT_NEAR(s[4], v * (1.0 - std::pow(a, n) - n * (1.0 - a) * std::pow(a, n)), 1e-15);
    } else {
      EXPECT_EQ(s[4], 0.0) << "one stage leaves the second untouched";
    }
  }
}

TEST(FilteredBond, RattleIsAttenuatedAsTheContinuousFilter) {
  // A rattle of period 1.4 us (a contact at resolution scale 3) on a steady 0.02 m/s.
  const double tau = 8e-6, period = 1.4e-6, w = 2.0 * std::numbers::pi / period, dt = period / 400.0;
  for (int order : {1, 2}) {
    const auto p = filter(tau, order, dt);
    std::vector<double> s(FilteredBond::kBondState, 0.0);
    double lo = 1e9, hi = -1e9;
    const int settle = static_cast<int>(20 * tau / dt), n = settle + 4 * 400;
    for (int k = 0; k < n; ++k) {
      FilteredBond::advance_bond_state(p, s.data(), 0.02 + 0.2 * std::sin(w * k * dt), Vec3::Zero());
      const double y = order == 2 ? s[4] : s[0];
      if (k >= settle) lo = std::min(lo, y), hi = std::max(hi, y);
    }
    const double wt = w * tau / order;
    const double gain = order == 2 ? 1.0 / (1.0 + wt * wt) : 1.0 / std::sqrt(1.0 + wt * wt);
    EXPECT_NEAR(0.5 * (hi - lo), 0.2 * gain, 0.02 * 0.2 * gain) << "order " << order;
    EXPECT_NEAR(0.5 * (hi + lo), 0.02, 2e-4) << "the steady part passes";
  }
}

TEST(FilteredBond, SettledFilterGivesThePaperStrengths) {
  const double tau = 8e-6, dt = 5e-8, beta = 50.0, vn = 0.02, vt = 0.01;
  const auto p = filter(tau, 2, dt, beta);
  std::vector<double> s(FilteredBond::kBondState, 0.0);
  for (int k = 0; k < 20000; ++k) FilteredBond::advance_bond_state(p, s.data(), vn, Vec3(0.0, 0.0, vt));
  bool bounded = false;
  const double nb_dyn = p.nb * std::exp(beta * vn), sb_dyn = p.sb * std::exp(beta * vt);
  const double rel = 1e-9;
  EXPECT_EQ(FilteredBond::strength_test(p, -nb_dyn * (1 - rel), 0.0, 0.0, Vec3::Zero(), s.data(), bounded),
            BreakMode::none);
  EXPECT_EQ(FilteredBond::strength_test(p, -nb_dyn * (1 + rel), 0.0, 0.0, Vec3::Zero(), s.data(), bounded),
            BreakMode::tension);
  const double below = sb_dyn * (1 - rel), above = sb_dyn * (1 + rel);
  EXPECT_EQ(FilteredBond::strength_test(p, 1.0, below * below, 0.0, Vec3::Zero(), s.data(), bounded), BreakMode::none);
  EXPECT_EQ(FilteredBond::strength_test(p, 1.0, above * above, 0.0, Vec3::Zero(), s.data(), bounded), BreakMode::shear);
  EXPECT_FALSE(bounded);
  // The instantaneous speeds passed in are not what it reads: a zero filtered speed is the static bond.
  std::vector<double> zero(FilteredBond::kBondState, 0.0);
  EXPECT_EQ(FilteredBond::strength_test(p, -1.001 * p.nb, 0.0, 10.0, Vec3::Zero(), zero.data(), bounded),
            BreakMode::tension);
}
