// bar.cpp: assembly and explicit update of the 1D FE bar (see bar.hpp for the contract).
#include "solver/bars/bar.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include "solver/dem/state_stream.hpp"

namespace shpb::solver {

namespace {

void require_positive(double value, const std::string& field) {
  if (!std::isfinite(value) || value <= 0.0) {
    throw std::invalid_argument("bar: " + field + " must be finite and > 0 (got " + std::to_string(value) + ")");
  }
}

}  // namespace

BarDef single_segment_bar(const BarSegment& segment, double element_length_m) {
  BarDef def;
  def.segments.push_back(segment);
  def.element_length_m = element_length_m;
  return def;
}

Bar::Bar(const BarDef& def) {
  if (def.segments.empty()) throw std::invalid_argument("bar: segments must not be empty");
  require_positive(def.element_length_m, "element_length_m");
  critical_dt_ = std::numeric_limits<double>::infinity();
  x0_.push_back(0.0);
  std::vector<double> element_mass;
  for (std::size_t s = 0; s < def.segments.size(); ++s) {
    const BarSegment& seg = def.segments[s];
    const std::string where = "segments[" + std::to_string(s) + "].";
    require_positive(seg.density_kg_m3, where + "density_kg_m3");
    require_positive(seg.modulus_Pa, where + "modulus_Pa");
    require_positive(seg.diameter_m, where + "diameter_m");
    require_positive(seg.length_m, where + "length_m");
    // Smallest element count with L / n <= h; the 1e-9 slack keeps L = k h (up to rounding of the
    // division) from becoming k + 1 elements.
    const double ratio = seg.length_m / def.element_length_m;
    const auto n = static_cast<std::size_t>(std::max(1.0, std::ceil(ratio - 1e-9)));
    const double h = seg.length_m / static_cast<double>(n);
    const double area = std::numbers::pi * seg.diameter_m * seg.diameter_m / 4.0;
    const double c = std::sqrt(seg.modulus_Pa / seg.density_kg_m3);
    critical_dt_ = std::min(critical_dt_, h / c);
    const double x_start = x0_.back();
    for (std::size_t i = 0; i < n; ++i) {
      k_.push_back(seg.modulus_Pa * area / h);
      h_.push_back(h);
      area_.push_back(area);
      modulus_.push_back(seg.modulus_Pa);
      element_mass.push_back(seg.density_kg_m3 * area * h);
      // Position from the segment start (not accumulated h) so the segment end is exact.
      x0_.push_back(i + 1 == n ? x_start + seg.length_m : x_start + static_cast<double>(i + 1) * h);
    }
  }
  const std::size_t nodes = x0_.size();
  u_.assign(nodes, 0.0);
  v_.assign(nodes, 0.0);
  f_.assign(nodes, 0.0);
  m_.assign(nodes, 0.0);
  // Lumped mass: each element gives half of rho A h to each of its two nodes (row-sum lumping of
  // the consistent mass of a linear rod). At a junction the node collects half of each side.
  for (std::size_t e = 0; e < h_.size(); ++e) {
    m_[e] += 0.5 * element_mass[e];
    m_[e + 1] += 0.5 * element_mass[e];
  }
  inv_m_.resize(nodes);
  for (std::size_t i = 0; i < nodes; ++i) inv_m_[i] = 1.0 / m_[i];
}

void Bar::half_kick(double dt) {
  const double half = 0.5 * dt;
  const std::size_t n = v_.size();
  for (std::size_t i = 0; i < n; ++i) v_[i] += half * f_[i] * inv_m_[i];
}

void Bar::drift(double dt) {
  const std::size_t n = u_.size();
  for (std::size_t i = 0; i < n; ++i) u_[i] += dt * v_[i];
}

void Bar::compute_forces() {
  // Element e between nodes e and e+1 carries the axial force N = (E A / h) (u_{e+1} - u_e),
  // tension positive; it pulls node e towards +x and node e+1 towards -x.
  std::fill(f_.begin(), f_.end(), 0.0);
  const std::size_t ne = k_.size();
  for (std::size_t e = 0; e < ne; ++e) {
    const double axial = k_[e] * (u_[e + 1] - u_[e]);
    f_[e] += axial;
    f_[e + 1] -= axial;
  }
}

void Bar::add_node_force(std::size_t node, double force_N) { f_[node] += force_N; }

std::size_t Bar::element_at(double x) const {
  // First node strictly beyond x; the element to its left contains x.
  const auto it = std::upper_bound(x0_.begin(), x0_.end(), x);
  if (it == x0_.begin()) return 0;
  const auto node = static_cast<std::size_t>(it - x0_.begin());
  return std::min(node - 1, k_.size() - 1);
}

double Bar::kinetic_energy() const {
  double sum = 0.0;
  for (std::size_t i = 0; i < v_.size(); ++i) sum += m_[i] * v_[i] * v_[i];
  return 0.5 * sum;
}

double Bar::strain_energy() const {
  double sum = 0.0;
  for (std::size_t e = 0; e < k_.size(); ++e) {
    const double du = u_[e + 1] - u_[e];
    sum += k_[e] * du * du;
  }
  return 0.5 * sum;
}

void Bar::save_state(StateWriter& out) const { state_fields(out, *this); }
void Bar::load_state(StateReader& in) { state_fields(in, *this); }

}  // namespace shpb::solver
