// The static platen rig and the tangent moduli (platen_rig.hpp).
#include "solver/scenes/platen_rig.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "solver/dem/load_drop.hpp"
#include "solver/io/result_keys.hpp"
#include "solver/io/run_layout.hpp"

namespace shpb::solver {

namespace {

// The default loading program (docs/calibration.md: the proof that it gives the strength
// of the constant speed).
constexpr double kDefaultFastFactor = 1.0;
constexpr double kDefaultFastUntilBrokenPercent = 0.0;

PlaneWall platen(const Scene& s, const Vec3& point, const Vec3& normal, double speed) {
  PlaneWall w;
  w.point = point;
  w.normal = normal;
  w.velocity = speed * normal;
  w.kn = s.contact.kn;
  w.ks = s.contact.ks;
  w.mu = 0.0;  // frictionless platens: no end confinement in the static tests
  return w;
}

// Least-squares slope of y(x) over the samples with i in [first, last].
double slope(const std::vector<double>& x, const std::vector<double>& y, std::size_t first, std::size_t last) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  double n = 0;
  for (std::size_t i = first; i <= last && i < x.size(); ++i) {
    sx += x[i];
    sy += y[i];
    sxx += x[i] * x[i];
    sxy += x[i] * y[i];
    n += 1;
  }
  const double den = n * sxx - sx * sx;
  return n >= 2 && den != 0.0 ? (n * sxy - sx * sy) / den : 0.0;
}

}  // namespace

const std::vector<LawKey>& platen_program_keys() {
  static const std::vector<LawKey> keys = {
      {"fast_factor", kDefaultFastFactor, 1.0, 1000.0},
      {"fast_until_broken_percent", kDefaultFastUntilBrokenPercent, 0.0, 100.0, 0.01},
  };
  return keys;
}

PlatenProgram platen_program(const Scene& s) {
  PlatenProgram p;
  if (s.kind_options.size() >= 2) {
    p.fast_factor = s.kind_options[0];
    p.fast_until_broken = s.kind_options[1];
  }
  return p;
}

