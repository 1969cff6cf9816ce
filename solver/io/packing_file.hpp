// The packing's files: a plain-text export ("x y z r" per line, m, readable by other DEM codes) and
// the HDF5 file the packing cache keeps (solver/run_scene.cpp): /packing/x (N x 3, m),
// /packing/radius (N, m), attributes with the spec and seed.
#pragma once

#include <string>

#include "solver/dem/packing.hpp"

namespace shpb::solver {

void save_packing_text(const Packing& packing, const std::string& path);
Packing load_packing_text(const std::string& path);
void save_packing_h5(const Packing& packing, const SpecimenSpec& spec, const std::string& path);
Packing load_packing_h5(const std::string& path);

}  // namespace shpb::solver
