// The scalings table and the calibration's start (calibrate_start.hpp).
#include "solver/calibrate_start.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace shpb::solver {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// studies/calibration/scalings.csv, embedded (tests/test_calibrate.cpp checks they are the same).
const char* const kScalingsCsv =
#include "solver/calibrate_scalings.inc"
    ;

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream s(line);
  std::string f;
  while (std::getline(s, f, ',')) out.push_back(f);
  return out;
}

// Index i with grid[i] <= v <= grid[i + 1] and the weight of grid[i + 1], in log v, clamped.
std::pair<std::size_t, double> locate(const std::vector<double>& grid, double v) {
  if (grid.size() < 2) return {0, 0.0};
  const double lv = std::log(std::clamp(v, grid.front(), grid.back()));
  std::size_t i = 0;
  while (i + 2 < grid.size() && lv > std::log(grid[i + 1])) ++i;
  const double w = (lv - std::log(grid[i])) / (std::log(grid[i + 1]) - std::log(grid[i]));
  return {i, std::clamp(w, 0.0, 1.0)};
}

std::string num(double v, int digits = 3) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

}  // namespace

ScalingTable ScalingTable::parse(const std::string& csv) {
  ScalingTable t;
  std::stringstream in(csv);
  std::string line;
  while (std::getline(in, line) && line.empty()) {}
  const std::vector<std::string> head = split(line);
  if (head.size() < 3 || head[0] != "a" || head[1] != "r")
    throw std::runtime_error("scalings table: expected a header 'a,r,...'");
  t.names_.assign(head.begin() + 2, head.end());
  t.columns_.resize(t.names_.size());
  std::vector<double> as, rs;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    const std::vector<std::string> f = split(line);
    if (f.size() != head.size())
      throw std::runtime_error("scalings table: a row with " + std::to_string(f.size()) + " fields, expected " +
                               std::to_string(head.size()));
    std::vector<double> v;
    for (const std::string& s : f) v.push_back(s == "nan" ? kNaN : std::stod(s));
    as.push_back(v[0]);
    rs.push_back(v[1]);
    for (std::size_t k = 2; k < v.size(); ++k) t.columns_[k - 2].push_back(v[k]);
  }
  for (double a : as)
    if (std::find(t.a_.begin(), t.a_.end(), a) == t.a_.end()) t.a_.push_back(a);
  for (double r : rs)
    if (std::find(t.r_.begin(), t.r_.end(), r) == t.r_.end()) t.r_.push_back(r);
  if (t.a_.size() < 2 || t.r_.size() < 2 || as.size() != t.a_.size() * t.r_.size())
    throw std::runtime_error("scalings table: expected a full grid of a and r");
  for (std::size_t i = 0; i < as.size(); ++i)
    if (as[i] != t.a_[i / t.r_.size()] || rs[i] != t.r_[i % t.r_.size()])
      throw std::runtime_error("scalings table: rows not a-major over the grid");
  return t;
}

std::size_t ScalingTable::column(const std::string& name) const {
  const auto it = std::find(names_.begin(), names_.end(), name);
  if (it == names_.end()) throw std::runtime_error("scalings table: no column '" + name + "'");
  return static_cast<std::size_t>(it - names_.begin());
}

bool ScalingTable::has(const std::string& name) const {
  return std::find(names_.begin(), names_.end(), name) != names_.end();
}

double ScalingTable::value(const std::string& name, double a, double r) const {
  const std::vector<double>& c = columns_[column(name)];
  // NaN entries: the tangent column of the same measure (E_elastic_gauge_n -> E_gauge_n).
  std::string fallback = name;
  for (const char* w : {"_elastic", "_secant50"}) {
    const auto at = fallback.find(w);
    if (at != std::string::npos) fallback.erase(at, std::string(w).size());
  }
  const std::vector<double>& f = columns_[column(fallback)];
  const auto [i, wa] = locate(a_, a);
  const auto [j, wr] = locate(r_, r);
  const std::size_t nr = r_.size();
  auto at = [&](std::size_t ia, std::size_t jr) {
    const double v = c[ia * nr + jr];
    return std::isnan(v) ? f[ia * nr + jr] : v;
  };
  return (1 - wa) * ((1 - wr) * at(i, j) + wr * at(i, j + 1)) + wa * ((1 - wr) * at(i + 1, j) + wr * at(i + 1, j + 1));
}

