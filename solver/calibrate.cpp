// The static calibration tests and the scaling search (calibrate.hpp).
#include "solver/calibrate.hpp"

#include "solver/calibrate_start.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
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

const char* strain_name(StrainMeasure s) { return s == StrainMeasure::gauge ? "gauge" : "platen"; }

std::string modulus_key(std::size_t k, Moduli m, StrainMeasure s) {
  std::string key = k == kE ? "E" : "nu";
  if (m == Moduli::elastic) key += "_elastic";
  if (m == Moduli::secant50) key += "_secant50";
  if (s == StrainMeasure::gauge) key += "_gauge";
  return k == kE ? key + "_GPa" : key;
}

const char* moduli_name(Moduli m) {
  switch (m) {
    case Moduli::tangent50:
      return "tangent50";
    case Moduli::elastic:
      return "elastic";
    case Moduli::secant50:
      return "secant50";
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

Properties static_properties(const StaticTests& t, Moduli moduli, StrainMeasure strain) {
  const std::string e_key = modulus_key(kE, moduli, strain), nu_key = modulus_key(kNu, moduli, strain);
  if (!t.ucs.contains(e_key) || t.ucs.at(e_key).is_null() || !t.ucs.contains(nu_key) || t.ucs.at(nu_key).is_null())
    throw std::runtime_error(std::string("the ") + moduli_name(moduli) + " " + strain_name(strain) +
                             " moduli were not measured: " + t.ucs.value("elastic_note", std::string("no window")));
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
  if (p.genesis_pressure_GPa > 0.0) s["specimen"]["genesis_pressure_GPa"] = p.genesis_pressure_GPa;
  if (p.genesis_kn_MN_per_m > 0.0) s["specimen"]["genesis_kn_MN_per_m"] = p.genesis_kn_MN_per_m;
  return s;
}

ContactPoint contact_point(const json& scene) {
  const json r = resolve_scene(scene);
  const json& c = r.at("contact");
  return {c.at("kn_MN_per_m").get<double>(),
          c.at("ks_MN_per_m").get<double>(),
          c.at("nb_N").get<double>(),
          c.at("sb_N").get<double>(),
          r.at("specimen").at("genesis_pressure_GPa").get<double>(),
          r.at("specimen").value("genesis_kn_MN_per_m", c.at("kn_MN_per_m").get<double>())};
}

Properties default_tolerances() { return {0.02, 0.01, 0.03, 0.03}; }

namespace {

// Search variables (x = log of each) and the targets they answer to.
enum Var : std::size_t { vKn = 0, vA = 1, vNb = 2, vR = 3 };

std::array<double, 4> to_x(const ContactPoint& p) {
  return {std::log(p.kn_MN_per_m), std::log(p.ks_MN_per_m / p.kn_MN_per_m), std::log(p.nb_N),
          std::log(p.sb_N / p.nb_N)};
}

ContactPoint from_x(const std::array<double, 4>& x, const ContactPoint& start) {
  ContactPoint p;
  p.kn_MN_per_m = std::exp(x[vKn]);
  p.ks_MN_per_m = std::exp(x[vA]) * p.kn_MN_per_m;
  p.nb_N = std::exp(x[vNb]);
  p.sb_N = std::exp(x[vR]) * p.nb_N;
  p.genesis_pressure_GPa = start.genesis_pressure_GPa;  // one packing for every point
  p.genesis_kn_MN_per_m = start.genesis_kn_MN_per_m;
  return p;
}

// The analytic scalings (no table): E ~ kn (+ 0.25 log a), nu Voigt-type (1 - a) / (4 + a), UCS and
// TS ~ nb, UCS / TS ~ r^0.3.
Slopes analytic_slopes(const ContactPoint& p) {
  const double a = p.ks_MN_per_m / p.kn_MN_per_m;
  Slopes d{};
  d[kE * 4 + vKn] = 1.0;
  d[kE * 4 + vA] = 0.25;
  d[kNu * 4 + vA] = -5.0 * a / ((4.0 + a) * (4.0 + a));
  d[kUcs * 4 + vNb] = 1.0;
  d[kUcs * 4 + vR] = 0.3;
  d[kTs * 4 + vNb] = 1.0;
  return d;
}

// The search's rows: log E, nu, the strength level (log UCS, log TS, or the mean of both logs when
// both are targets) and, with both, log UCS/TS. Each has one parameter that answers it: kn, a, nb, r.
enum Row : std::size_t { rE = 0, rNu = 1, rStrength = 2, rRatio = 3 };

double row_value(std::size_t row, const Properties& t, const Properties& v) {
  switch (row) {
    case rE:
      return std::log(v[kE]);
    case rNu:
      return v[kNu];
    case rStrength:
      if (given(t[kUcs]) && given(t[kTs])) return 0.5 * (std::log(v[kUcs]) + std::log(v[kTs]));
      return std::log(given(t[kUcs]) ? v[kUcs] : v[kTs]);
    default:
      return std::log(v[kUcs] / v[kTs]);
  }
}

double row_slope(std::size_t row, const Properties& t, const Slopes& d, std::size_t var) {
  switch (row) {
    case rE:
      return d[kE * 4 + var];
    case rNu:
      return d[kNu * 4 + var];
    case rStrength:
      if (given(t[kUcs]) && given(t[kTs])) return 0.5 * (d[kUcs * 4 + var] + d[kTs * 4 + var]);
      return d[(given(t[kUcs]) ? kUcs : kTs) * 4 + var];
    default:
      return d[kUcs * 4 + var] - d[kTs * 4 + var];
  }
}

// The entries of d y / d x the search learns (Schubert's sparse Broyden update); the rest stay
// the first Jacobian's. On one packing E is kn times a function of a and the strength level nb
// times a function of a and r (those unit slopes are kept, not learned from noisy points); nu
// answers a alone; neither E nor nu sees the bond strengths below the first break.
bool allowed(std::size_t row, std::size_t var) {
  if (row == rE || row == rNu) return var == vA;
  return var == vA || var == vR;
}

std::string num(double v, int digits) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

}  // namespace

CalibrationResult calibrate_search(const ContactPoint& start, const CalibrationSpec& spec, const MeasureFn& measure,
                                   const std::function<void(const CalibrationStep&)>& on_step) {
  const Properties& t = spec.targets;
  std::vector<std::size_t> rows, vars;  // the search's rows (y) and the parameters that answer them (x)
  if (given(t[kE])) rows.push_back(rE);
  if (given(t[kNu])) rows.push_back(rNu);
  if (given(t[kUcs]) || given(t[kTs])) rows.push_back(rStrength);
  if (given(t[kUcs]) && given(t[kTs])) rows.push_back(rRatio);
  if (given(t[kE])) vars.push_back(vKn);
  if (given(t[kNu])) vars.push_back(vA);
  if (given(t[kUcs]) || given(t[kTs])) vars.push_back(vNb);
  if (given(t[kUcs]) && given(t[kTs])) vars.push_back(vR);
  const std::size_t n = rows.size();  // == vars.size()
  const RatioBounds& b = spec.bounds;
  const double lo[4] = {-1e300, std::log(b.a_lo), -1e300, std::log(b.r_lo)};
  const double hi[4] = {1e300, std::log(b.a_hi), 1e300, std::log(b.r_hi)};

  std::array<double, 4> x = to_x(start);
  for (std::size_t v : {vA, vR}) x[v] = std::clamp(x[v], lo[v], hi[v]);
  const Slopes s0 = spec.slopes ? spec.slopes(from_x(x, start)) : analytic_slopes(from_x(x, start));
  std::vector<double> J(n * n);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) J[i * n + j] = row_slope(rows[i], t, s0, vars[j]);

  CalibrationResult result;
  std::vector<double> last_dx(n, 0.0), last_y(n, 0.0);
  for (int it = 0; it < spec.max_iterations; ++it) {
    CalibrationStep step;
    step.point = from_x(x, start);
    step.measured = measure(step.point);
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
      y[i] = row_value(rows[i], t, step.measured);
      r[i] = row_value(rows[i], t, t) - y[i];
    }
    // Broyden's update, row by row on the entries allowed() names: a row updated on all entries
    // would learn the packing noise of the strengths into E.
    if (it > 0)
      for (std::size_t i = 0; i < n; ++i) {
        double jx = 0.0, xx = 0.0;
        for (std::size_t j = 0; j < n; ++j) {
          jx += J[i * n + j] * last_dx[j];
          if (allowed(rows[i], vars[j])) xx += last_dx[j] * last_dx[j];
        }
        if (xx < 1e-14) continue;
        const double miss = (y[i] - last_y[i]) - jx;
        for (std::size_t j = 0; j < n; ++j)
          if (allowed(rows[i], vars[j])) J[i * n + j] += miss * last_dx[j] / xx;
      }
    // J dx = r by Gaussian elimination with partial pivoting (n <= 4).
    std::vector<double> A = J, rhs = r, dx(n, 0.0);
    bool singular = false;
    for (std::size_t c = 0; c < n && !singular; ++c) {
      std::size_t piv = c;
      for (std::size_t i = c + 1; i < n; ++i)
        if (std::abs(A[i * n + c]) > std::abs(A[piv * n + c])) piv = i;
      if (std::abs(A[piv * n + c]) < 1e-9) {
        singular = true;
        break;
      }
      for (std::size_t j = 0; j < n; ++j) std::swap(A[c * n + j], A[piv * n + j]);
      std::swap(rhs[c], rhs[piv]);
      for (std::size_t i = c + 1; i < n; ++i) {
        const double f = A[i * n + c] / A[c * n + c];
        for (std::size_t j = c; j < n; ++j) A[i * n + j] -= f * A[c * n + j];
        rhs[i] -= f * rhs[c];
      }
    }
    if (singular) break;
    for (std::size_t c = n; c-- > 0;) {
      double v = rhs[c];
      for (std::size_t j = c + 1; j < n; ++j) v -= A[c * n + j] * dx[j];
      dx[c] = v / A[c * n + c];
    }
    // At most a factor 4 in kn and nb and 2 in a and r per step (the map is only locally linear;
    // each clamped alone, so a flat direction does not stall the others).
    for (std::size_t j = 0; j < n; ++j) {
      const double cap = vars[j] == vKn || vars[j] == vNb ? std::log(4.0) : std::log(2.0);
      dx[j] = std::clamp(dx[j], -cap, cap);
    }
    // The bounds of a and r. A point measured on a bound whose step leads further out says the
    // target is beyond what the bonded model gives there: stop and say by how much.
    for (std::size_t j = 0; j < n; ++j) {
      const std::size_t v = vars[j];
      if (v != vA && v != vR) continue;
      const bool at_lo = x[v] <= lo[v] + 1e-12, at_hi = x[v] >= hi[v] - 1e-12;
      if ((at_lo && dx[j] < 0.0) || (at_hi && dx[j] > 0.0)) {
        // Only where this point is the farthest the search has come towards the target (nu, or
        // UCS/TS): on a coarse packing the response is not monotone, and a nearer point inside the
        // bounds is tried again from the best point's value instead.
        auto q = [&](const CalibrationStep& c) {
          return v == vA ? c.measured[kNu] : c.measured[kUcs] / c.measured[kTs];
        };
        const double want = v == vA ? t[kNu] : t[kUcs] / t[kTs];
        const double sign = want > q(step) ? 1.0 : -1.0;
        bool farthest = true;
        for (const CalibrationStep& c : result.steps)
          if (sign * q(c) > sign * q(step) + 1e-12) farthest = false;
        if (!farthest) {
          const double back = to_x(result.steps[result.best].point)[v];
          dx[j] = back - x[v];
          continue;
        }
        const double bound = std::exp(x[v]);
        if (v == vA)
          result.unreachable =
              "nu=" + num(t[kNu], 3) + " is out of the contact-bonded model's reach: at ks/kn = " + num(bound, 3) +
              " (its " + (at_lo ? "lower" : "upper") + " bound) nu is " + num(step.measured[kNu], 3) + ", " +
              num(std::abs(step.errors[kNu]), 3) + " " + (step.errors[kNu] < 0 ? "below" : "above") + " the target";
        else
          result.unreachable = "UCS_MPa/TS_MPa=" + num(t[kUcs] / t[kTs], 2) +
                               " is out of the contact-bonded model's reach: at sb/nb = " + num(bound, 2) + " (its " +
                               (at_lo ? "lower" : "upper") + " bound) UCS/TS is " +
                               num(step.measured[kUcs] / step.measured[kTs], 2) + ", the target " +
                               num(t[kUcs] / t[kTs] / (step.measured[kUcs] / step.measured[kTs]), 2) + "x that";
        return result;
      }
    }
    for (std::size_t j = 0; j < n; ++j) {
      const std::size_t v = vars[j];
      const double moved = std::clamp(x[v] + dx[j], lo[v], hi[v]);
      dx[j] = moved - x[v];
      x[v] = moved;
    }
    double moved = 0.0;
    for (double v : dx) moved = std::max(moved, std::abs(v));
    if (moved < 1e-12) break;  // nowhere left to go: the best point stands
    last_dx = dx;
    last_y = y;
  }
  return result;
}

