// SplitBars: the bars, the incident stress, the particle-face contacts and the gauges.
#include "solver/bars/shpb_coupling.hpp"

#include <algorithm>
#include <cmath>

#include "solver/dem/state_stream.hpp"

namespace shpb::solver {

SplitBars::SplitBars(const SplitBarsDef& def, double specimen_min_x, double specimen_max_x)
    : def_(def),
      incident_(single_segment_bar(def.incident, def.element_length_m)),
      transmission_(single_segment_bar(def.transmission, def.element_length_m)),
      face_a_x0_(specimen_min_x),
      face_b_x0_(specimen_max_x) {
  for (PlaneWall* face : {&face_a_, &face_b_}) {
    face->kn = def.face_kn;
    face->ks = def.face_ks;
    face->mu = def.face_mu;
  }
  face_a_.normal = Vec3::UnitX();
  face_b_.normal = -Vec3::UnitX();
  gauge_incident_x_ = incident_.length() - def.incident_gauge_m;
  gauge_transmission_x_ = def.transmission_gauge_m;
  gauges_.dt_s = 0.0;
  place_faces();
  incident_.compute_forces();
  transmission_.compute_forces();
}

void SplitBars::place_faces() {
  const std::size_t a = incident_.last_node();
  face_a_.point = Vec3(face_a_x0_ + incident_.displacement(a), 0.0, 0.0);
  face_a_.velocity = Vec3(incident_.velocity(a), 0.0, 0.0);
  face_b_.point = Vec3(face_b_x0_ + transmission_.displacement(0), 0.0, 0.0);
  face_b_.velocity = Vec3(transmission_.velocity(0), 0.0, 0.0);
}

double SplitBars::arrival_time() const {
  const double c = std::sqrt(def_.incident.modulus_Pa / def_.incident.density_kg_m3);
  return incident_.length() / c;
}

double SplitBars::sleep_time() const { return arrival_time() + duration(def_.wave) + def_.tail_s; }

double SplitBars::critical_dt() const { return std::min(incident_.critical_dt(), transmission_.critical_dt()); }

void SplitBars::kick_drift(double dt) {
  incident_.half_kick(dt);
  incident_.drift(dt);
  transmission_.half_kick(dt);
  transmission_.drift(dt);
}

BarStageOutput SplitBars::compute_forces(const BarStageInput& in, Particles& particles) {
  BarStageOutput out;
  const double t = in.time;
  const double dt = in.dt;
  incident_.compute_forces();
  transmission_.compute_forces();

  // The incident stress at the free end (compression > 0 pushes node 0 in +x); its work enters the
  // ledger trapezoidally with the node velocity of the two step ends.
  const double applied = stress_at(def_.wave, t) * incident_.first_end_area();
  incident_.add_node_force(0, applied);
  out.input_work = 0.5 * (applied_previous_ + applied) * incident_.velocity(0) * dt;
  applied_previous_ = applied;

  // Wake the specimen just before the front arrives; put it back to sleep after the loading window.
  const bool in_window = t >= arrival_time() - def_.wake_lead_s && t <= sleep_time() && !failed_early_;
  out.particles_awake = in_window;  // asleep: frozen in place, velocities kept for the ledger

  place_faces();
  double face_a = 0.0, face_b = 0.0;
  if (out.particles_awake) {
    const WallReach reach{in.neighbour_builds, in.skin};
    out.face_friction[0] = apply_plane_wall(face_a_, particles, dt, in.rotation, &reach);
    out.face_friction[1] = apply_plane_wall(face_b_, particles, dt, in.rotation, &reach);
    face_a = face_a_.force.x();
    face_b = face_b_.force.x();
    incident_.add_node_force(incident_.last_node(), face_a);
    transmission_.add_node_force(0, face_b);
    peak_face_b_ = std::max(peak_face_b_, face_b);
    // The specimen has failed: the rest of the window cannot change the peak it already passed.
    if (LoadDrop{def_.stop_drop}.failed(face_b, peak_face_b_, in.broken_bonds)) {
      failed_early_ = true;
      failure_time_ = t;
    }
  }
  if (counter_++ % def_.sample_every == 0) {
    if (gauges_.incident.empty()) gauges_.t0_s = t;
    gauges_.dt_s = def_.sample_every * dt;
    gauges_.incident.push_back(incident_.strain_at(gauge_incident_x_));
    gauges_.transmission.push_back(transmission_.strain_at(gauge_transmission_x_));
    gauges_.face_a_N.push_back(-face_a);
    gauges_.face_b_N.push_back(face_b);
  }
  return out;
}

void SplitBars::set_sampling(int every) {
  def_.sample_every = every;
  gauges_ = GaugeRecord{};
  counter_ = 0;
}

void SplitBars::kick(double dt) {
  incident_.half_kick(dt);
  transmission_.half_kick(dt);
}

double SplitBars::kinetic_energy() const { return incident_.kinetic_energy() + transmission_.kinetic_energy(); }

double SplitBars::elastic_energy(const Particles& particles) const {
  return incident_.strain_energy() + transmission_.strain_energy() + plane_wall_energy(face_a_, particles) +
         plane_wall_energy(face_b_, particles);
}

template <class Stream, class Self>
void SplitBars::state_fields(Stream& s, Self& b) {
  b.incident_.state_fields(s, b.incident_);
  b.transmission_.state_fields(s, b.transmission_);
  wall_state_fields(s, b.face_a_);
  wall_state_fields(s, b.face_b_);
  for (auto* v : {&b.face_a_x0_, &b.face_b_x0_, &b.gauge_incident_x_, &b.gauge_transmission_x_, &b.applied_previous_,
                  &b.peak_face_b_, &b.failure_time_, &b.gauges_.t0_s, &b.gauges_.dt_s})
    s.io(*v);
  s.io(b.counter_);
  s.io(b.failed_early_);
  s.io(b.def_.sample_every);
  for (auto* g : {&b.gauges_.incident, &b.gauges_.transmission, &b.gauges_.face_a_N, &b.gauges_.face_b_N}) s.io(*g);
}

void SplitBars::save_state(StateWriter& out) const { state_fields(out, *this); }
void SplitBars::load_state(StateReader& in) { state_fields(in, *this); }

}  // namespace shpb::solver
