// bar.hpp: the 1D linear-elastic finite-element bar of the SHPB (docs/model.md, paper Table 3).
//
// Owns: the nodal state (displacement, velocity, force, lumped mass) and the element data of one
// bar made of one or more uniform segments (a chain of segments lets tests build impedance
// junctions). Two-node rod elements, linear shape functions, lumped (diagonal) mass.
//
// Invariants: nodes 0..n lie along the axis in increasing reference coordinate, node 0 at x = 0 and
// the last node at the total length; every element lies inside exactly one segment and is no longer
// than the requested element length h; every nodal mass is > 0.
//
// Units: SI throughout (m, kg, s, N, Pa). Signs: the axial coordinate x increases from node 0;
// displacement, velocity and force are positive in +x; strain and stress are positive in tension,
// so a compressive pulse reads as negative strain. A compressive stress sigma > 0 applied at the
// node-0 end pushes that node in +x: add_node_force(0, +sigma * A) launches a compressive pulse
// travelling in +x.
//
// Integrator contract (velocity Verlet = central difference). The owner advances one step of size
// dt from t to t + dt as
//     half_kick(dt);           // before: u = u(t), v = v(t), f = f(t); after: v = v(t + dt/2)
//     drift(dt);               // after: u = u(t + dt)
//     compute_forces();        // f = internal forces from u(t + dt); previous external forces cleared
//     add_node_force(i, F);    // external forces at time t + dt (any number, after compute_forces)
//     half_kick(dt);           // after: v = v(t + dt); f = f(t + dt)
// Before the first step the owner calls compute_forces() (and adds the forces at t = 0) once, so f
// matches u(0). Between steps u, v and f all refer to the same time t, so kinetic_energy() and
// strain_energy() may be read then. The bar keeps no clock: t belongs to the owner. The step is
// stable for dt <= critical_dt().
#pragma once

#include <cstddef>
#include <vector>

namespace shpb::solver {

class StateWriter;
class StateReader;

// One uniform piece of a bar.
struct BarSegment {
  double density_kg_m3 = 8100.0;  // paper Table 3
  double modulus_Pa = 200e9;      // paper Table 3
  double diameter_m = 12.7e-3;    // paper Table 3
  double length_m = 1.830;        // incident bar of Table 3
};

struct BarDef {
  std::vector<BarSegment> segments;  // from node 0 to the far end
  double element_length_m = 1e-3;    // target h: every element is <= h
};

// A BarDef with a single segment (the common case: one steel bar).
BarDef single_segment_bar(const BarSegment& segment, double element_length_m);

class Bar {
 public:
  // Throws std::invalid_argument naming the field if a segment or h is not finite and positive.
  explicit Bar(const BarDef& def);

  // --- integrator (see the contract above) ---
  void half_kick(double dt);
  void drift(double dt);
  void compute_forces();
  void add_node_force(std::size_t node, double force_N);

  // --- geometry ---
  std::size_t node_count() const { return x0_.size(); }
  std::size_t element_count() const { return k_.size(); }
  double node_position(std::size_t node) const { return x0_[node]; }  // reference coordinate, m
  double length() const { return x0_.back(); }
  std::size_t first_node() const { return 0; }
  std::size_t last_node() const { return x0_.size() - 1; }
  double first_end_area() const { return area_.front(); }  // m^2, section at node 0
  double last_end_area() const { return area_.back(); }    // m^2, section at the last node
  double element_area(std::size_t e) const { return area_[e]; }
  double element_length(std::size_t e) const { return h_[e]; }
  // Element containing reference coordinate x (clamped to the bar; x on a node belongs to the
  // element on its +x side, the last node to the last element).
  std::size_t element_at(double x) const;

  // --- stability ---
  // min over elements of h_e / c_e with c_e = sqrt(E_e / rho_e). For a lumped-mass two-node rod the
  // highest element eigenfrequency is omega = 2 c / h, and central differences are stable for
  // omega dt <= 2, so h / c is the exact limit of a uniform bar (and a safe bound at junctions).
  double critical_dt() const { return critical_dt_; }

  // --- state ---
  double displacement(std::size_t node) const { return u_[node]; }
  double velocity(std::size_t node) const { return v_[node]; }
  double force(std::size_t node) const { return f_[node]; }
  double mass(std::size_t node) const { return m_[node]; }
  double element_strain(std::size_t e) const { return (u_[e + 1] - u_[e]) / h_[e]; }
  double element_stress(std::size_t e) const { return modulus_[e] * element_strain(e); }
  double strain_at(double x) const { return element_strain(element_at(x)); }  // tension > 0
  double stress_at(double x) const { return element_stress(element_at(x)); }  // Pa, tension > 0
  double kinetic_energy() const;                                              // J, sum 1/2 m v^2
  double strain_energy() const;                                               // J, sum 1/2 (E A / h) (u_{e+1} - u_e)^2

  // The nodes' state (displacements, velocities, forces) to `out` and back from `in` into a bar of
  // the same definition (StateStreamError for another node count).
  void save_state(StateWriter& out) const;
  void load_state(StateReader& in);
  template <class Stream, class Self>
  static void state_fields(Stream& s, Self& bar) {
    for (auto* nodes : {&bar.u_, &bar.v_, &bar.f_}) s.io_same_size(*nodes, "bar nodes");
  }

 private:
  // Nodal state (hot, structure of arrays).
  std::vector<double> u_, v_, f_, m_, inv_m_, x0_;
  // Element data: stiffness E A / h, length, area, modulus.
  std::vector<double> k_, h_, area_, modulus_;
  double critical_dt_ = 0.0;
};

}  // namespace shpb::solver