json with_block(const json& scene, const json& block) {
  json s = scene;
  for (const char* part : {"specimen", "contact"})
    if (block.contains(part))
      for (const auto& [key, value] : block.at(part).items()) s[part][key] = value;
  return s;
}

CalibrationResult calibrate_to_target(const json& scene_in, const CalibrationOptions& o) {
  if (o.max_iterations < 1)
    throw std::invalid_argument("calibrate_to_target: max_iterations " + std::to_string(o.max_iterations) +
                                ": expected >= 1");
  const ScalingTable& table = scaling_table();
  const std::string reach = table_reach(table, o.targets, o.moduli, o.strain);
  if (!reach.empty()) throw CalibrationUnreachable(reach);
  json scene = scene_in;
  // The rock's own E and nu for what the scene's analysis reads of them (the rate law's wave speed,
  // the Brazilian strain rate), unless the scene gives them.
  if (!scene.contains("contact") || !scene["contact"].is_object()) scene["contact"] = json::object();
  if (given(o.targets[kE]) && !scene["contact"].contains("rock_modulus_GPa"))
    scene["contact"]["rock_modulus_GPa"] = o.targets[kE];
  if (given(o.targets[kNu]) && !scene["contact"].contains("rock_poisson"))
    scene["contact"]["rock_poisson"] = o.targets[kNu];
  const json resolved = resolve_scene(scene);
  const json& sp = resolved.at("specimen");
  TableGeometry g;
  g.scale = sp.at("resolution_scale").get<double>();
  g.r_mean_m = 0.5 * (sp.at("radius_min_mm").get<double>() + sp.at("radius_max_mm").get<double>()) * 1e-3 * g.scale;
  CalibrationSpec spec;
  spec.targets = o.targets;
  spec.tolerances = o.tolerances;
  spec.max_iterations = o.max_iterations;
  spec.slopes = [&](const ContactPoint& p) { return table_slopes(table, o.moduli, o.strain, p); };
  const ContactPoint start = table_start(table, o.targets, o.moduli, o.strain, g, contact_point(scene), spec.bounds);
  std::vector<StaticTests> measured;
  const auto run = o.run_tests ? o.run_tests : std::function<StaticTests(const json&)>([](const json& s) {
    return run_static_tests(s, RunOptions{}, RunOptions{});
  });
  const MeasureFn measure = [&](const ContactPoint& p) {
    measured.push_back(run(with_contact(scene, p)));
    return static_properties(measured.back(), o.moduli, o.strain);
  };
  CalibrationResult r = calibrate_search(start, spec, measure, o.on_step);
  const ContactPoint& best = r.steps[r.best].point;
  const json final_scene = with_contact(scene, best);
  json specimen = final_scene.value("specimen", json::object());
  specimen["genesis_pressure_GPa"] = best.genesis_pressure_GPa;
  specimen["genesis_kn_MN_per_m"] = best.genesis_kn_MN_per_m;
  specimen["resolution_scale"] = g.scale;
  json contact = final_scene.at("contact");
  contact["friction"] = resolved.at("contact").at("friction");
  r.block = {{"specimen", specimen}, {"contact", contact}};
  const StaticTests& bt = measured[r.best];
  json all;
  for (Moduli m : {Moduli::tangent50, Moduli::elastic, Moduli::secant50})
    for (StrainMeasure st : {StrainMeasure::gauge, StrainMeasure::platen})
      for (std::size_t k : {kE, kNu}) {
        const std::string key = modulus_key(k, m, st);
        all[key] = bt.ucs.value(key, json());
      }
  all["UCS_MPa"] = bt.ucs.at("peak_stress_MPa");
  all["TS_MPa"] = bt.brazilian.at("peak_stress_MPa");
  all["platen_to_gauge_strain"] = bt.ucs.value("platen_to_gauge_strain", json());
  all["particles"] = bt.ucs.value("particles", json());
  r.best_tests = all;
  return r;
}

}  // namespace shpb::solver
