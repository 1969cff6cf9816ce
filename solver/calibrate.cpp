// The static calibration tests and the scaling search (calibrate.hpp).
#include "solver/calibrate.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "solver/scenes/kind_names.hpp"

namespace shpb::solver {

using nlohmann::json;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool given(double v) { return !std::isnan(v); }

double error_of(std::size_t k, double measured, double target) {
  return k == kNu ? measured - target : (measured - target) / target;
}


}  // namespace

const char* moduli_name(Moduli m) {
  switch (m) {
    case Moduli::tangent50: return "tangent50";
    case Moduli::elastic: return "elastic";
    case Moduli::secant50: return "secant50";
  }
  return "";
}

StaticTests static_test_scenes(const json& scene) {
  // Both static tests of the same packing; their loading blocks stay the defaults unless given.
  StaticTests t{scene, scene};
  for (json* s : {&t.ucs, &t.brazilian}) {
    s->erase("wave");
    s->erase("bars");
  }
  t.ucs["type"] = kind_names::kStaticUcs;
  t.brazilian["type"] = kind_names::kStaticBrazilian;
  return t;
}

StaticTests run_static_tests(const json& scene, const RunOptions& ucs_options, const RunOptions& brazilian_options) {
  const StaticTests scenes = static_test_scenes(scene);
  return {run_scene(scenes.ucs, ucs_options), run_scene(scenes.brazilian, brazilian_options)};
}

Properties static_properties(const StaticTests& t, Moduli moduli) {
  const char* e_key = moduli == Moduli::tangent50 ? "E_GPa" : moduli == Moduli::elastic ? "E_elastic_GPa" : "E_secant50_GPa";
  const char* nu_key = moduli == Moduli::tangent50 ? "nu" : moduli == Moduli::elastic ? "nu_elastic" : "nu_secant50";
  if (t.ucs.at(e_key).is_null() || t.ucs.at(nu_key).is_null())
    throw std::runtime_error(std::string("the ") + moduli_name(moduli) + " moduli were not measured: " +
                             t.ucs.value("elastic_note", std::string("no window")));
  return {t.ucs.at(e_key).get<double>(), t.ucs.at(nu_key).get<double>(), t.ucs.at("peak_stress_MPa").get<double>(),
          t.brazilian.at("peak_stress_MPa").get<double>()};
}

json with_contact(const json& scene, const ContactPoint& p) {
  json s = scene;
  json& c = s["contact"];
  c["kn_MN_per_m"] = p.kn_MN_per_m;
  c["ks_MN_per_m"] = p.ks_MN_per_m;
  c["nb_N"] = p.nb_N;
  c["sb_N"] = p.sb_N;
  return s;
}

ContactPoint contact_point(const json& scene) {
  const json c = resolve_scene(scene).at("contact");
  return {c.at("kn_MN_per_m").get<double>(), c.at("ks_MN_per_m").get<double>(), c.at("nb_N").get<double>(),
          c.at("sb_N").get<double>()};
}

Properties default_tolerances() { return {0.02, 0.01, 0.03, 0.03}; }

namespace {

// The search's unknowns: directions in log-parameter space, one per target group. E moves log kn
// (ks follows: a fixed), nu moves log a, the strengths move log nb and log sb apart when both are
// targets and together (log lambda) when one is.
struct Direction {
  double dkn = 0.0, da = 0.0, dnb = 0.0, dsb = 0.0;  // d log kn, d log a, d log nb, d log sb per unit
};

bool is_elastic(std::size_t k) { return k == kE || k == kNu; }

// y of a measurement in the search's coordinates: log E, nu, log UCS, log TS.
double coordinate(std::size_t k, double v) { return k == kNu ? v : std::log(v); }

}  // namespace

