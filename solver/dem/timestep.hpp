// The critical time step of the explicit scheme (docs/model.md, "Time step").
//
// Particles: the largest eigenvalue of M^-1 K of the contact network is bounded by block Gershgorin
// rows of the mass-scaled stiffness M^-1/2 K M^-1/2, with 3x3 blocks whose spectral norms are
// max(kn, ks) (translation-translation), ks a (translation-rotation) and ks a_i a_j (rotation):
//   translation row i: sum_c [k/m_i + k/sqrt(m_i m_j) + ks a_i/sqrt(m_i I_i) + ks a_j/sqrt(m_i I_j)]
//   rotation row i:    sum_c [ks a_i^2/I_i + ks a_i a_j/sqrt(I_i I_j) + ks a_i/sqrt(I_i m_i) + ks a_i/sqrt(I_i m_j)]
// with k = max(kn, ks) and a the lever arms (the law's LawStiffness: k and ks). Central differences are stable for omega dt <= 2, so
// dt_crit = 2 / sqrt(lambda_max). For two equal spheres in head-on contact the bound is exact
// (omega^2 = 2 kn / m). A body coupled to the particles above dem/ gives its own limit (the SHPB
// bars: h / c per element, bar.hpp) as a CoupledLimit. The smallest term wins and is named.
#pragma once

#include <limits>
#include <string>

namespace shpb::solver {

class World;

// The stability limit of a body stepped beside the particles, and the name a step it limits carries.
struct CoupledLimit {
  double dt_s = std::numeric_limits<double>::infinity();
  std::string name = "none";
};

struct TimeStepEstimate {
  double critical_s = 0.0;  // the stability limit
  double chosen_s = 0.0;    // safety * critical, or the requested step
  std::string limited_by;   // "particle_translation", "particle_rotation", the CoupledLimit's name or "none"
  double particle_s = 0.0;
  double coupled_s = 0.0;
  double margin = 0.0;  // critical / chosen (>= 1 when stable)
};

TimeStepEstimate critical_time_step(const World& world, const CoupledLimit& coupled = {});

// Picks the step: safety * critical when requested_s <= 0; otherwise the requested step, refused
// with std::invalid_argument (naming both numbers) when it exceeds the critical one.
TimeStepEstimate choose_time_step(const World& world, double safety, double requested_s,
                                  const CoupledLimit& coupled = {});

}  // namespace shpb::solver
