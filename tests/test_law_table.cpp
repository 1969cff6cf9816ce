// test_law_table.cpp: the contact law room (contact_law.hpp). The name table and the scene key that
// picks a law; a law with per-bond state, defined here and run through the same template contact
// loop, gives the same trajectory and state on the SIMD fast path as through its full law.
#include <gtest/gtest.h>

#include <random>

#include "solver/laws/law_style.hpp"
#include "solver/laws/filtered_bond.hpp"
#include "solver/laws/linear_bond.hpp"
#include "solver/dem/packing.hpp"
#include "solver/run_scene.hpp"
#include "solver/dem/timestep.hpp"

using namespace shpb::solver;

namespace {

// A test law with state: each bond records the largest separating speed it has seen (and how many
// steps it has been advanced), initialised at bonding to -1.
struct PeakSpeedBond : LinearBond {
  static constexpr const char* kName = "test_peak_speed_bond";
  static constexpr const char* kSummary = "linear_bond recording each bond's peak separating speed";
  static constexpr std::size_t kBondState = 2;
  static void init_bond_state(const Params&, double* state) {
    state[0] = -1.0;
    state[1] = 0.0;
  }
  static void advance_bond_state(const Params&, double* state, double v_n, const Vec3& v_t) {
    state[0] = std::max(state[0], v_n + 0.0 * v_t.x());
    state[1] += 1.0;
  }
  [[gnu::always_inline]] static ContactResult evaluate(const Params& law, const ContactKinematics& k, ContactHistory& h,
                                                       double* state) {
    return spring_bond_step<PeakSpeedBond>(law, k, h, state);
  }
};

SpecimenSpec small_spec() {
  SpecimenSpec s = paper_specimen();  // test_world.cpp's coarse specimen
  s.radius_min *= 4.0;
  s.radius_max *= 4.0;
  s.genesis_pressure = 0.5e9;
  s.seed = 7;
  return s;
}

// beta: the rate coefficients beta_n = beta_s (s/m); 0 is the plain bond.
World shaken_run(const LawStyle& style, bool fast_bonds, double beta = 0.0) {
  static const Packing packing = generate_packing(small_spec(), kTable2Kn);
  WorldParams wp;
  wp.law = ContactLaw{10.4e6, 3.82e6, 0.9, 4.1, 0.5, beta, beta};
  wp.law_style = &style;
  wp.fast_bonds = fast_bonds;
  World w = bonded_world(packing, small_spec(), wp);
  std::mt19937_64 rng(11);
  auto unit = [&rng]() { return 2.0 * (static_cast<double>(rng() >> 11) * 0x1.0p-53) - 1.0; };
  for (std::size_t i = 0; i < w.particles.size(); ++i) {
    w.particles.v[i] = 0.25 * Vec3(unit(), unit(), unit());
    w.particles.omega[i] = (0.25 / w.particles.radius[i]) * Vec3(unit(), unit(), unit());
  }
  w.params.dt = choose_time_step(w, 0.8, 0.0).chosen_s;
  w.start();
  for (int s = 0; s < 400; ++s) w.step();
  return w;
}

}  // namespace

TEST(LawTable, DefaultIsTheFilteredBondAndNamesAreUnique) {
  EXPECT_STREQ(default_law().name, "filtered_bond");
  EXPECT_EQ(find_law("filtered_bond"), &default_law());
  EXPECT_STREQ(paper_law().name, "linear_bond");
  EXPECT_EQ(find_law("linear_bond"), &paper_law());
  EXPECT_EQ(find_law("no_such_law"), nullptr);
  // The engine's default is the scenes' (one definition: the table's first law).
  EXPECT_EQ(WorldParams{}.law_style, &default_law());
  std::vector<InputError> errors;
  EXPECT_EQ(&parse_scene({{"type", "static_ucs"}}, errors).contact.style(), &default_law());
  EXPECT_TRUE(errors.empty());
  // A law's defaults are its keys': FilteredBond given no options reads the same values (8 us, 2).
  const std::vector<LawKey> keys = FilteredBond::keys();
  const FilteredBond::Params given = FilteredBond::params(ContactLaw{}, default_options(keys), 1e-8);
  const FilteredBond::Params none = FilteredBond::params(ContactLaw{}, {}, 1e-8);
  EXPECT_EQ(none.order, 2);
  EXPECT_EQ(none.order, given.order);
  EXPECT_EQ(none.a, given.a);
  EXPECT_NEAR(none.a, std::exp(-1e-8 * 2 / 8e-6), 1e-15);
  for (const LawStyle* a : law_table())
    for (const LawStyle* b : law_table())
      if (a != b) {
        EXPECT_STRNE(a->name, b->name);
      }
}

