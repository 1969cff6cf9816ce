// Critical time step from the contact network and a coupled body's limit (see timestep.hpp).
#include "solver/dem/timestep.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "solver/dem/world.hpp"

namespace shpb::solver {

TimeStepEstimate critical_time_step(const World& world, const CoupledLimit& coupled) {
  const Particles& p = world.particles;
  const LawStiffness law = world.params.law_style->stiffness(world.params);
  const bool rotation = world.params.rotation;
  const double k = law.k;
  std::vector<double> trans(p.size(), 0.0), rot(p.size(), 0.0);

  auto add_pair = [&](std::int32_t i, std::int32_t j) {
    const double dist = (p.x[j] - p.x[i]).norm();
    const double delta = p.radius[i] + p.radius[j] - dist;
    const double ai = p.radius[i] - 0.5 * delta, aj = p.radius[j] - 0.5 * delta;
    const double mi = p.mass[i], mj = p.mass[j];
    const double Ii = 1.0 / p.inv_inertia[i], Ij = 1.0 / p.inv_inertia[j];
    trans[i] += k / mi + k / std::sqrt(mi * mj);
    trans[j] += k / mj + k / std::sqrt(mi * mj);
    if (rotation) {
      trans[i] += law.ks * (ai / std::sqrt(mi * Ii) + aj / std::sqrt(mi * Ij));
      trans[j] += law.ks * (aj / std::sqrt(mj * Ij) + ai / std::sqrt(mj * Ii));
      rot[i] +=
          law.ks * (ai * ai / Ii + ai * aj / std::sqrt(Ii * Ij) + ai / std::sqrt(Ii * mi) + ai / std::sqrt(Ii * mj));
      rot[j] +=
          law.ks * (aj * aj / Ij + ai * aj / std::sqrt(Ii * Ij) + aj / std::sqrt(Ij * mj) + aj / std::sqrt(Ij * mi));
    }
  };
  for (const auto& c : world.bonds)
    if (touching(p, c)) add_pair(c.i, c.j);
  for (const auto& c : world.contacts)
    if (touching(p, c)) add_pair(c.i, c.j);
  // A wall is a spring to a fixed body: only the diagonal term (plus its lever-arm coupling).
  for (const auto& w : world.walls)
    for (std::size_t i = 0; i < p.size(); ++i)
      if (p.wall_radius[i] - (p.x[i] - w.point).dot(w.normal) > 0.0) {
        trans[i] += std::max(w.kn, w.ks) / p.mass[i];
        if (rotation) rot[i] += w.ks * p.radius[i] * p.radius[i] * p.inv_inertia[i];
      }

  TimeStepEstimate est;
  double lambda_t = 0.0, lambda_r = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    lambda_t = std::max(lambda_t, trans[i]);
    lambda_r = std::max(lambda_r, rot[i]);
  }
  const double inf = std::numeric_limits<double>::infinity();
  const double lambda = std::max(lambda_t, lambda_r);
  est.particle_s = lambda > 0.0 ? 2.0 / std::sqrt(lambda) : inf;
  est.coupled_s = coupled.dt_s;
  est.critical_s = std::min(est.particle_s, est.coupled_s);
  if (est.critical_s == inf) est.limited_by = "none";
  else if (est.coupled_s < est.particle_s) est.limited_by = coupled.name;
  else est.limited_by = lambda_r > lambda_t ? "particle_rotation" : "particle_translation";
  return est;
}

TimeStepEstimate choose_time_step(const World& world, double safety, double requested_s, const CoupledLimit& coupled) {
  TimeStepEstimate est = critical_time_step(world, coupled);
  if (!std::isfinite(est.critical_s))
    throw std::invalid_argument("no contact, wall or bar limits the time step: give solver.dt_s");
  if (requested_s > 0.0) {
    if (requested_s > est.critical_s) {
      std::ostringstream msg;
      msg << "requested time step " << requested_s << " s exceeds the critical step " << est.critical_s
          << " s (limited by " << est.limited_by << ")";
      throw std::invalid_argument(msg.str());
    }
    est.chosen_s = requested_s;
  } else {
    est.chosen_s = safety * est.critical_s;
  }
  est.margin = est.critical_s / est.chosen_s;
  return est;
}

}  // namespace shpb::solver
