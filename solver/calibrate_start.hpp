// The bonded model's scalings as measured (studies/calibration/scalings.csv, made by
// studies/calibration/make_scalings.py): the static UCS and Brazilian tests of one packing over a
// grid of a = ks/kn and r = sb/nb, with E, UCS and TS made dimensionless,
//   E_n = E r_mean / kn,  UCS_n = UCS r_mean^2 / nb,  TS_n = TS r_mean^2 / nb,  nu as measured
// (kn, nb and the mean drawn radius r_mean at the run's resolution scale, SI), for every moduli
// definition and strain measure. calibrate_to_target reads its start and first Jacobian here, and
// refuses targets outside the range the table spans.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "solver/calibrate.hpp"

namespace shpb::solver {

class ScalingTable {
 public:
  // Columns a, r, then the named values; rows a-major over the full grid (every a with every r).
  // Throws std::runtime_error on a malformed table.
  static ScalingTable parse(const std::string& csv);
  const std::vector<double>& a() const { return a_; }
  const std::vector<double>& r() const { return r_; }
  bool has(const std::string& column) const;
  // Bilinear in (log a, log r), clamped to the grid. NaN entries (a moduli window not measured)
  // fall back to the tangent column of the same strain measure.
  double value(const std::string& column, double a, double r) const;
  std::pair<double, double> range(const std::string& column) const;  // min, max over the grid
  std::pair<double, double> ratio_range() const;                     // UCS_n / TS_n over the grid

 private:
  std::vector<double> a_, r_;
  std::vector<std::string> names_;
  std::vector<std::vector<double>> columns_;  // per name, a-major
  std::size_t column(const std::string& name) const;
};

const ScalingTable& scaling_table();  // the embedded studies/calibration/scalings.csv
const char* scaling_table_csv();      // its text

// The table's column of E (kE) or nu (kNu) in a measure (e.g. "E_elastic_gauge_n"), or of UCS / TS.
std::string table_column(std::size_t k, Moduli m, StrainMeasure s);

// What a scene's packing looks like to the table: the mean drawn radius (m), the resolution scale
// and the particle count it will have (estimated before the packing is made: the table's 2,052
// particles times the specimen's volume over the table's, over (r_mean / the table's)^3).
struct TableGeometry {
  double r_mean_m = 0.0, scale = 1.0, particles = 2052.0;
};
TableGeometry table_geometry(double diameter_m, double thickness_m, double r_mean_m, double scale);
TableGeometry scene_geometry(const nlohmann::json& scene);  // of a scene's specimen (calibrate.cpp)

// How far the specimen's nu lies above the table's (2,052 particles) at the same a and r: the
// coarser the packing, the higher its mid-height gauge reads nu and the lower its platen nu
// (measured at 256, 608 and 2,052 particles over three packing seeds, docs/calibration.md; linear
// in log particles between, the end values beyond).
double nu_offset(StrainMeasure s, double particles);

// The table's solution of the targets (nu less the specimen's nu_offset): a from nu, r from
// UCS / TS, kn from E, nb from TS (else UCS); parameters without a target keep `from`'s. The
// packing: genesis with the start's kn at from's genesis overlap (from's pressure times kn / from's
// genesis kn).
ContactPoint table_start(const ScalingTable& t, const Properties& targets, Moduli m, StrainMeasure s,
                         const TableGeometry& g, const ContactPoint& from, const RatioBounds& b);
// d y / d x of the table at a point (calibrate.hpp Slopes).
Slopes table_slopes(const ScalingTable& t, Moduli m, StrainMeasure s, const ContactPoint& p);
// Empty when the targets lie in the table's reach at the specimen's particle count (nu within 0.02
// of the table's range moved by nu_offset, UCS / TS within 15 %), else the message that names the
// target, the reach and the distance.
std::string table_reach(const ScalingTable& t, const Properties& targets, Moduli m, StrainMeasure s,
                        const TableGeometry& g);

}  // namespace shpb::solver