StaticCurve run_platens(const Scene& s, World& world, const PlatenSetup& setup, RunRecord& rec, double* switch_time) {
  const auto t0 = RunClock::now();
  rec.scene = s;
  StaticCurve curve;
  Particles& p = world.particles;
  const int axis = setup.axis;
  double lo = 1e300, hi = -1e300;
  for (std::size_t i = 0; i < p.size(); ++i) {
    lo = std::min(lo, p.x[i][axis] - p.wall_radius[i]);
    hi = std::max(hi, p.x[i][axis] + p.wall_radius[i]);
  }
  const Vec3 e = Vec3::Unit(axis);
  const PlatenProgram& program = setup.program;
  bool fast = program.fast_factor > 1.0;
  const double speed0 = fast ? program.fast_factor * s.loading.platen_speed : s.loading.platen_speed;
  world.walls.push_back(platen(s, lo * e, e, speed0));
  world.walls.push_back(platen(s, hi * e, -e, speed0));
  // The fast phase ends once more than this many bonds have broken.
  const auto fast_until =
      static_cast<std::int64_t>(program.fast_until_broken * static_cast<double>(world.bonds.size()));
  const int fast_every = std::max(1, static_cast<int>(std::lround(s.loading.record_every / program.fast_factor)));
  if (switch_time) *switch_time = -1.0;
  world.start();
  rec.dt = choose_time_step(world, s.solver.dt_safety, s.solver.dt);
  world.params.dt = rec.dt.chosen_s;

  const double R = 0.5 * s.specimen.diameter;
  const double gap0 = hi - lo;
  // Lateral strain: the radial displacement of the outer particles in a mid-height band.
  std::vector<std::size_t> ring;
  std::vector<double> ring_r0;
  if (setup.lateral_ring)
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double rho = std::hypot(p.x[i].x(), p.x[i].y());
      if (std::abs(p.x[i].z()) < 2.0 * s.specimen.radius_max && rho > R - 2.0 * s.specimen.radius_max) {
        ring.push_back(i);
        ring_r0.push_back(rho);
      }
    }

  // The mid-height gauge: the particles whose centres lie in the middle third of the height.
  std::vector<std::size_t> gauge;
  std::vector<Vec3> gauge_x0;
  Vec3 gauge_mean = Vec3::Zero();
  Eigen::Matrix3d gauge_inv = Eigen::Matrix3d::Zero();
  if (setup.lateral_ring) {
    const double mid = 0.5 * (lo + hi);
    for (std::size_t i = 0; i < p.size(); ++i)
      if (std::abs(p.x[i][axis] - mid) < gap0 / 6.0) {
        gauge.push_back(i);
        gauge_x0.push_back(p.x[i]);
        gauge_mean += p.x[i];
      }
    if (gauge.size() >= 4) {
      gauge_mean /= static_cast<double>(gauge.size());
      Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
      for (const Vec3& x : gauge_x0) m += (x - gauge_mean) * (x - gauge_mean).transpose();
      gauge_inv = m.inverse();
    } else {
      gauge.clear();
    }
    curve.gauge_particles = gauge.size();
  }
  const LoadDrop failure{s.loading.stop_drop};
  double peak = 0.0;
  const double max_disp = s.loading.max_strain * gap0;
  for (;;) {
    world.step();
    if (fast && world.broken_tension + world.broken_shear > fast_until) {
      fast = false;
      world.walls[0].velocity = s.loading.platen_speed * e;
      world.walls[1].velocity = -s.loading.platen_speed * e;
      if (switch_time) *switch_time = world.time;
    }
    if (world.steps % (fast ? fast_every : s.loading.record_every) != 0) continue;
    const double gap = world.walls[1].point[axis] - world.walls[0].point[axis];
    const double force = 0.5 * (std::abs(world.walls[0].force[axis]) + std::abs(world.walls[1].force[axis]));
    const double stress = setup.stress(s, force);
    double lateral = 0.0;
    for (std::size_t k = 0; k < ring.size(); ++k)
      lateral += (std::hypot(p.x[ring[k]].x(), p.x[ring[k]].y()) - ring_r0[k]) / ring_r0[k];
    if (!ring.empty()) lateral /= static_cast<double>(ring.size());
    if (!gauge.empty()) {
      // Least squares u = F (X - X_mean) + c: F = sum(u' X'^T) (sum X' X'^T)^-1, u' centred.
      Vec3 u_mean = Vec3::Zero();
      for (std::size_t k = 0; k < gauge.size(); ++k) u_mean += p.x[gauge[k]] - gauge_x0[k];
      u_mean /= static_cast<double>(gauge.size());
      Eigen::Matrix3d b = Eigen::Matrix3d::Zero();
      for (std::size_t k = 0; k < gauge.size(); ++k)
        b += (p.x[gauge[k]] - gauge_x0[k] - u_mean) * (gauge_x0[k] - gauge_mean).transpose();
      const Eigen::Matrix3d f = b * gauge_inv;
      curve.gauge_strain.push_back(-f(axis, axis));
      double lat = 0.0;
      for (int d = 0; d < 3; ++d)
        if (d != axis) lat += 0.5 * f(d, d);
      curve.gauge_lateral_strain.push_back(lat);
    }
    curve.time.push_back(world.time);
    curve.displacement.push_back(gap0 - gap);
    curve.force.push_back(force);
    curve.stress.push_back(stress);
    curve.strain.push_back((gap0 - gap) / gap0);
    curve.lateral_strain.push_back(lateral);
    curve.broken_bonds.push_back(static_cast<double>(world.broken_tension + world.broken_shear));
    peak = std::max(peak, stress);
    if (failure.failed(stress, peak, world.broken_tension + world.broken_shear)) break;
    if (gap0 - gap > max_disp) break;
  }
  world.refresh_energy();
  rec.energy_error = world.energy.relative_error();
  finish_record(rec, world, t0);
  return curve;
}

