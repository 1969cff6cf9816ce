// The packing's files (see packing_file.hpp).
#include "solver/io/packing_file.hpp"

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "solver/io/h5_file.hpp"

namespace shpb::solver {

void save_packing_text(const Packing& packing, const std::string& path) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write packing file " + path);
  out << "# x y z r (m), one sphere per line\n";
  out.precision(17);
  for (std::size_t i = 0; i < packing.x.size(); ++i)
    out << packing.x[i].x() << ' ' << packing.x[i].y() << ' ' << packing.x[i].z() << ' ' << packing.radius[i] << '\n';
  if (!out) throw std::runtime_error("write failed for packing file " + path);
}

Packing load_packing_text(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read packing file " + path);
  Packing packing;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream row(line);
    double x, y, z, r;
    std::string extra;
    if (!(row >> x >> y >> z >> r) || (row >> extra) || !(r > 0.0) || !std::isfinite(x + y + z + r))
      throw std::runtime_error(path + ":" + std::to_string(number) +
                               ": expected four finite numbers 'x y z r' with r > 0");
    packing.x.emplace_back(x, y, z);
    packing.radius.push_back(r);
  }
  if (packing.x.empty()) throw std::runtime_error(path + ": no spheres");
  return packing;
}

void save_packing_h5(const Packing& packing, const SpecimenSpec& spec, const std::string& path) {
  auto file = h5::File::create(path);
  std::vector<double> xyz;
  xyz.reserve(3 * packing.x.size());
  for (const auto& x : packing.x) xyz.insert(xyz.end(), {x.x(), x.y(), x.z()});
  file.write("/packing/x", xyz, 3);
  file.write("/packing/radius", packing.radius);
  file.attr("/packing/x", "units", "m");
  file.attr("/packing/radius", "units", "m");
  file.attr("/packing", "layout_version", 1.0);
  file.attr("/packing", "seed", static_cast<double>(spec.seed));
  file.attr("/packing", "diameter_m", spec.diameter);
  file.attr("/packing", "thickness_m", spec.thickness);
  file.attr("/packing", "genesis_pressure_Pa", spec.genesis_pressure);
}

Packing load_packing_h5(const std::string& path) {
  const auto file = h5::File::open_read(path);
  const std::vector<double> xyz = file.read("/packing/x");
  Packing packing;
  packing.radius = file.read("/packing/radius");
  if (xyz.size() != 3 * packing.radius.size())
    throw std::runtime_error(path + ": /packing/x holds " + std::to_string(xyz.size()) +
                             " values, expected 3 per radius (" + std::to_string(packing.radius.size()) + ")");
  for (std::size_t i = 0; i < packing.radius.size(); ++i)
    packing.x.emplace_back(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
  return packing;
}

}  // namespace shpb::solver
