// The calibration search (calibrate.hpp calibrate_search): the structured secant steps and the NLopt
// derivative-free methods, alone or the secant first and NLopt from its best point once the steps
// stall. All of them work in x = (log kn, log a, log nb, log r) inside the same bounds, count the
// same points against max_iterations and stop at the first point within tolerance; a search held
// by a bound of a or r says which target and by how much (CalibrationResult::unreachable).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <map>
#include <stdexcept>

#include <nlopt.hpp>

#include "solver/calibrate.hpp"

namespace shpb::solver {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool given(double v) { return !std::isnan(v); }

double error_of(std::size_t k, double measured, double target) {
  return k == kNu ? measured - target : (measured - target) / target;
}

// Search variables (x = log of each) and the targets they answer to.
enum Var : std::size_t { vKn = 0, vA = 1, vNb = 2, vR = 3 };
using X = std::array<double, 4>;

X to_x(const ContactPoint& p) {
  return {std::log(p.kn_MN_per_m), std::log(p.ks_MN_per_m / p.kn_MN_per_m), std::log(p.nb_N),
          std::log(p.sb_N / p.nb_N)};
}

ContactPoint from_x(const X& x, const ContactPoint& start) {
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

// The tolerance of a row in its own units (log for E and the strengths, absolute for nu).
double row_tolerance(std::size_t row, const Properties& t, const Properties& tol) {
  switch (row) {
    case rE:
      return tol[kE];
    case rNu:
      return tol[kNu];
    case rStrength:
      if (given(t[kUcs]) && given(t[kTs])) return std::min(tol[kUcs], tol[kTs]);
      return tol[given(t[kUcs]) ? kUcs : kTs];
    default:
      return tol[kUcs] + tol[kTs];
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

nlopt::algorithm nlopt_algorithm(Search s) {
  switch (s) {
    case Search::bobyqa:
      return nlopt::LN_BOBYQA;
    case Search::sbplx:
      return nlopt::LN_SBPLX;
    default:
      return nlopt::LN_COBYLA;
  }
}

// One search: the problem (rows, variables, bounds), the points measured so far and the phases.
class Searcher {
 public:
  Searcher(const ContactPoint& start, const CalibrationSpec& spec, const MeasureFn& measure,
           const std::function<void(const CalibrationStep&)>& on_step)
      : start_(start), spec_(spec), measure_(measure), on_step_(on_step), t_(spec.targets) {
    if (given(t_[kE])) rows_.push_back(rE), vars_.push_back(vKn);
    if (given(t_[kNu])) rows_.push_back(rNu), vars_.push_back(vA);
    if (given(t_[kUcs]) || given(t_[kTs])) rows_.push_back(rStrength), vars_.push_back(vNb);
    if (given(t_[kUcs]) && given(t_[kTs])) rows_.push_back(rRatio), vars_.push_back(vR);
    const RatioBounds& b = spec.bounds;
    lo_ = {-1e300, std::log(b.a_lo), -1e300, std::log(b.r_lo)};
    hi_ = {1e300, std::log(b.a_hi), 1e300, std::log(b.r_hi)};
    x0_ = to_x(start);
    for (std::size_t v : {vA, vR}) x0_[v] = std::clamp(x0_[v], lo_[v], hi_[v]);
    const Slopes s0 = spec.slopes ? spec.slopes(from_x(x0_, start)) : analytic_slopes(from_x(x0_, start));
    const std::size_t n = rows_.size();
    J0_.assign(n * n, 0.0);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j < n; ++j) J0_[i * n + j] = row_slope(rows_[i], t_, s0, vars_[j]);
  }

  CalibrationResult run() {
    const bool stalled = spec_.search == Search::secant ? secant() : false;
    if (spec_.search != Search::secant) nlopt_phase(spec_.search, x0_);
    else if (stalled && spec_.after_stall != Search::secant && !done())
      nlopt_phase(spec_.after_stall, to_x(r_.steps[r_.best].point));
    return r_;
  }

 private:
  const ContactPoint start_;
  const CalibrationSpec& spec_;
  const MeasureFn& measure_;
  const std::function<void(const CalibrationStep&)>& on_step_;
  const Properties& t_;
  std::vector<std::size_t> rows_, vars_;  // the search's rows (y) and the parameters that answer them (x)
  X lo_{}, hi_{}, x0_{};
  std::vector<double> J0_;
  CalibrationResult r_;

  bool done() const {
    return r_.converged || !r_.unreachable.empty() || static_cast<int>(r_.steps.size()) >= spec_.max_iterations;
  }

  const CalibrationStep& evaluate(const X& x) {
    CalibrationStep step;
    step.point = from_x(x, start_);
    step.measured = measure_(step.point);
    for (std::size_t k = 0; k < 4; ++k) {
      step.errors[k] = given(t_[k]) ? error_of(k, step.measured[k], t_[k]) : kNaN;
      if (given(t_[k])) step.distance = std::max(step.distance, std::abs(step.errors[k]) / spec_.tolerances[k]);
    }
    r_.steps.push_back(step);
    if (on_step_) on_step_(step);
    if (step.distance < r_.steps[r_.best].distance) r_.best = r_.steps.size() - 1;
    if (step.distance <= 1.0) {
      r_.converged = true;
      r_.best = r_.steps.size() - 1;
    }
    return r_.steps.back();
  }

  // The quantity a bound of variable v holds back (nu for a, UCS/TS for r) and its target.
  double held(std::size_t v, const CalibrationStep& c) const {
    return v == vA ? c.measured[kNu] : c.measured[kUcs] / c.measured[kTs];
  }
  double wanted(std::size_t v) const { return v == vA ? t_[kNu] : t_[kUcs] / t_[kTs]; }

  // Whether `step` has come farthest of all points towards the target of variable v.
  bool farthest(std::size_t v, const CalibrationStep& step) const {
    const double sign = wanted(v) > held(v, step) ? 1.0 : -1.0;
    for (const CalibrationStep& c : r_.steps)
      if (sign * held(v, c) > sign * held(v, step) + 1e-12) return false;
    return true;
  }

  void set_unreachable(std::size_t v, const X& x, bool at_lo, const CalibrationStep& step) {
    const double bound = std::exp(x[v]);
    if (v == vA)
      r_.unreachable =
          "nu=" + num(t_[kNu], 3) + " is out of the contact-bonded model's reach: at ks/kn = " + num(bound, 3) +
          " (its " + (at_lo ? "lower" : "upper") + " bound) nu is " + num(step.measured[kNu], 3) + ", " +
          num(std::abs(step.errors[kNu]), 3) + " " + (step.errors[kNu] < 0 ? "below" : "above") + " the target";
    else
      r_.unreachable = "UCS_MPa/TS_MPa=" + num(t_[kUcs] / t_[kTs], 2) +
                       " is out of the contact-bonded model's reach: at sb/nb = " + num(bound, 2) + " (its " +
                       (at_lo ? "lower" : "upper") + " bound) UCS/TS is " +
                       num(step.measured[kUcs] / step.measured[kTs], 2) + ", the target " +
                       num(t_[kUcs] / t_[kTs] / (step.measured[kUcs] / step.measured[kTs]), 2) + "x that";
  }

  // The bounded Broyden steps. Returns true when they stall (no step left, or no better point in
  // spec.stall_points points), false when they end converged, on a bound or out of points.
  bool secant() {
    const std::size_t n = rows_.size();
    std::vector<double> J = J0_, last_dx(n, 0.0), last_y(n, 0.0);
    X x = x0_;
    int since_best = 0;
    for (int it = 0; it < spec_.max_iterations; ++it) {
      const std::size_t best_before = r_.best;
      const CalibrationStep step = evaluate(x);
      if (r_.converged) return false;
      since_best = it > 0 && r_.best == best_before ? since_best + 1 : 0;
      if (spec_.after_stall != Search::secant && since_best >= spec_.stall_points) return true;
      std::vector<double> y(n), res(n);
      for (std::size_t i = 0; i < n; ++i) {
        y[i] = row_value(rows_[i], t_, step.measured);
        res[i] = row_value(rows_[i], t_, t_) - y[i];
      }
      // Broyden's update, row by row on the entries allowed() names: a row updated on all entries
      // would learn the packing noise of the strengths into E.
      if (it > 0)
        for (std::size_t i = 0; i < n; ++i) {
          double jx = 0.0, xx = 0.0;
          for (std::size_t j = 0; j < n; ++j) {
            jx += J[i * n + j] * last_dx[j];
            if (allowed(rows_[i], vars_[j])) xx += last_dx[j] * last_dx[j];
          }
          if (xx < 1e-14) continue;
          const double miss = (y[i] - last_y[i]) - jx;
          for (std::size_t j = 0; j < n; ++j)
            if (allowed(rows_[i], vars_[j])) J[i * n + j] += miss * last_dx[j] / xx;
        }
      // J dx = res by Gaussian elimination with partial pivoting (n <= 4).
      std::vector<double> A = J, rhs = res, dx(n, 0.0);
      for (std::size_t c = 0; c < n; ++c) {
        std::size_t piv = c;
        for (std::size_t i = c + 1; i < n; ++i)
          if (std::abs(A[i * n + c]) > std::abs(A[piv * n + c])) piv = i;
        if (std::abs(A[piv * n + c]) < 1e-9) return true;  // singular: the secant has no step
        for (std::size_t j = 0; j < n; ++j) std::swap(A[c * n + j], A[piv * n + j]);
        std::swap(rhs[c], rhs[piv]);
        for (std::size_t i = c + 1; i < n; ++i) {
          const double f = A[i * n + c] / A[c * n + c];
          for (std::size_t j = c; j < n; ++j) A[i * n + j] -= f * A[c * n + j];
          rhs[i] -= f * rhs[c];
        }
      }
      for (std::size_t c = n; c-- > 0;) {
        double v = rhs[c];
        for (std::size_t j = c + 1; j < n; ++j) v -= A[c * n + j] * dx[j];
        dx[c] = v / A[c * n + c];
      }
      // At most a factor 4 in kn and nb and 2 in a and r per step (the map is only locally linear;
      // each clamped alone, so a flat direction does not stall the others).
      for (std::size_t j = 0; j < n; ++j) {
        const double cap = vars_[j] == vKn || vars_[j] == vNb ? std::log(4.0) : std::log(2.0);
        dx[j] = std::clamp(dx[j], -cap, cap);
      }
      // The bounds of a and r. A point measured on a bound whose step leads further out says the
      // target is beyond what the bonded model gives there: stop and say by how much.
      for (std::size_t j = 0; j < n; ++j) {
        const std::size_t v = vars_[j];
        if (v != vA && v != vR) continue;
        const bool at_lo = x[v] <= lo_[v] + 1e-12, at_hi = x[v] >= hi_[v] - 1e-12;
        if ((at_lo && dx[j] < 0.0) || (at_hi && dx[j] > 0.0)) {
          // Only where this point is the farthest the search has come towards the target (nu, or
          // UCS/TS): on a coarse packing the response is not monotone, and a nearer point inside
          // the bounds is tried again from the best point's value instead.
          if (!farthest(v, step)) {
            dx[j] = to_x(r_.steps[r_.best].point)[v] - x[v];
            continue;
          }
          set_unreachable(v, x, at_lo, step);
          return false;
        }
      }
      double moved = 0.0;
      for (std::size_t j = 0; j < n; ++j) {
        const std::size_t v = vars_[j];
        const double to = std::clamp(x[v] + dx[j], lo_[v], hi_[v]);
        dx[j] = to - x[v];
        x[v] = to;
        moved = std::max(moved, std::abs(dx[j]));
      }
      if (moved < 1e-12) return true;  // nowhere left to go
      last_dx = dx;
      last_y = y;
    }
    return false;
  }

  // NLopt from x_from on the residuals scaled by their tolerances, sum over the targets of
  // (log(measured / target) / tolerance)^2 (nu: (measured - target) / tolerance), in variables
  // scaled so that a unit step moves each row by about nlopt_step (4) tolerances on the table's slopes. kn and
  // nb stay within x16 of x_from. Ends at the first point within tolerance or when the points run
  // out; then, not converged, the best point on a bound that holds its target back says so.
  void nlopt_phase(Search method, const X& x_from) {
    const std::size_t n = vars_.size();
    const int budget = spec_.max_iterations - static_cast<int>(r_.steps.size());
    if (budget <= 0 || n == 0) return;
    std::vector<double> h(n), u_lo(n), u_hi(n), u(n, 0.0);
    for (std::size_t j = 0; j < n; ++j) {
      const std::size_t v = vars_[j];
      const double slope = std::max(std::abs(J0_[j * n + j]), 1e-3);
      const double cap = v == vKn || v == vNb ? std::log(4.0) : std::log(2.0);
      h[j] = std::min(spec_.nlopt_step * row_tolerance(rows_[j], t_, spec_.tolerances) / slope, cap);
      const double l = v == vKn || v == vNb ? x_from[v] - std::log(16.0) : lo_[v];
      const double hgh = v == vKn || v == vNb ? x_from[v] + std::log(16.0) : hi_[v];
      // The start inside its own bounds: x_from comes through the exp/log of a ContactPoint and may lie
      // an ulp outside lo_/hi_ (a point on the ks/kn bound), and NLopt refuses a start outside them.
      u_lo[j] = std::min(0.0, (l - x_from[v]) / h[j]);
      u_hi[j] = std::max(0.0, (hgh - x_from[v]) / h[j]);
    }
    std::map<std::vector<double>, double> cache;  // NLopt may ask for a point again (its start)
    std::exception_ptr failure;
    auto objective = [&](const std::vector<double>& uu) {
      X x = x_from;
      for (std::size_t j = 0; j < n; ++j) x[vars_[j]] = x_from[vars_[j]] + h[j] * std::clamp(uu[j], u_lo[j], u_hi[j]);
      std::vector<double> key(x.begin(), x.end());
      if (const auto it = cache.find(key); it != cache.end()) return it->second;
      const CalibrationStep* step = nullptr;
      // The start of the NLopt phase after the secant is its best point, already measured.
      for (const CalibrationStep& c : r_.steps)
        if (to_x(c.point) == x) step = &c;
      if (!step) {
        if (done()) throw nlopt::forced_stop();
        try {
          step = &evaluate(x);
        } catch (...) {
          failure = std::current_exception();
          throw nlopt::forced_stop();
        }
      }
      double f = 0.0;
      for (std::size_t k = 0; k < 4; ++k)
        if (given(t_[k])) {
          const double e = k == kNu ? step->measured[k] - t_[k] : std::log(step->measured[k] / t_[k]);
          f += (e / spec_.tolerances[k]) * (e / spec_.tolerances[k]);
        }
      cache[key] = f;
      if (r_.converged) throw nlopt::forced_stop();
      return f;
    };
    nlopt::opt opt(nlopt_algorithm(method), static_cast<unsigned>(n));
    opt.set_lower_bounds(u_lo);
    opt.set_upper_bounds(u_hi);
    opt.set_initial_step(std::vector<double>(n, 1.0));
    opt.set_xtol_abs(1e-3);
    opt.set_maxeval(budget + 1);  // + 1: the start may be a point the secant measured
    using Objective = decltype(objective);
    opt.set_min_objective([](const std::vector<double>& uu, std::vector<double>&,
                             void* data) { return (*static_cast<Objective*>(data))(uu); },
                          &objective);
    double fmin = 0.0;
    try {
      opt.optimize(u, fmin);
    } catch (const nlopt::forced_stop&) {
    } catch (const nlopt::roundoff_limited&) {}
    if (failure) std::rethrow_exception(failure);
    if (r_.converged) return;
    // Held by a bound: the best point lies on a bound of a or r, its target lies further out and no
    // point has come nearer to it.
    const CalibrationStep& best = r_.steps[r_.best];
    const X xb = to_x(best.point);
    for (std::size_t v : {vA, vR}) {
      if (std::find(vars_.begin(), vars_.end(), v) == vars_.end()) continue;
      const bool at_lo = xb[v] <= lo_[v] + 1e-9, at_hi = xb[v] >= hi_[v] - 1e-9;
      // a: nu falls as a rises; r: UCS/TS rises with r.
      const double out = (wanted(v) - held(v, best)) * (v == vA ? -1.0 : 1.0);
      if (((at_lo && out < 0.0) || (at_hi && out > 0.0)) && farthest(v, best)) {
        set_unreachable(v, xb, at_lo, best);
        return;
      }
    }
  }
};

}  // namespace

const char* search_name(Search s) {
  switch (s) {
    case Search::secant:
      return "secant";
    case Search::cobyla:
      return "cobyla";
    case Search::bobyqa:
      return "bobyqa";
    case Search::sbplx:
      return "sbplx";
  }
  return "";
}

CalibrationResult calibrate_search(const ContactPoint& start, const CalibrationSpec& spec, const MeasureFn& measure,
                                   const std::function<void(const CalibrationStep&)>& on_step) {
  return Searcher(start, spec, measure, on_step).run();
}

}  // namespace shpb::solver
