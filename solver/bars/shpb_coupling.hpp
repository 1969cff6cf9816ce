// The SHPB apparatus around a particle specimen: incident and transmission bars (bar.hpp), the
// incident stress history (wave.hpp), the rigid end faces and the virtual gauges. This is the one
// place where the DEM specimen meets the FE bars (docs/design.md, section 6).
//
// Geometry: bars along x. The incident bar's node 0 is its loaded free end; its last node carries
// the rigid face a, a plane with normal +x touching the specimen's left-most particle surface. The
// transmission bar's node 0 carries face b (normal -x) at the right-most surface; its last node is
// free. A face's position is its reference position plus its end node's displacement; the force the
// particles exert on it is added to that node (Newton's third law closes the coupling exactly).
//
// Leave-out rules (docs/model.md): particles sleep until the incident front is within `wake_lead_s`
// of face a, and sleep again once the loading window (wave duration plus `tail_s`) has passed, or
// earlier, once the specimen has failed: bonds have broken and the force on face b has fallen below
// `stop_drop` times its peak so far. Everything the analysis takes lies before that point (the
// strength is the peak of F_b, the strain rates and the equilibrium window end at it), and the
// step sequence up to it is unchanged, so the results are bit-identical to a full window whenever
// the peak comes first (tests/test_shpb_scenes.cpp checks it). The bars run alone then, carrying the
// waves to the gauges; the faces are free ends from the sleep on.
//
// Gauges record strain (tension > 0) every `sample_every` steps at 930 mm (incident) and 605 mm
// (transmission) from the faces (Table 5).
#pragma once

#include <cstdint>
#include <vector>

#include "solver/bars/bar.hpp"
#include "solver/dem/load_drop.hpp"
#include "solver/dem/walls.hpp"
#include "solver/bars/wave.hpp"

namespace shpb::solver {

struct SplitBarsDef {
  BarSegment incident{8100.0, 200e9, 12.7e-3, 1.830};      // Table 3
  BarSegment transmission{8100.0, 200e9, 12.7e-3, 1.218};  // Table 3
  double element_length_m = 1e-3;
  double incident_gauge_m = 0.930;      // from face a (Table 5)
  double transmission_gauge_m = 0.605;  // from face b (Table 5)
  Wave wave = kDefaultHalfSine;
  double face_kn = 0.0, face_ks = 0.0, face_mu = 0.0;  // particle-face springs
  double wake_lead_s = 5e-6;
  double tail_s = 60e-6;
  double stop_drop = 0.2;  // LoadDrop fraction: sleep once broken and F_b < stop_drop * peak F_b (0: never early)
  int sample_every = 1;
};

struct GaugeRecord {
  double t0_s = 0.0;                 // time of the first sample
  double dt_s = 0.0;                 // sampling interval
  std::vector<double> incident;      // strain at the incident gauge
  std::vector<double> transmission;  // strain at the transmission gauge
  std::vector<double> face_a_N;      // force of the particles on face a (compression > 0)
  std::vector<double> face_b_N;      // force of the particles on face b (compression > 0)
};

// What the bar stage of a step reads from the specimen's side, and what it hands back to it.
struct BarStageInput {
  double time = 0.0;              // t + dt, the time the forces are for (s)
  double dt = 0.0;                // (s)
  bool rotation = true;           // face contacts apply torques
  std::int64_t broken_bonds = 0;  // so far (the load-drop rule needs a break)
  // The particles' neighbour-list epoch and skin, for the faces' near lists (WallReach); called
  // after the particles' neighbour check of the step. builds -1: every particle every step.
  std::int64_t neighbour_builds = -1;
  double skin = 0.0;
};
struct BarStageOutput {
  bool particles_awake = false;          // the particle window is open
  double input_work = 0.0;               // work of the incident stress this step (J)
  double face_friction[2] = {0.0, 0.0};  // slip dissipated at faces a and b this step (J)
};

class SplitBars {
 public:
  // `specimen_min_x`/`specimen_max_x`: the x extent of the particle surfaces where the faces sit.
  SplitBars(const SplitBarsDef& def, double specimen_min_x, double specimen_max_x);

  // The stages World::step calls, in order: kick_drift before the particles move, compute_forces
  // after their contact forces (it adds the face forces to the particles while they are awake),
  // kick at the end. The bars know nothing of the world: the step books the output.
  void kick_drift(double dt);
  BarStageOutput compute_forces(const BarStageInput& in, Particles& particles);
  void kick(double dt);

  // Restarts the gauge records with one sample every `every` steps.
  void set_sampling(int every);

  double critical_dt() const;
  double kinetic_energy() const;
  double elastic_energy(const Particles& particles) const;
  double arrival_time() const;  // incident front at face a (s)
  double sleep_time() const;    // latest end of the particle window (s)
  // The particle window's actual end: sleep_time(), or the failure time once the load has dropped.
  bool failed_early() const { return failed_early_; }
  double window_end() const { return failed_early_ ? failure_time_ : sleep_time(); }

  const GaugeRecord& gauges() const { return gauges_; }

  // The bars' state (nodes, faces, the load-drop rule, the gauges so far) to `out`, and back from
  // `in` into bars made from the same definition and specimen (StateStreamError for other sizes).
  void save_state(StateWriter& out) const;
  void load_state(StateReader& in);
  // The fields both of them stream, in one list (Stream: StateWriter with a const Self, or StateReader).
  template <class Stream, class Self>
  static void state_fields(Stream& s, Self& bars);
  const SplitBarsDef& def() const { return def_; }
  const Bar& incident() const { return incident_; }
  const Bar& transmission() const { return transmission_; }

 private:
  void place_faces();

  SplitBarsDef def_;
  Bar incident_;
  Bar transmission_;
  PlaneWall face_a_, face_b_;
  double face_a_x0_, face_b_x0_;
  double gauge_incident_x_, gauge_transmission_x_;
  double applied_previous_ = 0.0;  // force at node 0 of the previous step (N)
  long counter_ = 0;
  double peak_face_b_ = 0.0;  // largest force on face b so far (N)
  bool failed_early_ = false;
  double failure_time_ = 0.0;  // time the load-drop rule put the particles to sleep (s)
  GaugeRecord gauges_;
};

}  // namespace shpb::solver
