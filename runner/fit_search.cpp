// runner/fit_search: the search (bracket and false position for one parameter and one target,
// NLopt otherwise), the interval, the hold-out predictions and the correction step at another
// resolution scale; the Student t quantile. See fit.hpp.
#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>

#include <Eigen/Dense>
#include <nlopt.hpp>

#include "runner/fit.hpp"
#include "runner/fit_util.hpp"
#include "runner/study.hpp"

namespace shpb::runner::fit {

using detail::num;
using detail::round4;
using nlohmann::json;

double student_t(double confidence, int dof) {
  if (dof < 1 || !(confidence > 0 && confidence < 1)) return NAN;
  // Solve P(|T| < t) = confidence by bisection on the regularized incomplete beta function:
  // P(|T| > t) = I_{dof / (dof + t^2)}(dof / 2, 1 / 2), evaluated by Simpson integration of the
  // density (smooth for the t range needed).
  const double nu = dof;
  const double c = std::exp(std::lgamma((nu + 1) / 2) - std::lgamma(nu / 2)) / std::sqrt(nu * M_PI);
  const auto cdf_two_sided = [&](double t) {  // P(|T| < t)
    const int n = 2000;
    const double h = t / n;
    double s = 0;
    for (int i = 0; i <= n; ++i) {
      const double x = i * h;
      const double f = c * std::pow(1 + x * x / nu, -(nu + 1) / 2);
      s += (i == 0 || i == n ? 1 : (i % 2 ? 4 : 2)) * f;
    }
    return 2 * s * h / 3;
  };
  double lo = 0, hi = 1000;
  for (int k = 0; k < 100; ++k) {
    const double mid = 0.5 * (lo + hi);
    (cdf_two_sided(mid) < confidence ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

namespace {

class Fitter {
 public:
  Fitter(const FitSpec& spec, const FitOptions& options, const Evaluate& evaluate, const Progress& progress)
      : spec_(spec), evaluate_(evaluate), progress_(progress) {
    std::set<size_t> held(options.hold_out.begin(), options.hold_out.end());
    for (size_t i = 0; i < spec.targets.size(); ++i) {
      if (held.count(i) || spec.targets[i].hold_out) held_.push_back(i);
      else fitted_.push_back(i);
    }
    for (size_t h : options.hold_out)
      if (h >= spec.targets.size())
        throw std::invalid_argument("--hold-out " + std::to_string(h) + ": the fit has targets 0 to " +
                                    std::to_string(spec.targets.size() - 1));
    if (fitted_.empty()) throw std::invalid_argument("every target is held out: nothing to fit");
    correct_at_ = options.correct_at_scale;
  }

  FitResult run() {
    if (spec_.parameters.size() == 1 && fitted_.size() == 1 && spec_.targets[fitted_[0]].rms_weight == 0)
      bracket_search();
    else nlopt_search();
    finish();
    return std::move(r_);
  }

 private:
  const FitSpec& spec_;
  const Evaluate& evaluate_;
  const Progress& progress_;
  std::vector<size_t> fitted_, held_;
  std::optional<double> correct_at_;
  FitResult r_;
  int iteration_ = 0;

  // The seed mean of a record target's transmitted-wave RMS (a run without it cannot be fitted on it).
  double rms_of(const PointStat& s, size_t target) const {
    if (!std::isfinite(s.rms_mean))
      throw std::runtime_error("target '" + spec_.targets[target].label +
                               "' weighs the transmitted RMS, but its runs report none (record-driven runs do)");
    return s.rms_mean;
  }

  double combined_se(const PointStat& s, size_t target) const {
    const double sd = spec_.targets[target].sd;
    return std::isfinite(s.se) ? std::sqrt(s.se * s.se + sd * sd) : (sd > 0 ? sd : NAN);
  }

  // One study: every candidate on `targets`; returns the stats per candidate.
  std::vector<std::vector<PointStat>> measure(const std::string& purpose, std::vector<std::vector<double>> candidates,
                                              const std::vector<size_t>& targets, const json& override = nullptr) {
    for (auto& x : candidates)
      for (double& v : x) v = round4(v);
    ++iteration_;
    const json study =
        iteration_study(spec_, purpose + " " + std::to_string(iteration_), candidates, targets, override);
    const auto [id, rows] = evaluate_(study);
    ++r_.studies;
    auto stats = read_study(spec_, rows, candidates, targets);
    for (size_t c = 0; c < candidates.size(); ++c) {
      Measured m{iteration_, purpose, id, candidates[c], targets, stats[c], override};
      r_.points.push_back(m);
      if (progress_) progress_(r_.points.back(), spec_);
    }
    return stats;
  }

  // --- one parameter, one target ---
  struct P {
    double x, f, se;  // f = mean - value
    PointStat stat;
  };

  void bracket_search() {
    r_.method = "bracket, then safeguarded false position on the seed mean";
    const Parameter& par = spec_.parameters[0];
    const size_t t = fitted_[0];
    const double value = spec_.targets[t].value;
    std::vector<double> start = par.start;
    if (start.empty()) start = {par.min + 0.05 * (par.max - par.min), par.min + 0.2 * (par.max - par.min)};
    std::vector<P> pts;
    const auto add = [&](const std::vector<double>& xs) {
      std::vector<std::vector<double>> c;
      for (double x : xs) c.push_back({x});
      const auto stats = measure("search", c, {t});
      for (size_t i = 0; i < xs.size(); ++i)
        pts.push_back({round4(xs[i]), stats[i][0].mean - value, combined_se(stats[i][0], t), stats[i][0]});
      std::sort(pts.begin(), pts.end(), [](const P& a, const P& b) { return a.x < b.x; });
    };
    add(start);
    double dir = 1;  // the mean grows with x (measured from the first two distinct points; default up)
    if (pts.size() >= 2 && pts.back().f < pts.front().f) dir = -1;
    const auto known = [&](double x) {
      for (const auto& p : pts)
        if (round4(x) == p.x) return true;
      return false;
    };
    const auto tol = [&](const P& p) {
      return std::max(spec_.rel_tol * std::abs(value), std::isfinite(p.se) ? p.se : 0.0);
    };
    r_.stop_reason = "the iteration limit (" + std::to_string(spec_.max_iterations) + ") was reached";
    while (true) {
      const P* best = &pts[0];
      for (const auto& p : pts)
        if (std::abs(p.f) < std::abs(best->f)) best = &p;
      if (std::abs(best->f) <= tol(*best)) {
        r_.converged = true;
        r_.stop_reason =
            "the residual " + num(best->f, 3) + " is within max(rel_tol x target, s.e.) = " + num(tol(*best), 3);
        break;
      }
      if (iteration_ >= spec_.max_iterations) break;
      // A bracket: adjacent measured points on either side of the target (the first such pair).
      const P* lo = nullptr;
      const P* hi = nullptr;
      for (size_t i = 0; i + 1 < pts.size() && !lo; ++i)
        if ((pts[i].f < 0) != (pts[i + 1].f < 0)) lo = &pts[i], hi = &pts[i + 1];
      double next = NAN;
      if (lo) {
        const double w = hi->x - lo->x, slope = (hi->f - lo->f) / w;
        const double se = std::isfinite(best->se) ? best->se : 0.0;
        const double hw = student_or_one() * se / std::abs(slope);
        if (w < hw) {
          r_.converged = true;
          r_.stop_reason = "the bracket [" + num(lo->x, 4) + ", " + num(hi->x, 4) +
                           "] is narrower than the interval (+-" + num(hw, 3) + ")";
          break;
        }
        next = std::clamp(lo->x - lo->f / slope, lo->x + 0.1 * w, hi->x - 0.1 * w);
      } else if (dir * pts.back().f < 0) {  // every point on the low side: larger x
        const P& b = pts.back();
        if (b.x >= par.max) {
          r_.stop_reason = "not reachable: at the upper bound " + num(par.max) + " the seed mean is " +
                           num(b.stat.mean, 4) + ", the target " + num(value, 4);
          break;
        }
        const double span = b.x - par.min > 0 ? b.x - par.min : 0.05 * (par.max - par.min);
        next = b.x + span;  // doubling away from the lower bound
        if (pts.size() >= 2) {
          const P& a = pts[pts.size() - 2];
          const double slope = (b.f - a.f) / (b.x - a.x);
          if (dir * slope > 0) next = std::clamp(b.x - b.f / slope, b.x + 0.25 * span, b.x + 3 * span);
        }
        next = std::min(par.max, next);
      } else {  // every point on the high side: smaller x
        const P& a = pts.front();
        if (a.x <= par.min) {
          r_.stop_reason = "not reachable: at the lower bound " + num(par.min) + " the seed mean is " +
                           num(a.stat.mean, 4) + ", the target " + num(value, 4);
          break;
        }
        const double span = a.x - par.min;
        next = par.min + 0.35 * span;
        if (pts.size() >= 2) {
          const P& b = pts[1];
          const double slope = (b.f - a.f) / (b.x - a.x);
          if (dir * slope > 0) next = std::clamp(a.x - a.f / slope, par.min + 0.1 * span, par.min + 0.8 * span);
        }
        if (next - par.min < 0.01 * (par.max - par.min)) next = par.min;
      }
      if (!std::isfinite(next) || known(next)) {
        r_.stop_reason = "the next candidate " + num(next, 4) + " was measured already (4 significant digits)";
        break;
      }
      add({next});
    }
    // The answer: the measured point closest to the target; the slope from its neighbours.
    size_t k = 0;
    for (size_t i = 0; i < pts.size(); ++i)
      if (std::abs(pts[i].f) < std::abs(pts[k].f)) k = i;
    double slope = NAN;
    if (pts.size() >= 2) {
      const size_t a = k > 0 ? k - 1 : k, b = k + 1 < pts.size() ? k + 1 : k;
      slope = (pts[b].f - pts[a].f) / (pts[b].x - pts[a].x);
    }
    r_.x = {pts[k].x};
    r_.slope = {slope};
    r_.t_quantile = student_or_one();
    r_.half_width = {r_.t_quantile * pts[k].se / std::abs(slope)};
    r_.interval_method = "t(" + num(spec_.confidence, 3) + ", n-1 = " + std::to_string(pts[k].stat.n - 1) +
                         ") = " + num(r_.t_quantile, 4) + " x s.e. of the seed mean" +
                         (spec_.targets[t].sd > 0 ? " (with the target's sd)" : "") +
                         " / |slope of the seed mean between the neighbouring measured points|";
  }

  double student_or_one() const {
    int n = static_cast<int>(spec_.seeds.size());
    const double t = student_t(spec_.confidence, n - 1);
    return std::isfinite(t) ? t : NAN;
  }

  // --- several parameters or targets: NLopt ---
  double to_u(size_t p, double x) const {
    const Parameter& q = spec_.parameters[p];
    return q.log ? std::log(x / q.min) / std::log(q.max / q.min) : (x - q.min) / (q.max - q.min);
  }
  double from_u(size_t p, double u) const {
    const Parameter& q = spec_.parameters[p];
    return q.log ? q.min * std::pow(q.max / q.min, u) : q.min + u * (q.max - q.min);
  }

  void nlopt_search() {
    bool any_rms = false;
    for (size_t i : fitted_) any_rms |= spec_.targets[i].rms_weight > 0;
    const std::string objective_text =
        std::string("sum((mean - target) / target)^2") +
        (any_rms ? " + sum(weight x (seed mean of the transmitted RMS / recorded peak)^2)" : "");
    r_.method = "NLopt LN_BOBYQA (bounded, derivative-free) on " + objective_text;
    const size_t np = spec_.parameters.size();
    std::vector<double> u(np);
    for (size_t p = 0; p < np; ++p) {
      const Parameter& q = spec_.parameters[p];
      u[p] = to_u(p, q.start.empty() ? q.min + 0.2 * (q.max - q.min) : q.start[0]);
    }
    std::map<std::vector<double>, double> cache;
    double best = INFINITY;
    std::vector<double> best_x;
    std::string failure;  // what stopped the objective (a study without its runs, a missing RMS)
    const auto objective = [&](const std::vector<double>& uu) {
      std::vector<double> x(np);
      for (size_t p = 0; p < np; ++p) x[p] = round4(from_u(p, std::clamp(uu[p], 0.0, 1.0)));
      if (auto it = cache.find(x); it != cache.end()) return it->second;
      if (iteration_ >= spec_.max_iterations) throw nlopt::forced_stop();
      double s = 0;
      try {
        const auto stats = measure("search", {x}, fitted_)[0];
        for (size_t i = 0; i < fitted_.size(); ++i) {
          const double v = spec_.targets[fitted_[i]].value;
          s += std::pow((stats[i].mean - v) / v, 2);
          s += spec_.targets[fitted_[i]].rms_weight > 0
                   ? spec_.targets[fitted_[i]].rms_weight * std::pow(rms_of(stats[i], fitted_[i]), 2)
                   : 0.0;
        }
      } catch (const std::exception& e) {  // NLopt would report it as "nlopt failure": kept, raised after
        failure = e.what();
        throw nlopt::forced_stop();
      }
      cache[x] = s;
      if (s < best) best = s, best_x = x;
      return s;
    };
    nlopt::opt opt(np == 1 ? nlopt::LN_COBYLA : nlopt::LN_BOBYQA, static_cast<unsigned>(np));
    if (np == 1)
      r_.method = "NLopt LN_COBYLA (bounded, derivative-free; BOBYQA needs 2 parameters) on " + objective_text;
    opt.set_lower_bounds(std::vector<double>(np, 0.0));
    opt.set_upper_bounds(std::vector<double>(np, 1.0));
    opt.set_initial_step(std::vector<double>(np, 0.15));
    opt.set_xtol_abs(1e-3);
    opt.set_ftol_abs(std::pow(spec_.rel_tol, 2) * static_cast<double>(fitted_.size()) / 4);
    opt.set_maxeval(spec_.max_iterations);
    struct Box {
      const decltype(objective)* f;
    } box{&objective};
    opt.set_min_objective(
        [](const std::vector<double>& x, std::vector<double>&, void* data) { return (*static_cast<Box*>(data)->f)(x); },
        &box);
    double fmin = 0;
    try {
      const nlopt::result res = opt.optimize(u, fmin);
      r_.converged = res == nlopt::FTOL_REACHED || res == nlopt::XTOL_REACHED || res == nlopt::SUCCESS ||
                     res == nlopt::STOPVAL_REACHED;
      r_.stop_reason = res == nlopt::MAXEVAL_REACHED
                           ? "the iteration limit (" + std::to_string(spec_.max_iterations) + ") was reached"
                           : "NLopt stopped: code " + std::to_string(static_cast<int>(res));
    } catch (const nlopt::forced_stop&) {
      if (!failure.empty()) throw std::runtime_error(failure);
      r_.stop_reason = "the iteration limit (" + std::to_string(spec_.max_iterations) + ") was reached";
    } catch (const nlopt::roundoff_limited&) {
      r_.stop_reason = "NLopt stopped at its round-off limit";
      r_.converged = true;
    }
    if (best_x.empty()) throw std::runtime_error("the fit measured no point");
    r_.x = best_x;
    // Jacobian: one step of 5 % of each parameter's range (inward at a bound), all in one study.
    std::vector<std::vector<double>> steps;
    std::vector<double> dx(np);
    for (size_t p = 0; p < np; ++p) {
      std::vector<double> x = best_x;
      const double up = to_u(p, best_x[p]);
      const double u2 = up + (up > 0.95 ? -0.05 : 0.05);
      x[p] = round4(from_u(p, u2));
      dx[p] = x[p] - best_x[p];
      steps.push_back(x);
    }
    steps.insert(steps.begin(), best_x);
    const auto stats = measure("jacobian", steps, fitted_);
    const size_t nt = fitted_.size();
    // Rows: each fitted target's mean, then each transmitted-RMS term.
    std::vector<size_t> rms_rows;
    for (size_t i = 0; i < nt; ++i)
      if (spec_.targets[fitted_[i]].rms_weight > 0) rms_rows.push_back(i);
    const size_t nr = nt + rms_rows.size();
    Eigen::MatrixXd J(nr, np);
    Eigen::VectorXd w(nr), wo(nr), var(nr);
    for (size_t i = 0; i < nt; ++i) {
      for (size_t p = 0; p < np; ++p) J(i, p) = (stats[p + 1][i].mean - stats[0][i].mean) / dx[p];
      const double se = combined_se(stats[0][i], fitted_[i]);
      w(i) = std::isfinite(se) && se > 0 ? 1 / (se * se) : 0;
      wo(i) = 1 / std::pow(spec_.targets[fitted_[i]].value, 2);
      var(i) = std::isfinite(se) ? se * se : 0;
    }
    for (size_t k = 0; k < rms_rows.size(); ++k) {
      const size_t i = rms_rows[k], row = nt + k;
      for (size_t p = 0; p < np; ++p)
        J(row, p) = (rms_of(stats[p + 1][i], fitted_[i]) - rms_of(stats[0][i], fitted_[i])) / dx[p];
      const double se = stats[0][i].rms_se;
      w(row) = std::isfinite(se) && se > 0 ? 1 / (se * se) : 0;
      wo(row) = spec_.targets[fitted_[i]].rms_weight;
      var(row) = std::isfinite(se) ? se * se : 0;
    }
    r_.t_quantile = student_or_one();
    r_.half_width.assign(np, NAN);
    if (rms_rows.empty()) {
      const Eigen::MatrixXd A = J.transpose() * w.asDiagonal() * J;
      if (std::abs(A.determinant()) > 0) {
        const Eigen::MatrixXd cov = A.inverse();
        for (size_t p = 0; p < np; ++p) r_.half_width[p] = r_.t_quantile * std::sqrt(std::max(0.0, cov(p, p)));
      }
    } else {
      // The objective weighs its terms by 1 / target^2 and the RMS weights, not by their noise: the
      // covariance of its minimiser is the sandwich A^-1 B A^-1 with the seed variances in B.
      const Eigen::MatrixXd A = J.transpose() * wo.asDiagonal() * J;
      const Eigen::MatrixXd B = J.transpose() * (wo.cwiseProduct(wo).cwiseProduct(var)).asDiagonal() * J;
      if (std::abs(A.determinant()) > 0) {
        const Eigen::MatrixXd cov = A.inverse() * B * A.inverse();
        for (size_t p = 0; p < np; ++p) r_.half_width[p] = r_.t_quantile * std::sqrt(std::max(0.0, cov(p, p)));
      }
    }
    r_.slope.clear();
    if (np == 1)
      for (size_t i = 0; i < nt; ++i) r_.slope.push_back(J(i, 0));
    r_.interval_method =
        rms_rows.empty()
            ? "t(" + num(spec_.confidence, 3) + ", n-1) = " + num(r_.t_quantile, 4) +
                  " x sqrt(diag((J^T W J)^-1)), J by one forward step of 5 % of each range, W = 1 / s.e.^2 of the "
                  "seed means"
            : "t(" + num(spec_.confidence, 3) + ", n-1) = " + num(r_.t_quantile, 4) +
                  " x sqrt(diag(A^-1 B A^-1)), A = J^T Wo J, B = J^T Wo S Wo J, J (strengths and transmitted RMS) by "
                  "one forward step of 5 % of each range, Wo the objective's weights (1 / target^2, the RMS weights), "
                  "S the seed means' s.e.^2";
  }

  void finish() {
    const size_t np = spec_.parameters.size();
    // The residual of every fitted target at the answer (measured there: the search's point).
    for (size_t i = 0; i < fitted_.size(); ++i) {
      const PointStat* s = nullptr;
      for (const auto& m : r_.points)
        if (m.x == r_.x && !m.base_override.is_object())
          for (size_t k = 0; k < m.targets.size(); ++k)
            if (m.targets[k] == fitted_[i]) s = &m.stats[k];
      if (!s) continue;
      TargetResidual tr{fitted_[i], *s, s->mean - spec_.targets[fitted_[i]].value, combined_se(*s, fitted_[i]), {}, {}};
      r_.fitted.push_back(tr);
    }
    // Hold-out targets: at the answer and at the interval's ends (one parameter) in one study.
    if (!held_.empty()) {
      std::vector<std::vector<double>> c = {r_.x};
      const bool ends = np == 1 && std::isfinite(r_.half_width[0]);
      if (ends) {
        const Parameter& q = spec_.parameters[0];
        c.push_back({std::clamp(r_.x[0] - r_.half_width[0], q.min, q.max)});
        c.push_back({std::clamp(r_.x[0] + r_.half_width[0], q.min, q.max)});
      }
      const auto stats = measure("hold-out", c, held_);
      for (size_t i = 0; i < held_.size(); ++i) {
        TargetResidual tr{
            held_[i], stats[0][i], stats[0][i].mean - spec_.targets[held_[i]].value, combined_se(stats[0][i], held_[i]),
            {},       {}};
        if (ends) tr.predicted_low = stats[1][i].mean, tr.predicted_high = stats[2][i].mean;
        r_.held_out.push_back(tr);
      }
    }
    // Correction at another resolution scale: measure the answer there, one secant step with the
    // coarse slope, measure again.
    if (correct_at_ && np == 1 && !r_.slope.empty()) {
      const json override = {{"specimen.resolution_scale", *correct_at_}};
      auto s0 = measure("correction", {r_.x}, fitted_, override)[0];
      double num_ = 0, den = 0;  // least-squares step over the fitted targets
      for (size_t i = 0; i < fitted_.size(); ++i) {
        const double res = s0[i].mean - spec_.targets[fitted_[i]].value;
        num_ += r_.slope[i] * res;
        den += r_.slope[i] * r_.slope[i];
      }
      const Parameter& q = spec_.parameters[0];
      const double x1 = std::clamp(r_.x[0] - (den > 0 ? num_ / den : 0.0), q.min, q.max);
      auto s1 = measure("correction", {{x1}}, fitted_, override)[0];
      r_.corrected_scale = *correct_at_;
      r_.corrected_x = {round4(x1)};
      for (size_t i = 0; i < fitted_.size(); ++i)
        r_.corrected.push_back(
            {fitted_[i], s1[i], s1[i].mean - spec_.targets[fitted_[i]].value, combined_se(s1[i], fitted_[i]), {}, {}});
    }
    // The block to paste: the parameters (and the tied paths) as a nested scene fragment; after a
    // correction step, the corrected values (for that resolution scale).
    json block = json::object();
    const std::vector<double>& x = r_.corrected_x.empty() ? r_.x : r_.corrected_x;
    const auto put = [&](const std::string& path, double v) { block[json::json_pointer(to_pointer(path))] = v; };
    for (size_t p = 0; p < np; ++p) put(spec_.parameters[p].path, x[p]);
    for (const auto& t : spec_.tied) put(t, x[0]);
    r_.block = block;
  }
};

}  // namespace

FitResult run_fit(const FitSpec& spec, const FitOptions& options, const Evaluate& evaluate, const Progress& progress) {
  Fitter f(spec, options, evaluate, progress);
  return f.run();
}

}  // namespace shpb::runner::fit
