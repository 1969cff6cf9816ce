// The name table of contact laws (LAMMPS's pair-style table): each entry is one law type's
// contact pass, energy, normal force and stiffness as plain function pointers to the template
// instantiations of law_style.hpp, so the engine calls the chosen law once per pass, never per
// contact. The table itself (law_table.cpp) is one line per law. A scene names its law in
// `contact.law` (default "filtered_bond"), or the paper's bond by the speed of its strength tests in
// `contact.rate_velocity` ("filtered" = filtered_bond, "instantaneous" = linear_bond, Eqs. 12-13 as
// written); the law's own keys sit beside the common ones in `contact`.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "solver/laws/contact_law.hpp"

namespace shpb::solver {

class World;
struct WorldParams;

struct LawStyle {
  const char* name = "";
  const char* summary = "";
  std::vector<LawKey> keys;                         // the law's scene keys beyond the common ones, in option order
  std::size_t bond_state = 0;                       // doubles of per-bond state (World::bond_state)
  bool fast_path = false;                           // L::kFastPath: intact bonds below strength as springs
  // Whether the per-bond state advances under these parameters (a state and L::state_moves): a
  // state that does not stays what init_bond_states made it (the filtered law at beta' = 0).
  bool (*state_moves)(const WorldParams&) = nullptr;
  void (*contact_pass)(World&) = nullptr;           // every bond and contact: forces, breaks, totals
  void (*init_bond_states)(World&) = nullptr;       // World::bond_state for the current bonds
  double (*spring_energy)(const World&) = nullptr;  // stored in the bonds, then the contacts (J)
  double (*normal_force)(const WorldParams&, double stretch, bool bonded) = nullptr;  // (N)
  LawStiffness (*stiffness)(const WorldParams&) = nullptr;
};

// Every law, in the order --help lists them; the first is the default.
const std::vector<const LawStyle*>& law_table();
const LawStyle* find_law(std::string_view name);  // null when no law has that name
const LawStyle& default_law();                    // the first: the default of scenes and of the engine (WorldParams)
const LawStyle& paper_law();                      // linear_bond, Eqs. 12-13 as written

// `contact.rate_velocity`: the name a scene gives the speed in the strength tests of the paper's
// bond (Eqs. 12-13), and the law of the table that implements it (the default is default_law()'s).
struct RateVelocityChoice {
  const char* name;  // "filtered", "instantaneous"
  const char* law;   // a name of law_table()
};
const std::vector<RateVelocityChoice>& rate_velocity_choices();

}  // namespace shpb::solver
