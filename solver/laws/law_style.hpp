// law_style<L>(): the table entry of a law type L (contact_law.hpp describes the interface). Only
// law_table.cpp and tests that run a law of their own include this: it brings in the contact loop.
#pragma once

#include "solver/dem/contact_loop.hpp"
#include "solver/laws/law_table.hpp"
#include "solver/dem/world.hpp"

namespace shpb::solver {

template <class L>
const LawStyle& law_style() {
  static const LawStyle style{
      L::kName,
      L::kSummary,
      L::keys(),
      L::kBondState,
      L::kFastPath,
      [](const WorldParams& p) {
        if constexpr (L::kBondState == 0) return false;
        else return L::state_moves(L::params(p.law, p.law_options, p.dt));
      },
      [](World& w) { w.contact_pass<L>(); },
      [](World& w) {
        const typename L::Params law = L::params(w.params.law, w.params.law_options, w.params.dt);
        w.bond_state.assign(w.bonds.size() * L::kBondState, 0.0);
        if constexpr (L::kBondState > 0)
          for (std::size_t b = 0; b < w.bonds.size(); ++b) L::init_bond_state(law, &w.bond_state[b * L::kBondState]);
      },
      [](const World& w) {
        const typename L::Params law = L::params(w.params.law, w.params.law_options, w.params.dt);
        const Particles& p = w.particles;
        auto energy = [&](const Contact& c) {
          const double dist = (p.x[c.j] - p.x[c.i]).norm();
          const double stretch = p.radius[c.i] + p.radius[c.j] - dist - c.h.delta0;
          return L::spring_energy(law, stretch, c.h.fs, c.h.bonded);
        };
        double e = 0.0;
        for (const auto& c : w.bonds) e += energy(c);
        for (const auto& c : w.contacts) e += energy(c);
        return e;
      },
      [](const WorldParams& p, double stretch, bool bonded) {
        return L::normal_force(L::params(p.law, p.law_options, p.dt), stretch, bonded);
      },
      [](const WorldParams& p) { return L::stiffness(L::params(p.law, p.law_options, p.dt)); },
  };
  return style;
}

}  // namespace shpb::solver