TEST(LawTable, SceneNamesItsLawAndRefusesAnUnknownOne) {
  const nlohmann::json plain = resolve_scene({{"type", "static_ucs"}});
  EXPECT_FALSE(plain.at("contact").contains("law")) << "the paper's bond is named by its rate velocity";
  EXPECT_EQ(plain.at("contact").at("rate_velocity"), "filtered");
  EXPECT_EQ(plain.at("contact").at("rate_time_us"), 8.0);
  EXPECT_EQ(plain.at("contact").at("rate_filter_order"), 2);
  const nlohmann::json paper =
      resolve_scene({{"type", "static_ucs"}, {"contact", {{"rate_velocity", "instantaneous"}}}});
  EXPECT_EQ(paper.at("contact").at("rate_velocity"), "instantaneous");
  EXPECT_FALSE(paper.at("contact").contains("rate_time_us")) << "the instantaneous law has no filter keys";
  EXPECT_EQ(resolve_scene(paper), paper) << "the resolved form is a fixed point";
  const auto clash =
      validate_scene({{"type", "static_ucs"}, {"contact", {{"law", "linear_bond"}, {"rate_velocity", "filtered"}}}});
  ASSERT_EQ(clash.size(), 1u);
  EXPECT_EQ(clash[0].path, "/contact/rate_velocity");
  const auto order = validate_scene({{"type", "static_ucs"}, {"contact", {{"rate_filter_order", 3}}}});
  ASSERT_EQ(order.size(), 1u);
  EXPECT_EQ(order[0].path, "/contact/rate_filter_order");
  const auto tau =
      validate_scene({{"type", "static_ucs"}, {"contact", {{"rate_velocity", "instantaneous"}, {"rate_time_us", 4}}}});
  ASSERT_EQ(tau.size(), 1u) << "a filter key without the filter is an unknown key";
  EXPECT_EQ(tau[0].path, "/contact/rate_time_us");
  const auto errors = validate_scene({{"type", "static_ucs"}, {"contact", {{"law", "no_such_law"}}}});
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].path, "/contact/law");
}

TEST(LawTable, LawWithBondStateIsTheSameOnTheFastPathAsThroughTheFullLaw) {
  const World full = shaken_run(law_style<PeakSpeedBond>(), false);
  const World fast = shaken_run(law_style<PeakSpeedBond>(), true);
  ASSERT_GT(full.broken_tension + full.broken_shear, 10);
  ASSERT_EQ(full.bond_state.size(), 2 * full.bonds.size());
  EXPECT_EQ(fast.state_hash(), full.state_hash());  // covers the bond state
  EXPECT_EQ(fast.bond_state, full.bond_state);
  // The state moved: every bond intact at the end was advanced at every force evaluation, and saw some speed.
  for (std::size_t b = 0; b < full.bonds.size(); ++b)
    if (full.bonds[b].h.bonded) {
      EXPECT_EQ(full.bond_state[2 * b + 1], 401.0);  // start() and 400 steps
      EXPECT_GT(full.bond_state[2 * b], -1.0);
    }
  // Its forces are the linear bond's: the state only records.
  EXPECT_EQ(shaken_run(paper_law(), true).particles.x, full.particles.x);
}

// The filtered rate law (filtered_bond.hpp) in the same loop: with beta' = 0 it is the paper's bond
// bit for bit (the filter is not even advanced), with beta' > 0 its fast path and its full law give
// the same trajectory and the same filter state, and the filter then differs from the
// instantaneous law (the test could fail if the state were never read).
TEST(FilteredBond, ZeroBetaIsThePaperBondBitForBit) {
  const World paper = shaken_run(paper_law(), true);
  const World filtered = shaken_run(law_style<FilteredBond>(), true);
  ASSERT_GT(paper.broken_tension + paper.broken_shear, 10);
  EXPECT_EQ(filtered.particles.x, paper.particles.x);
  EXPECT_EQ(filtered.broken_tension, paper.broken_tension);
  EXPECT_EQ(filtered.broken_shear, paper.broken_shear);
  for (double v : filtered.bond_state) EXPECT_EQ(v, 0.0);
}

TEST(FilteredBond, FastPathEqualsFullLawAndTheFilterChangesTheBreaks) {
  const double beta = 40.0;  // s/m: beta' = 12.7e4 at c_s = 3180 m/s
  const World full = shaken_run(law_style<FilteredBond>(), false, beta);
  const World fast = shaken_run(law_style<FilteredBond>(), true, beta);
  ASSERT_GT(full.broken_tension + full.broken_shear, 10);
  EXPECT_GT(fast.rate_held, 1000) << "bonds held by the filtered rate term went through the certificate";
  EXPECT_EQ(fast.state_hash(), full.state_hash());
  EXPECT_EQ(fast.bond_state, full.bond_state);
  const World paper = shaken_run(paper_law(), true, beta);
  EXPECT_NE(paper.broken_tension + paper.broken_shear, full.broken_tension + full.broken_shear);
}

// The filter's preview for the rate certificate (FilteredBond::rate_speeds) is the last stage that
// advance_bond_state leaves, for both orders and with the filter off: the normal speed bit for bit,
// the tangential magnitude to rounding (a square root of the sum of squares against std::hypot).
TEST(FilteredBond, RateSpeedsAreTheAdvancedFilter) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int order : {1, 2})
    for (double beta : {0.0, 40.0}) {
      ContactLaw base{10.4e6, 3.82e6, 0.9, 4.1, 0.5, beta, beta};
      const FilteredBond::Params law = FilteredBond::params(base, {8e-6, static_cast<double>(order)}, 2e-8);
      for (int i = 0; i < 1000; ++i) {
        double state[FilteredBond::kBondState];
        for (double& v : state) v = u(rng);
        const double v_n = u(rng);
        const Vec3 v_t(u(rng), u(rng), u(rng));
        double speed_n = 0.0, speed_t = 0.0;
        FilteredBond::rate_speeds(law, state, 1, v_n, v_t.x(), v_t.y(), v_t.z(), speed_n, speed_t);
        FilteredBond::advance_bond_state(law, state, v_n, v_t);
        const double* last = order == 2 ? state + 4 : state;
        ASSERT_EQ(speed_n, last[0]) << "order " << order << ", beta " << beta;
        ASSERT_NEAR(speed_t, std::hypot(last[1], last[2], last[3]), 1e-15 * std::hypot(last[1], last[2], last[3]));
      }
    }
}