TangentModuli tangent_moduli(const StaticCurve& curve, bool with_poisson) {
  TangentModuli m;
  const auto& st = curve.stress;
  const std::size_t ipeak = static_cast<std::size_t>(std::max_element(st.begin(), st.end()) - st.begin());
  m.peak_stress = st.empty() ? 0.0 : st[ipeak];
  std::size_t first = ipeak, last = 0;
  for (std::size_t i = 0; i <= ipeak && i < st.size(); ++i)
    if (st[i] >= 0.4 * m.peak_stress && st[i] <= 0.6 * m.peak_stress) {
      first = std::min(first, i);
      last = std::max(last, i);
    }
  if (last > first) {
    m.modulus = slope(curve.strain, st, first, last);
    // Axial strain is positive in compression and lateral strain positive in expansion.
    if (with_poisson) m.poisson = slope(curve.strain, curve.lateral_strain, first, last);
  }
  return m;
}

namespace {

// Least-squares slope of y(x) over [first, last], x and y centred (no cancellation).
double centred_slope(const std::vector<double>& x, const std::vector<double>& y, std::size_t first, std::size_t last) {
  const double n = static_cast<double>(last - first + 1);
  double xm = 0.0, ym = 0.0;
  for (std::size_t i = first; i <= last; ++i) {
    xm += x[i];
    ym += y[i];
  }
  xm /= n;
  ym /= n;
  double sxy = 0.0, sxx = 0.0;
  for (std::size_t i = first; i <= last; ++i) {
    sxy += (x[i] - xm) * (y[i] - ym);
    sxx += (x[i] - xm) * (x[i] - xm);
  }
  return sxx > 0.0 ? sxy / sxx : 0.0;
}

std::string percent(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f %%", 100.0 * v);
  return buf;
}

}  // namespace

ElasticModuli elastic_moduli(const StaticCurve& c, bool with_poisson, double seating, std::size_t min_samples) {
  ElasticModuli m;
  const auto& st = c.stress;
  if (st.empty()) {
    m.note = "no samples";
    return m;
  }
  const double peak = *std::max_element(st.begin(), st.end());
  std::size_t end = 0;  // one past the last sample before the first break
  while (end < st.size() && (end >= c.broken_bonds.size() || c.broken_bonds[end] == 0.0)) ++end;
  std::size_t first = 0;
  while (first < end && st[first] < seating * peak) ++first;
  const std::size_t n = end > first ? end - first : 0;
  if (n < std::max<std::size_t>(min_samples, 2)) {
    const double at_break = end < st.size() && peak > 0.0 ? st[end] / peak : 1.0;
    m.note = std::to_string(n) + " samples between " + percent(seating) + " of the peak and the first bond break (at " +
             percent(at_break) + " of the peak): expected >= " + std::to_string(min_samples) +
             "; lower loading.record_every or the platen speed";
    return m;
  }
  m.ok = true;
  m.first = first;
  m.last = end - 1;
  m.stress_lo = st[m.first];
  m.stress_hi = st[m.last];
  m.modulus = centred_slope(c.strain, st, m.first, m.last);
  if (with_poisson) m.poisson = centred_slope(c.strain, c.lateral_strain, m.first, m.last);
  return m;
}

SecantModuli secant50_moduli(const StaticCurve& c, bool with_poisson) {
  SecantModuli m;
  const auto& st = c.stress;
  if (st.empty()) return m;
  const double half = 0.5 * *std::max_element(st.begin(), st.end());
  std::size_t i = 0;
  while (i < st.size() && st[i] < half) ++i;
  double strain = c.strain[i], lateral = c.lateral_strain[i];
  if (i > 0 && st[i] > st[i - 1]) {
    const double w = (half - st[i - 1]) / (st[i] - st[i - 1]);
    strain = c.strain[i - 1] + w * (c.strain[i] - c.strain[i - 1]);
    lateral = c.lateral_strain[i - 1] + w * (c.lateral_strain[i] - c.lateral_strain[i - 1]);
  }
  m.strain = strain;
  if (strain > 0.0) {
    m.modulus = half / strain;
    if (with_poisson) m.poisson = lateral / strain;
  }
  return m;
}

StaticCurve gauge_curve(const StaticCurve& c) {
  StaticCurve g = c;
  g.strain = c.gauge_strain;
  g.lateral_strain = c.gauge_lateral_strain;
  return g;
}