std::pair<double, double> ScalingTable::range(const std::string& name) const {
  double lo = 1e300, hi = -1e300;
  for (double a : a_)
    for (double r : r_) {
      const double v = value(name, a, r);
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  return {lo, hi};
}

std::pair<double, double> ScalingTable::ratio_range() const {
  double lo = 1e300, hi = -1e300;
  for (double a : a_)
    for (double r : r_) {
      const double v = value("UCS_n", a, r) / value("TS_n", a, r);
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  return {lo, hi};
}

const char* scaling_table_csv() { return kScalingsCsv; }

const ScalingTable& scaling_table() {
  static const ScalingTable t = ScalingTable::parse(kScalingsCsv);
  return t;
}

std::string table_column(std::size_t k, Moduli m, StrainMeasure s) {
  if (k == kUcs) return "UCS_n";
  if (k == kTs) return "TS_n";
  std::string name = k == kE ? "E" : "nu";
  if (m == Moduli::elastic) name += "_elastic";
  if (m == Moduli::secant50) name += "_secant50";
  if (s == StrainMeasure::gauge) name += "_gauge";
  return k == kE ? name + "_n" : name;
}

namespace {

// The x in [lo, hi] (log-spaced scan, then the crossing refined linearly) where f(x) is nearest
// `target`.
template <class F>
double solve_1d(const F& f, double target, double lo, double hi) {
  const int n = 240;
  double best = lo, best_err = 1e300;
  double prev_x = lo, prev_e = f(lo) - target;
  for (int i = 0; i <= n; ++i) {
    const double x = lo * std::pow(hi / lo, static_cast<double>(i) / n);
    const double e = f(x) - target;
    if (std::abs(e) < best_err) {
      best_err = std::abs(e);
      best = x;
    }
    if (i > 0 && (e == 0.0 || (e > 0.0) != (prev_e > 0.0))) {
      const double w = prev_e / (prev_e - e);  // linear in log x between the two
      return prev_x * std::pow(x / prev_x, w);
    }
    prev_x = x;
    prev_e = e;
  }
  return best;
}

bool given(double v) { return !std::isnan(v); }

}  // namespace

TableGeometry table_geometry(double diameter_m, double thickness_m, double r_mean_m, double scale) {
  // The table's specimen: 12.7 x 12.7 mm, mean drawn radius 0.1875 mm x 3, 2,052 particles.
  constexpr double kD = 12.7e-3, kT = 12.7e-3, kR = 0.1875e-3 * 3.0, kN = 2052.0;
  TableGeometry g;
  g.r_mean_m = r_mean_m;
  g.scale = scale;
  g.particles = kN * (diameter_m * diameter_m * thickness_m) / (kD * kD * kT) * std::pow(kR / r_mean_m, 3.0);
  return g;
}

double nu_offset(StrainMeasure s, double particles) {
  // Mean over packing seeds 1-3 of the elastic nu at ks/kn 0.02 and 0.1 less the table's there
  // (studies/calibration/nu_reach.py, docs/calibration.md): gauge +0.056 / +0.0245 / +0.001, platen -0.0195 / -0.010 /
  // -0.004 at 256 / 608 / 2,052 particles.
  const double n[3] = {256.0, 608.0, 2052.0};
  const double gauge[3] = {0.056, 0.0245, 0.001}, platen[3] = {-0.0195, -0.010, -0.004};
  const double* d = s == StrainMeasure::gauge ? gauge : platen;
  if (!(particles > n[0])) return d[0];
  if (particles >= n[2]) return d[2];
  const std::size_t i = particles < n[1] ? 0 : 1;
  const double w = std::log(particles / n[i]) / std::log(n[i + 1] / n[i]);
  return (1.0 - w) * d[i] + w * d[i + 1];
}

ContactPoint table_start(const ScalingTable& t, const Properties& targets, Moduli m, StrainMeasure s,
                         const TableGeometry& g, const ContactPoint& from, const RatioBounds& b) {
  const std::string e_col = table_column(kE, m, s), nu_col = table_column(kNu, m, s);
  const double nu_table = targets[kNu] - nu_offset(s, g.particles);  // the table's nu at that point
  double a = std::clamp(from.ks_MN_per_m / from.kn_MN_per_m, b.a_lo, b.a_hi);
  double r = std::clamp(from.sb_N / from.nb_N, b.r_lo, b.r_hi);
  const bool both = given(targets[kUcs]) && given(targets[kTs]);
  for (int pass = 0; pass < 3; ++pass) {  // a and r are coupled a little: solve them in turn
    if (given(targets[kNu])) a = solve_1d([&](double x) { return -t.value(nu_col, x, r); }, -nu_table, b.a_lo, b.a_hi);
    if (both)
      r = solve_1d([&](double x) { return std::log(t.value("UCS_n", a, x) / t.value("TS_n", a, x)); },
                   std::log(targets[kUcs] / targets[kTs]), b.r_lo, b.r_hi);
  }
  ContactPoint p = from;
  // kn (key, MN/m) = E r_mean / E_n / scale; nb (key, N) = strength r_mean^2 / strength_n / scale^2.
  if (given(targets[kE])) p.kn_MN_per_m = targets[kE] * 1e9 * g.r_mean_m / t.value(e_col, a, r) / 1e6 / g.scale;
  p.ks_MN_per_m = a * p.kn_MN_per_m;
  const std::size_t k = given(targets[kTs]) ? kTs : kUcs;
  if (given(targets[k]))
    p.nb_N = targets[k] * 1e6 * g.r_mean_m * g.r_mean_m / t.value(table_column(k, m, s), a, r) / (g.scale * g.scale);
  p.sb_N = r * p.nb_N;
  // One packing made at this kn, at the genesis overlap of `from` (pressure in proportion to kn).
  const double from_genesis_kn = from.genesis_kn_MN_per_m > 0.0 ? from.genesis_kn_MN_per_m : from.kn_MN_per_m;
  if (from.genesis_pressure_GPa > 0.0)
    p.genesis_pressure_GPa = from.genesis_pressure_GPa * p.kn_MN_per_m / from_genesis_kn;
  p.genesis_kn_MN_per_m = p.kn_MN_per_m;
  return p;
}

Slopes table_slopes(const ScalingTable& t, Moduli m, StrainMeasure s, const ContactPoint& p) {
  const double a = p.ks_MN_per_m / p.kn_MN_per_m, r = p.sb_N / p.nb_N;
  const double h = 0.15;  // log step of the differences
  const std::string cols[4] = {table_column(kE, m, s), table_column(kNu, m, s), "UCS_n", "TS_n"};
  Slopes d{};
  for (std::size_t k = 0; k < 4; ++k) {
    auto y = [&](double aa, double rr) {
      const double v = t.value(cols[k], aa, rr);
      return k == kNu ? v : std::log(v);
    };
    d[k * 4 + 1] = (y(a * std::exp(h), r) - y(a * std::exp(-h), r)) / (2 * h);
    d[k * 4 + 3] = (y(a, r * std::exp(h)) - y(a, r * std::exp(-h))) / (2 * h);
  }
  d[kE * 4 + 0] = 1.0;    // E ~ kn at a fixed packing
  d[kUcs * 4 + 2] = 1.0;  // strengths ~ nb at fixed a, r
  d[kTs * 4 + 2] = 1.0;
  return d;
}

std::string table_reach(const ScalingTable& t, const Properties& targets, Moduli m, StrainMeasure s,
                        const TableGeometry& g) {
  const double offset = nu_offset(s, g.particles);
  if (given(targets[kNu])) {
    auto [lo, hi] = t.range(table_column(kNu, m, s));
    lo += offset;
    hi += offset;
    const double v = targets[kNu];
    if (v > hi + 0.02 || v < lo - 0.02)
      return "nu=" + num(v) + " is out of the contact-bonded model's reach: its " + moduli_name(m) + " " +
             strain_name(s) + " nu spans " + num(lo) + "-" + num(hi) + " over ks/kn " + num(t.a().front(), 2) + "-" +
             num(t.a().back(), 2) + " on about " + std::to_string(std::lround(g.particles)) + " particles (" +
             num(v > hi ? v - hi : lo - v) + (v > hi ? " above" : " below") + " it)";
  }
  if (given(targets[kUcs]) && given(targets[kTs])) {
    auto [lo, hi] = t.ratio_range();
    std::string where;
    if (given(targets[kNu])) {
      // nu fixes a at each r (the ratio rises with a, nu falls with it): the reach along that line.
      const std::string nu_col = table_column(kNu, m, s);
      lo = 1e300;
      hi = -1e300;
      for (int i = 0; i <= 60; ++i) {
        const double r = t.r().front() * std::pow(t.r().back() / t.r().front(), i / 60.0);
        const double a = solve_1d([&](double x) { return -t.value(nu_col, x, r); }, -(targets[kNu] - offset),
                                  t.a().front(), t.a().back());
        const double q = t.value("UCS_n", a, r) / t.value("TS_n", a, r);
        lo = std::min(lo, q);
        hi = std::max(hi, q);
      }
      where = " where nu is " + num(targets[kNu]);
    }
    const double v = targets[kUcs] / targets[kTs];
    if (v > 1.15 * hi || v < lo / 1.15)
      return "UCS_MPa/TS_MPa=" + num(v, 2) + " is out of the contact-bonded model's reach: its UCS/TS" + where +
             " spans " + num(lo, 2) + "-" + num(hi, 2) + " over sb/nb " + num(t.r().front(), 2) + "-" +
             num(t.r().back(), 2) + " (the target is " + num(v > hi ? v / hi : lo / v, 2) +
             (v > hi ? "x the largest" : "x below the smallest") + ")";
  }
  return "";
}

}  // namespace shpb::solver
