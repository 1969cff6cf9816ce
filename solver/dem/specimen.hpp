// The specimen a scene asks for (docs/scenes.md): cylinder or disk geometry, the radius
// distribution, the genesis pressure and seed. Plain data, SI units; genesis (packing.hpp) makes
// the bonded particles from it with the contact stiffness it is given (not part of the specimen:
// it is the contact law's kn).
#pragma once

#include <cstdint>

namespace shpb::solver {

struct SpecimenSpec {
  double diameter = 12.7e-3;         // (m) Table 2 / Section 4.1
  double thickness = 12.7e-3;        // (m)
  double radius_min = 0.15e-3;       // (m) Table 2
  double radius_max = 0.225e-3;      // (m)
  double density = 2700.0;           // (kg/m^3)
  double genesis_pressure = 4.28e9;  // (Pa) Table 2
  double genesis_kn = 0.0;           // (N/m) the spring genesis compacts with; 0: the contact kn
  std::uint64_t seed = 1;
  double gap_tolerance = 1e-3;       // bond pairs closer than this fraction of the mean radius
  double pressure_tolerance = 0.01;  // relative: genesis ends within 1 % of the genesis pressure
  double scale_tolerance = 0.02;     // |s - 1| accepted without a second pass
  std::int64_t max_steps = 400000;   // per pass
};

}  // namespace shpb::solver
