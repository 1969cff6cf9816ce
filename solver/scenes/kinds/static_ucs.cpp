// static_ucs: the uniaxial compression test of docs/calibration.md. The 12.7 x 12.7 mm cylinder (axis z)
// between the rig's frictionless platens along z: UCS = peak F / (pi R^2); E and nu at 50 % of the
// peak (platen_rig.hpp tangent_moduli), nu from the radial displacement of the outer particles of
// a mid-height band. Keys: the platen rig's ("loading") and its
// loading program's (platen_program_keys).
#include <numbers>

#include "solver/scenes/platen_rig.hpp"
#include "solver/scenes/kind_names.hpp"

namespace shpb::solver::kinds {

namespace {

double stress(const Scene& s, double force) {
  const double R = 0.5 * s.specimen.diameter;
  return force / (std::numbers::pi * R * R);
}

RunRecord run(const Scene& s, World world, const RunContext&) {
  return run_static_kind(s, world, PlatenSetup{2, true, &stress, {}}, true);
}

}  // namespace

const SceneKind& static_ucs_kind() {
  static const SceneKind kind{
      .name = kind_names::kStaticUcs,
      .summary = "uniaxial compression between rigid platens: UCS, E, nu",
      .rig = TestRig::platens,
      .keys = platen_program_keys(),
      .run = &run,
  };
  return kind;
}

}  // namespace shpb::solver::kinds
