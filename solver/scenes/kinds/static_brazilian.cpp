// static_brazilian: the static Brazilian test (docs/calibration.md). The 12.7 x 12.7 mm disk (axis z)
// between the rig's flat frictionless platens normal to x: TS = 2 P_max / (pi D t) (Eq. 4); E from
// the same 40-60 % window of its stress-strain curve, nu 0 (no lateral ring). Keys: the platen
// rig's ("loading") and its loading program's (platen_program_keys).
#include <numbers>

#include "solver/scenes/platen_rig.hpp"
#include "solver/scenes/kind_names.hpp"

namespace shpb::solver::kinds {

namespace {

double stress(const Scene& s, double force) {
  return 2.0 * force / (std::numbers::pi * s.specimen.diameter * s.specimen.thickness);
}

RunRecord run(const Scene& s, World world, const RunContext&) {
  return run_static_kind(s, world, PlatenSetup{0, false, &stress, {}}, false);
}

}  // namespace

const SceneKind& static_brazilian_kind() {
  static const SceneKind kind{
      .name = kind_names::kStaticBrazilian,
      .summary = "Brazilian disk between flat rigid platens: TS = 2 P / (pi D t)",
      .rig = TestRig::platens,
      .keys = platen_program_keys(),
      .run = &run,
  };
  return kind;
}

}  // namespace shpb::solver::kinds