void add_platen_results(RunRecord& rec, const StaticCurve& c, bool with_poisson) {
  const TangentModuli m = tangent_moduli(c, with_poisson);
  add_field(rec, result_keys::kPeakStress, m.peak_stress / 1e6);
  add_field(rec, "peak_force_kN", c.force.empty() ? 0.0 : *std::max_element(c.force.begin(), c.force.end()) / 1e3);
  add_field(rec, "E_GPa", m.modulus / 1e9);
  add_field(rec, "nu", m.poisson);
  const ElasticModuli el = elastic_moduli(c, with_poisson);
  const ResultValue null{std::monostate{}};
  add_field(rec, "E_elastic_GPa", el.ok ? ResultValue(el.modulus / 1e9) : null);
  add_field(rec, "elastic_window_MPa", std::vector<double>{el.stress_lo / 1e6, el.stress_hi / 1e6});
  add_field(rec, "elastic_window_samples", static_cast<std::int64_t>(el.ok ? el.last - el.first + 1 : 0));
  if (!el.ok) add_field(rec, "elastic_note", el.note);
  const SecantModuli sec = secant50_moduli(c, with_poisson);
  add_field(rec, "E_secant50_GPa", sec.modulus / 1e9);
  if (with_poisson) {
    add_field(rec, "nu_elastic", el.ok ? ResultValue(el.poisson) : null);
    add_field(rec, "nu_secant50", sec.poisson);
  }
  const bool gauge = with_poisson && !c.gauge_strain.empty() && c.gauge_strain.size() == c.stress.size();
  if (gauge) {
    const StaticCurve g = gauge_curve(c);
    const TangentModuli gm = tangent_moduli(g, true);
    const ElasticModuli gel = elastic_moduli(g, true);
    const SecantModuli gsec = secant50_moduli(g, true);
    add_field(rec, "E_gauge_GPa", gm.modulus / 1e9);
    add_field(rec, "nu_gauge", gm.poisson);
    add_field(rec, "E_elastic_gauge_GPa", gel.ok ? ResultValue(gel.modulus / 1e9) : null);
    add_field(rec, "nu_elastic_gauge", gel.ok ? ResultValue(gel.poisson) : null);
    add_field(rec, "E_secant50_gauge_GPa", gsec.modulus / 1e9);
    add_field(rec, "nu_secant50_gauge", gsec.poisson);
    add_field(rec, "gauge_particles", static_cast<std::int64_t>(c.gauge_particles));
    add_field(rec, "platen_to_gauge_strain", gsec.strain > 0.0 ? ResultValue(sec.strain / gsec.strain) : null);
  }
  const std::pair<const char*, const std::vector<double>*> sets[] = {{"time", &c.time},
                                                                     {"displacement", &c.displacement},
                                                                     {"force", &c.force},
                                                                     {"stress", &c.stress},
                                                                     {"strain", &c.strain},
                                                                     {"lateral_strain", &c.lateral_strain},
                                                                     {"broken_bonds", &c.broken_bonds}};
  const char* units[] = {"s", "m", "N", "Pa", "1", "1", "bonds"};
  for (std::size_t k = 0; k < 7; ++k)
    add_dataset(rec, std::string(run_layout::kCurve) + "/" + sets[k].first, *sets[k].second, units[k]);
  if (gauge) {
    add_dataset(rec, std::string(run_layout::kCurve) + "/gauge_strain", c.gauge_strain, "1");
    add_dataset(rec, std::string(run_layout::kCurve) + "/gauge_lateral_strain", c.gauge_lateral_strain, "1");
  }
}

RunRecord run_static_kind(const Scene& s, World& world, PlatenSetup setup, bool with_poisson) {
  RunRecord rec;
  setup.program = platen_program(s);
  double switch_time = -1.0;
  const StaticCurve curve = run_platens(s, world, setup, rec, &switch_time);
  add_platen_results(rec, curve, with_poisson);
  add_field(rec, "loading_program", std::string(setup.program.name()));
  add_field(rec, "loading_fast_factor", setup.program.fast_factor);
  add_field(rec, "loading_switch_time_s",
            switch_time >= 0.0 ? ResultValue(switch_time) : ResultValue(std::monostate{}));
  return rec;
}

}  // namespace shpb::solver