CalibrationResult calibrate_search(const ContactPoint& start, const CalibrationSpec& spec, const MeasureFn& measure,
                                   const std::function<void(const CalibrationStep&)>& on_step) {
  const Properties& t = spec.targets;
  std::vector<std::size_t> rows;  // the targets
  for (std::size_t k = 0; k < 4; ++k)
    if (given(t[k])) rows.push_back(k);
  const bool both_strengths = given(t[kUcs]) && given(t[kTs]);
  std::vector<Direction> dirs;
  if (given(t[kE])) dirs.push_back({1.0, 0.0, 0.0, 0.0});
  if (given(t[kNu])) dirs.push_back({0.0, 1.0, 0.0, 0.0});
  if (both_strengths) {
    dirs.push_back({0.0, 0.0, 1.0, 0.0});
    dirs.push_back({0.0, 0.0, 0.0, 1.0});
  } else if (given(t[kUcs]) || given(t[kTs])) {
    dirs.push_back({0.0, 0.0, 1.0, 1.0});
  }
  const std::size_t n = rows.size();  // == dirs.size()

  // The first Jacobian d y / d x from the scalings: log E ~ log kn (+ 0.25 log a, a stiffer shear
  // spring stiffens the packing), nu ~ Voigt, log UCS ~ 0.6 log nb + 0.4 log sb and log TS ~ 0.8
  // log nb + 0.2 log sb (the coefficients of a strength sum to 1: scaling both scales it).
  const double a0 = start.ks_MN_per_m / start.kn_MN_per_m;
  auto scaling = [&](std::size_t k, const Direction& d) {
    switch (k) {
      case kE: return d.dkn + 0.25 * d.da;
      case kNu: return -5.0 * a0 / ((4.0 + a0) * (4.0 + a0)) * d.da;
      case kUcs: return 0.6 * d.dnb + 0.4 * d.dsb;
      default: return 0.8 * d.dnb + 0.2 * d.dsb;
    }
  };
  std::vector<double> J(n * n);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) J[i * n + j] = scaling(rows[i], dirs[j]);

  CalibrationResult result;
  ContactPoint p = start;
  std::vector<double> last_x(n, 0.0), last_y(n, 0.0);
  for (int it = 0; it < spec.max_iterations; ++it) {
    CalibrationStep step;
    step.point = p;
    step.measured = measure(p);
    for (std::size_t k = 0; k < 4; ++k) {
      step.errors[k] = given(t[k]) ? error_of(k, step.measured[k], t[k]) : kNaN;
      if (given(t[k])) step.distance = std::max(step.distance, std::abs(step.errors[k]) / spec.tolerances[k]);
    }
    result.steps.push_back(step);
    if (on_step) on_step(step);
    if (step.distance < result.steps[result.best].distance) result.best = result.steps.size() - 1;
    if (step.distance <= 1.0) {
      result.converged = true;
      result.best = result.steps.size() - 1;
      break;
    }
    std::vector<double> y(n), r(n);
    for (std::size_t i = 0; i < n; ++i) {
      y[i] = coordinate(rows[i], step.measured[rows[i]]);
      r[i] = coordinate(rows[i], t[rows[i]]) - y[i];
    }
    // Broyden's update (the secant condition on the last step) from the second point on.
    if (it > 0) {
      double xx = 0.0;
      for (double v : last_x) xx += v * v;
      if (xx > 1e-12)
        for (std::size_t i = 0; i < n; ++i) {
          double jx = 0.0;
          for (std::size_t j = 0; j < n; ++j) jx += J[i * n + j] * last_x[j];
          const double miss = (y[i] - last_y[i]) - jx;
          for (std::size_t j = 0; j < n; ++j) J[i * n + j] += miss * last_x[j] / xx;
        }
    }
    // One group moves per step. E and nu first: kn sets the packing (genesis compacts with it), so
    // the strengths are searched on the packing they will have; nu and E before any bond breaks do
    // not depend on nb and sb. Then the strengths, unless E or nu has left its tolerance again.
    bool elastic_ok = true;
    for (std::size_t i = 0; i < n; ++i)
      if (is_elastic(rows[i]) && std::abs(step.errors[rows[i]]) > spec.tolerances[rows[i]]) elastic_ok = false;
    std::vector<std::size_t> active;  // rows and directions of the group (they pair up by index)
    for (std::size_t i = 0; i < n; ++i)
      if (is_elastic(rows[i]) != elastic_ok) active.push_back(i);
    if (active.empty())
      for (std::size_t i = 0; i < n; ++i) active.push_back(i);
    // Solve the group's J dx = r (Gaussian elimination with partial pivoting; m <= 4).
    const std::size_t m = active.size();
    std::vector<double> A(m * m), b(m), sub(m, 0.0), dx(n, 0.0);
    for (std::size_t i = 0; i < m; ++i) {
      b[i] = r[active[i]];
      for (std::size_t j = 0; j < m; ++j) A[i * m + j] = J[active[i] * n + active[j]];
    }
    bool singular = false;
    for (std::size_t c = 0; c < m && !singular; ++c) {
      std::size_t piv = c;
      for (std::size_t i = c + 1; i < m; ++i)
        if (std::abs(A[i * m + c]) > std::abs(A[piv * m + c])) piv = i;
      if (std::abs(A[piv * m + c]) < 1e-9) {
        singular = true;
        break;
      }
      for (std::size_t j = 0; j < m; ++j) std::swap(A[c * m + j], A[piv * m + j]);
      std::swap(b[c], b[piv]);
      for (std::size_t i = c + 1; i < m; ++i) {
        const double f = A[i * m + c] / A[c * m + c];
        for (std::size_t j = c; j < m; ++j) A[i * m + j] -= f * A[c * m + j];
        b[i] -= f * b[c];
      }
    }
    if (singular) break;
    for (std::size_t c = m; c-- > 0;) {
      double v = b[c];
      for (std::size_t j = c + 1; j < m; ++j) v -= A[c * m + j] * sub[j];
      sub[c] = v / A[c * m + c];
    }
    for (std::size_t i = 0; i < m; ++i) dx[active[i]] = sub[i];
    // At most a factor 2 per parameter and step: the map is only locally linear.
    double largest = 0.0;
    for (double v : dx) largest = std::max(largest, std::abs(v));
    if (largest > std::log(2.0))
      for (double& v : dx) v *= std::log(2.0) / largest;
    Direction total;
    for (std::size_t j = 0; j < n; ++j) {
      total.dkn += dx[j] * dirs[j].dkn;
      total.da += dx[j] * dirs[j].da;
      total.dnb += dx[j] * dirs[j].dnb;
      total.dsb += dx[j] * dirs[j].dsb;
    }
    const double a = p.ks_MN_per_m / p.kn_MN_per_m * std::exp(total.da);
    p.kn_MN_per_m *= std::exp(total.dkn);
    p.ks_MN_per_m = a * p.kn_MN_per_m;
    p.nb_N *= std::exp(total.dnb);
    p.sb_N *= std::exp(total.dsb);
    last_x = dx;
    last_y = y;
  }
  return result;
}

}  // namespace shpb::solver
