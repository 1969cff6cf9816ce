// runner/fit: see fit.hpp.
#include "runner/fit.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include <Eigen/Dense>
#include <nlopt.hpp>

#include "runner/gnuplot_quote.hpp"
#include "runner/study.hpp"
#include "runner/table.hpp"

namespace shpb::runner::fit {

using nlohmann::json;

namespace {

std::string num(double v, int digits = 6) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

// Candidates are written with 4 significant digits: readable studies, and a replayed fit submits
// exactly the same JSON.
double round4(double v) {
  if (v == 0 || !std::isfinite(v)) return v;
  const double e = std::floor(std::log10(std::abs(v))) - 3;
  const double m = std::pow(10.0, e);
  return std::round(v / m) * m;
}

void check_keys(const json& obj, const std::string& path, const std::set<std::string>& known,
                std::vector<PathError>& errors) {
  for (const auto& [k, v] : obj.items())
    if (!known.count(k)) errors.push_back({path + "/" + k, "unknown key (expected one of the fit file's keys)"});
}

bool finite_number(const json& v) { return v.is_number() && std::isfinite(v.get<double>()); }

}  // namespace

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

FitSpec parse_fit_spec(const json& j, std::vector<PathError>& errors) {
  FitSpec s;
  if (!j.is_object()) {
    errors.push_back({"", "expected a JSON object (a fit file)"});
    return s;
  }
  check_keys(j, "",
             {"name", "description", "base", "parameters", "tied", "targets", "seeds", "max_iterations", "rel_tol",
              "confidence", "max_attempts", "timeout_s"},
             errors);
  if (j.contains("name")) {
    if (!j["name"].is_string() || j["name"].get<std::string>().empty() || j["name"].get<std::string>().size() > 200)
      errors.push_back({"/name", "expected a non-empty string of at most 200 characters"});
    else s.name = j["name"];
  }
  if (!j.contains("base") || !j["base"].is_object()) errors.push_back({"/base", "expected the base scene (an object)"});
  else s.base = j["base"];
  if (j.contains("parameters")) {
    if (!j["parameters"].is_array() || j["parameters"].empty() || j["parameters"].size() > 4)
      errors.push_back({"/parameters", "expected an array of 1 to 4 parameters"});
    else
      for (size_t i = 0; i < j["parameters"].size(); ++i) {
        const json& p = j["parameters"][i];
        const std::string at = "/parameters/" + std::to_string(i);
        if (!p.is_object()) {
          errors.push_back({at, "expected an object {\"path\", \"min\", \"max\"}"});
          continue;
        }
        check_keys(p, at, {"path", "min", "max", "start", "log"}, errors);
        Parameter q;
        if (!p.contains("path") || !p["path"].is_string() || p["path"].get<std::string>().empty())
          errors.push_back({at + "/path", "expected a scene path such as \"contact.beta_n\""});
        else q.path = p["path"];
        for (const char* k : {"min", "max"})
          if (!p.contains(k) || !finite_number(p[k])) errors.push_back({at + "/" + k, "expected a finite number"});
        if (p.contains("min") && finite_number(p["min"])) q.min = p["min"];
        if (p.contains("max") && finite_number(p["max"])) q.max = p["max"];
        if (!(q.max > q.min))
          errors.push_back({at + "/max", "expected max > min, got " + num(q.max) + " <= " + num(q.min)});
        if (p.contains("log")) {
          if (!p["log"].is_boolean()) errors.push_back({at + "/log", "expected true or false"});
          else q.log = p["log"];
          if (q.log && !(q.min > 0))
            errors.push_back({at + "/min", "a log parameter needs min > 0, got " + num(q.min)});
        }
        if (p.contains("start")) {
          if (!p["start"].is_array() || p["start"].empty() || p["start"].size() > 8)
            errors.push_back({at + "/start", "expected an array of 1 to 8 numbers"});
          else
            for (size_t k = 0; k < p["start"].size(); ++k) {
              const json& v = p["start"][k];
              if (!finite_number(v) || v.get<double>() < q.min || v.get<double>() > q.max)
                errors.push_back(
                    {at + "/start/" + std::to_string(k),
                     "expected a number in [min, max] = [" + num(q.min) + ", " + num(q.max) + "], got " + v.dump()});
              else q.start.push_back(v);
            }
        }
        s.parameters.push_back(q);
      }
  } else {
    s.parameters.push_back({"contact.beta_n", 0, 3e6, {1e5, 4e5}, false});
  }
  if (j.contains("tied")) {
    s.tied.clear();
    if (!j["tied"].is_array()) errors.push_back({"/tied", "expected an array of scene paths"});
    else
      for (size_t i = 0; i < j["tied"].size(); ++i) {
        if (!j["tied"][i].is_string() || j["tied"][i].get<std::string>().empty())
          errors.push_back({"/tied/" + std::to_string(i), "expected a scene path such as \"contact.beta_s\""});
        else s.tied.push_back(j["tied"][i]);
      }
  }
  for (size_t i = 0; i < s.tied.size(); ++i)
    for (const auto& p : s.parameters)
      if (to_pointer(p.path) == to_pointer(s.tied[i]))
        errors.push_back(
            {"/tied/" + std::to_string(i), "'" + s.tied[i] + "' is a fitted parameter: it cannot also be tied"});
  if (!j.contains("targets") || !j["targets"].is_array() || j["targets"].empty() || j["targets"].size() > 100) {
    errors.push_back({"/targets", "expected an array of 1 to 100 targets"});
  } else {
    for (size_t i = 0; i < j["targets"].size(); ++i) {
      const json& t = j["targets"][i];
      const std::string at = "/targets/" + std::to_string(i);
      if (!t.is_object()) {
        errors.push_back({at, "expected an object such as {\"wave\": \"wave2\", \"dif\": 3.1}"});
        continue;
      }
      check_keys(t, at, {"label", "wave", "set", "dif", "strength_MPa", "sd", "hold_out"}, errors);
      Target q;
      q.label = t.value("label", json("target " + std::to_string(i))).is_string()
                    ? t.value("label", "target " + std::to_string(i))
                    : "target " + std::to_string(i);
      if (t.contains("set")) {
        if (!t["set"].is_object())
          errors.push_back({at + "/set", "expected an object {\"wave.preset\": \"wave2\", ...}"});
        else q.set = t["set"];
      }
      if (t.contains("wave")) {
        if (!t["wave"].is_string()) errors.push_back({at + "/wave", "expected a wave preset name such as \"wave2\""});
        else q.set["wave.preset"] = t["wave"];
      }
      const bool has_dif = t.contains("dif"), has_strength = t.contains("strength_MPa");
      if (has_dif == has_strength) errors.push_back({at, "expected exactly one of \"dif\" and \"strength_MPa\""});
      const char* key = has_dif ? "dif" : "strength_MPa";
      if (has_dif || has_strength) {
        if (!finite_number(t[key]) || !(t[key].get<double>() > 0))
          errors.push_back({at + "/" + key, "expected a number > 0, got " + t[key].dump()});
        else q.value = t[key];
        q.quantity = key;
      }
      if (t.contains("sd")) {
        if (!finite_number(t["sd"]) || t["sd"].get<double>() < 0)
          errors.push_back({at + "/sd", "expected a number >= 0"});
        else q.sd = t["sd"];
      }
      if (t.contains("hold_out")) {
        if (!t["hold_out"].is_boolean()) errors.push_back({at + "/hold_out", "expected true or false"});
        else q.hold_out = t["hold_out"];
      }
      s.targets.push_back(q);
    }
  }
  if (j.contains("seeds")) {
    s.seeds.clear();
    if (!j["seeds"].is_array() || j["seeds"].empty() || j["seeds"].size() > 64)
      errors.push_back({"/seeds", "expected an array of 1 to 64 integer seeds"});
    else
      for (size_t i = 0; i < j["seeds"].size(); ++i) {
        const json& v = j["seeds"][i];
        if (!v.is_number_integer() || v.get<int64_t>() < 0 || v.get<int64_t>() > 1000000000)
          errors.push_back({"/seeds/" + std::to_string(i), "expected an integer in [0, 1e9], got " + v.dump()});
        else if (std::find(s.seeds.begin(), s.seeds.end(), v.get<int>()) != s.seeds.end())
          errors.push_back({"/seeds/" + std::to_string(i), "seed " + v.dump() + " is listed twice"});
        else s.seeds.push_back(v.get<int>());
      }
  }
  const auto integer = [&](const char* k, int lo, int hi, int& out) {
    if (!j.contains(k)) return;
    if (!j[k].is_number_integer() || j[k].get<int64_t>() < lo || j[k].get<int64_t>() > hi)
      errors.push_back({std::string("/") + k, "expected an integer in [" + std::to_string(lo) + ", " +
                                                  std::to_string(hi) + "], got " + j[k].dump()});
    else out = j[k].get<int>();
  };
  const auto number = [&](const char* k, double lo, double hi, double& out) {
    if (!j.contains(k)) return;
    if (!finite_number(j[k]) || !(j[k].get<double>() > lo) || !(j[k].get<double>() < hi))
      errors.push_back(
          {std::string("/") + k, "expected a number in (" + num(lo) + ", " + num(hi) + "), got " + j[k].dump()});
    else out = j[k];
  };
  integer("max_iterations", 1, 100, s.max_iterations);
  integer("max_attempts", 1, 100, s.max_attempts);
  number("rel_tol", 0, 1, s.rel_tol);
  number("confidence", 0, 1, s.confidence);
  number("timeout_s", 0, 1e6, s.timeout_s);
  return s;
}

json iteration_study(const FitSpec& spec, const std::string& label, const std::vector<std::vector<double>>& candidates,
                     const std::vector<size_t>& targets, const json& base_override) {
  json base = spec.base;
  if (base_override.is_object())
    for (const auto& [k, v] : base_override.items()) base[json::json_pointer(to_pointer(k))] = v;
  json rows = json::array();
  for (const auto& x : candidates)
    for (size_t t : targets) {
      json row = json::object();
      for (const auto& [k, v] : spec.targets[t].set.items()) row[k] = v;
      for (size_t p = 0; p < spec.parameters.size(); ++p) row[spec.parameters[p].path] = x[p];
      for (const auto& tied : spec.tied) row[tied] = x[0];
      rows.push_back(row);
    }
  return {{"name", spec.name + ": " + label},
          {"description", "an iteration of shpb fit " + spec.name + " (candidates x targets x seeds)"},
          {"base", base},
          {"rows", rows},
          {"axes", json::array({{{"path", "specimen.seed"}, {"values", spec.seeds}}})},
          {"max_attempts", spec.max_attempts},
          {"timeout_s", spec.timeout_s}};
}

std::vector<std::vector<PointStat>> read_study(const FitSpec& spec, const std::vector<TableRow>& rows,
                                               const std::vector<std::vector<double>>& candidates,
                                               const std::vector<size_t>& targets) {
  const size_t n_candidates = candidates.size();
  std::vector<std::vector<PointStat>> out(n_candidates, std::vector<PointStat>(targets.size()));
  std::vector<std::vector<std::pair<int64_t, double>>> values(n_candidates * targets.size());
  // The point (pointer -> value) each (candidate, target) row sets, as the study's rows write it.
  std::map<std::string, size_t> index;
  const json study = iteration_study(spec, "", candidates, targets);
  for (size_t i = 0; i < study["rows"].size(); ++i) {
    json point = json::object();
    for (const auto& [k, v] : study["rows"][i].items()) point[to_pointer(k)] = v;
    index[point.dump()] = i;
  }
  std::string failure;
  std::vector<std::vector<double>> rates(values.size());
  for (const auto& r : rows) {
    json point = r.labels.value("point", json::object());
    if (!point.is_object()) continue;
    point.erase("/specimen/seed");
    const auto it = index.find(point.dump());
    if (it == index.end()) continue;
    const size_t idx = it->second;
    const size_t c = idx / targets.size(), t = idx % targets.size();
    const Target& target = spec.targets[targets[t]];
    std::optional<double> v;
    if (target.quantity == "dif") v = dif_of(r);
    else if (r.state == "done") v = r.dynamic_strength_MPa;
    if (r.state != "done" && failure.empty())
      failure = "run " + std::to_string(r.run_id) + " is " + r.state + (r.error.empty() ? "" : ": " + r.error);
    if (!v || !std::isfinite(*v)) continue;
    const json seed = r.labels.value("seed", json());
    values[idx].push_back({seed.is_number_integer() ? seed.get<int64_t>() : 0, *v});
    if (r.dif_lower_bound.value_or(false)) ++out[c][t].n_lower_bound;
    if (r.strain_rate_2) rates[idx].push_back(*r.strain_rate_2);
  }
  for (size_t idx = 0; idx < values.size(); ++idx) {
    auto& vs = values[idx];
    std::sort(vs.begin(), vs.end());
    PointStat& s = out[idx / targets.size()][idx % targets.size()];
    s.n = static_cast<int>(vs.size());
    if (s.n == 0)
      throw std::runtime_error("candidate " + std::to_string(idx / targets.size()) + " on target '" +
                               spec.targets[targets[idx % targets.size()]].label + "' has no finished run" +
                               (failure.empty() ? "" : " (" + failure + ")"));
    double sum = 0, rate = 0;
    for (double x : rates[idx]) rate += x;
    if (!rates[idx].empty()) s.strain_rate_2 = rate / static_cast<double>(rates[idx].size());
    for (const auto& [seed, v] : vs) sum += v, s.values.push_back(v);
    s.mean = sum / s.n;
    if (s.n > 1) {
      double ss = 0;
      for (const auto& [seed, v] : vs) ss += (v - s.mean) * (v - s.mean);
      s.sd = std::sqrt(ss / (s.n - 1));
      s.se = s.sd / std::sqrt(static_cast<double>(s.n));
    }
  }
  return out;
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
    if (spec_.parameters.size() == 1 && fitted_.size() == 1) bracket_search();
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
    r_.method = "NLopt LN_BOBYQA (bounded, derivative-free) on sum((mean - target) / target)^2";
    const size_t np = spec_.parameters.size();
    std::vector<double> u(np);
    for (size_t p = 0; p < np; ++p) {
      const Parameter& q = spec_.parameters[p];
      u[p] = to_u(p, q.start.empty() ? q.min + 0.2 * (q.max - q.min) : q.start[0]);
    }
    std::map<std::vector<double>, double> cache;
    double best = INFINITY;
    std::vector<double> best_x;
    const auto objective = [&](const std::vector<double>& uu) {
      std::vector<double> x(np);
      for (size_t p = 0; p < np; ++p) x[p] = round4(from_u(p, std::clamp(uu[p], 0.0, 1.0)));
      if (auto it = cache.find(x); it != cache.end()) return it->second;
      if (iteration_ >= spec_.max_iterations) throw nlopt::forced_stop();
      const auto stats = measure("search", {x}, fitted_)[0];
      double s = 0;
      for (size_t i = 0; i < fitted_.size(); ++i) {
        const double v = spec_.targets[fitted_[i]].value;
        s += std::pow((stats[i].mean - v) / v, 2);
      }
      cache[x] = s;
      if (s < best) best = s, best_x = x;
      return s;
    };
    nlopt::opt opt(np == 1 ? nlopt::LN_COBYLA : nlopt::LN_BOBYQA, static_cast<unsigned>(np));
    if (np == 1)
      r_.method =
          "NLopt LN_COBYLA (bounded, derivative-free; BOBYQA needs 2 parameters) on sum((mean - target) / target)^2";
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
    Eigen::MatrixXd J(nt, np);
    Eigen::VectorXd w(nt);
    for (size_t i = 0; i < nt; ++i) {
      for (size_t p = 0; p < np; ++p) J(i, p) = (stats[p + 1][i].mean - stats[0][i].mean) / dx[p];
      const double se = combined_se(stats[0][i], fitted_[i]);
      w(i) = std::isfinite(se) && se > 0 ? 1 / (se * se) : 0;
    }
    const Eigen::MatrixXd A = J.transpose() * w.asDiagonal() * J;
    r_.t_quantile = student_or_one();
    r_.half_width.assign(np, NAN);
    if (std::abs(A.determinant()) > 0) {
      const Eigen::MatrixXd cov = A.inverse();
      for (size_t p = 0; p < np; ++p) r_.half_width[p] = r_.t_quantile * std::sqrt(std::max(0.0, cov(p, p)));
    }
    r_.slope.clear();
    if (np == 1)
      for (size_t i = 0; i < nt; ++i) r_.slope.push_back(J(i, 0));
    r_.interval_method =
        "t(" + num(spec_.confidence, 3) + ", n-1) = " + num(r_.t_quantile, 4) +
        " x sqrt(diag((J^T W J)^-1)), J by one forward step of 5 % of each range, W = 1 / s.e.^2 of the seed means";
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

json stat_json(const PointStat& s) {
  const auto n = [](double v) { return std::isfinite(v) ? json(v) : json(); };
  return {{"n", s.n},
          {"mean", n(s.mean)},
          {"sd", n(s.sd)},
          {"se", n(s.se)},
          {"n_lower_bound", s.n_lower_bound},
          {"values", s.values},
          {"strain_rate_2_per_s", n(s.strain_rate_2)}};
}

std::string x_text(const FitSpec& spec, const std::vector<double>& x) {
  std::string s;
  for (size_t p = 0; p < x.size(); ++p) s += (p ? ", " : "") + spec.parameters[p].path + " = " + num(x[p], 4);
  return s;
}

}  // namespace

FitResult run_fit(const FitSpec& spec, const FitOptions& options, const Evaluate& evaluate, const Progress& progress) {
  Fitter f(spec, options, evaluate, progress);
  return f.run();
}

json result_json(const FitSpec& spec, const FitResult& r) {
  const auto n = [](double v) { return std::isfinite(v) ? json(v) : json(); };
  json params = json::array();
  for (size_t p = 0; p < r.x.size(); ++p)
    params.push_back({{"path", spec.parameters[p].path},
                      {"value", r.x[p]},
                      {"half_width", n(r.half_width[p])},
                      {"interval", {n(r.x[p] - r.half_width[p]), n(r.x[p] + r.half_width[p])}}});
  const auto residuals = [&](const std::vector<TargetResidual>& v) {
    json a = json::array();
    for (const auto& t : v) {
      const Target& g = spec.targets[t.target];
      json j = {{"target", t.target},
                {"label", g.label},
                {"quantity", g.quantity},
                {"value", g.value},
                {"at_answer", stat_json(t.stat)},
                {"residual", n(t.residual)},
                {"se", n(t.se)},
                {"relative_residual", n(t.residual / g.value)}};
      if (t.predicted_low) j["at_interval_ends"] = {n(*t.predicted_low), n(*t.predicted_high)};
      a.push_back(j);
    }
    return a;
  };
  json points = json::array();
  for (const auto& m : r.points) {
    json ts = json::array();
    for (size_t k = 0; k < m.targets.size(); ++k) {
      json s = stat_json(m.stats[k]);
      s["target"] = m.targets[k];
      ts.push_back(s);
    }
    points.push_back({{"iteration", m.iteration},
                      {"purpose", m.purpose},
                      {"study", m.study_id},
                      {"x", m.x},
                      {"set", m.base_override},
                      {"targets", ts}});
  }
  json j = {{"name", spec.name},
            {"method", r.method},
            {"converged", r.converged},
            {"stop_reason", r.stop_reason},
            {"parameters", params},
            {"tied", spec.tied},
            {"confidence", spec.confidence},
            {"t_quantile", n(r.t_quantile)},
            {"interval_method", r.interval_method},
            {"slope", r.slope},
            {"seeds", spec.seeds},
            {"fitted", residuals(r.fitted)},
            {"held_out", residuals(r.held_out)},
            {"block", r.block},
            {"studies", r.studies},
            {"points", points}};
  if (r.corrected_scale)
    j["correction"] = {
        {"resolution_scale", *r.corrected_scale}, {"x", r.corrected_x}, {"fitted", residuals(r.corrected)}};
  return j;
}

std::string points_csv(const FitSpec& spec, const FitResult& r) {
  std::ostringstream o;
  o << "iteration,purpose,study";
  for (const auto& p : spec.parameters) o << "," << p.path;
  o << ",override,target,label,quantity,target_value,n,mean,sd,se,n_lower_bound,residual\n";
  for (const auto& m : r.points)
    for (size_t k = 0; k < m.targets.size(); ++k) {
      const Target& t = spec.targets[m.targets[k]];
      const PointStat& s = m.stats[k];
      o << m.iteration << "," << m.purpose << "," << m.study_id;
      for (double x : m.x) o << "," << num(x);
      std::string ov = m.base_override.is_object() ? m.base_override.dump() : "";
      std::string q;
      for (char c : ov) q += c == '"' ? std::string("\"\"") : std::string(1, c);
      std::string label;
      for (char c : t.label) label += c == '"' ? std::string("\"\"") : std::string(1, c);
      o << ",\"" << q << "\"," << m.targets[k] << ",\"" << label << "\"," << t.quantity << "," << num(t.value) << ","
        << s.n << "," << num(s.mean) << "," << num(s.sd) << "," << num(s.se) << "," << s.n_lower_bound << ","
        << num(s.mean - t.value) << "\n";
    }
  return o.str();
}

namespace {
std::string md(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (std::string("\\|`*[]$~").find(c) != std::string::npos) out += '\\';
    if (c == '\n' || c == '\r') out += ' ';
    else out += c;
  }
  return out;
}
std::string pm(double mean, double se, int digits = 4) {
  return num(mean, digits) + (std::isfinite(se) ? " +- " + num(se, 2) : "");
}
}  // namespace

std::string points_markdown(const FitSpec& spec, const FitResult& r) {
  std::ostringstream o;
  o << "| iteration | purpose |";
  for (const auto& p : spec.parameters) o << " " << md(p.path) << " |";
  o << " set | target | value | seed mean +- s.e. | n | lower bounds | residual |\n|---:|---|";
  for (size_t p = 0; p < spec.parameters.size(); ++p) o << "---:|";
  o << "---|---|---:|---:|---:|---:|---:|\n";
  for (const auto& m : r.points)
    for (size_t k = 0; k < m.targets.size(); ++k) {
      const Target& t = spec.targets[m.targets[k]];
      const PointStat& s = m.stats[k];
      o << "| " << m.iteration << " | " << m.purpose << " |";
      for (double x : m.x) o << " " << num(x, 4) << " |";
      o << " " << (m.base_override.is_object() ? md(m.base_override.dump()) : "") << " | " << md(t.label) << " ("
        << t.quantity << ") | " << num(t.value, 4) << " | " << pm(s.mean, s.se) << " | " << s.n << " | "
        << s.n_lower_bound << " | " << num(s.mean - t.value, 3) << " |\n";
    }
  return o.str();
}

std::string summary_markdown(const FitSpec& spec, const FitResult& r) {
  std::ostringstream o;
  o << "fit " << md(spec.name) << ": " << r.method << "; " << (r.converged ? "converged" : "NOT converged") << " ("
    << r.stop_reason << "); " << r.studies << " studies, " << r.points.size() << " candidates measured on seeds";
  for (size_t i = 0; i < spec.seeds.size(); ++i) o << (i ? "," : " ") << spec.seeds[i];
  o << "\n\n| parameter | fitted | interval (" << num(spec.confidence * 100, 3) << " %) |\n|---|---:|---|\n";
  for (size_t p = 0; p < r.x.size(); ++p)
    o << "| " << md(spec.parameters[p].path) << " | " << num(r.x[p], 4) << " | "
      << (std::isfinite(r.half_width[p]) ? num(r.x[p] - r.half_width[p], 4) + " to " + num(r.x[p] + r.half_width[p], 4)
                                         : "none (one seed)")
      << " |\n";
  o << "\ninterval: " << r.interval_method
    << "\n\n| target | quantity | value | at the fit: seed mean +- s.e. | strain rate (2), 1/s | residual | role "
       "|\n|---|---|---:|---:|---:|---:|---|\n";
  const auto row = [&](const TargetResidual& t, const std::string& role) {
    const Target& g = spec.targets[t.target];
    std::string pred = pm(t.stat.mean, t.stat.se);
    if (t.predicted_low)
      pred += " (" + num(*t.predicted_low, 4) + " to " + num(*t.predicted_high, 4) + " over the interval)";
    if (t.stat.n_lower_bound > 0)
      pred += " [" + std::to_string(t.stat.n_lower_bound) + " of " + std::to_string(t.stat.n) + " lower bounds]";
    o << "| " << md(g.label) << " | " << g.quantity << " | " << num(g.value, 4) << " | " << pred << " | "
      << num(t.stat.strain_rate_2, 3) << " | " << num(t.residual, 3) << " (" << num(100 * t.residual / g.value, 3)
      << " %) | " << role << " |\n";
  };
  for (const auto& t : r.fitted) row(t, "fitted");
  for (const auto& t : r.held_out) row(t, "held out (predicted)");
  for (const auto& t : r.fitted)
    if (t.stat.n_lower_bound > 0)
      o << "\nwarning: at the answer " << t.stat.n_lower_bound << " of " << t.stat.n << " seeds of '"
        << md(spec.targets[t.target].label)
        << "' are lower bounds (the pulse or the particle window set their peak): the fit matched the pulse there, "
           "not the rock; a stronger pulse or another target is needed\n";
  if (r.corrected_scale) {
    o << "\ncorrected at resolution scale " << num(*r.corrected_scale)
      << " (one secant step with the slope above): " << x_text(spec, r.corrected_x)
      << "\n\n| target | quantity | value | at the corrected value: seed mean +- s.e. | "
      << "strain rate (2), 1/s | residual | role |\n|---|---|---:|---:|---:|---:|---|\n";
    for (const auto& t : r.corrected) row(t, "after the correction step");
    o << "\nblock (for resolution scale " << num(*r.corrected_scale) << "):\n\n    " << r.block.dump() << "\n";
  } else {
    o << "\nblock:\n\n    " << r.block.dump() << "\n";
  }
  return o.str();
}

bool write_figure(const FitSpec& spec, const FitResult& r, const std::string& dir, std::string& why) {
  namespace fs = std::filesystem;
  if (r.x.empty()) {
    why = "no answer";
    return false;
  }
  const fs::path d(dir);
  // Data: the search points (first parameter against each fitted target's seed mean, with s.e.).
  std::ofstream dat(d / "fit-points.dat");
  std::vector<size_t> order;  // the fitted targets, then the held-out ones
  for (const auto& t : r.fitted) order.push_back(t.target);
  for (const auto& t : r.held_out) order.push_back(t.target);
  for (size_t k = 0; k < order.size(); ++k) {
    std::vector<std::pair<double, const PointStat*>> pts;
    for (const auto& m : r.points)
      if (!m.base_override.is_object())
        for (size_t i = 0; i < m.targets.size(); ++i)
          if (m.targets[i] == order[k]) pts.push_back({m.x[0], &m.stats[i]});
    std::sort(pts.begin(), pts.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& [x, s] : pts) {
      const double v = spec.targets[order[k]].value;
      dat << num(x, 10) << " " << num(s->mean / v, 10) << " " << num((std::isfinite(s->se) ? s->se : 0.0) / v, 10)
          << "\n";
    }
    dat << "\n\n";
  }
  dat.close();
  const double x = r.x[0], hw = r.half_width[0];
  std::ofstream gp(d / "fit.gp");
  gp << "set terminal svg size 800,600 dynamic font 'Helvetica,12'\nset output " << gp_quote((d / "fit.svg").string())
     << "\n"
     << "set grid\nset key below noenhanced\nset format x '%.3g'\n"
     << "set xlabel " << gp_quote(spec.parameters[0].path) << " noenhanced\n"
     << "set ylabel 'seed mean / target value (1 = matched)' noenhanced\n"
     << "set title "
     << gp_quote("fit " + spec.name + ": " + spec.parameters[0].path + " = " + num(x, 4) +
                 (std::isfinite(hw) ? " +- " + num(hw, 3) : ""))
     << " noenhanced\n";
  if (std::isfinite(hw))
    gp << "set object 1 rect from " << num(x - hw, 10) << ", graph 0 to " << num(x + hw, 10)
       << ", graph 1 fc rgb '#cce5ff' fs solid 0.5 noborder behind\n";
  gp << "set arrow 1 from " << num(x, 10) << ", graph 0 to " << num(x, 10)
     << ", graph 1 nohead lw 2 lc rgb '#1f77b4'\n";
  gp << "plot 1 with lines dt 2 lc rgb '#000000' title 'target'";
  for (size_t k = 0; k < order.size(); ++k)
    gp << ", " << gp_quote((d / "fit-points.dat").string()) << " index " << k
       << " using 1:2:3 with yerrorlines pt 7 title "
       << gp_quote(spec.targets[order[k]].label + (k < r.fitted.size() ? " (fitted" : " (held out") +
                   ", seed mean +- s.e.)")
       << " noenhanced";
  gp << "\n";
  gp.close();
  std::string shell = "'";
  for (char c : (d / "fit.gp").string()) shell += c == '\'' ? std::string("'\\''") : std::string(1, c);
  const int rc = std::system(("gnuplot " + shell + "' 2>/dev/null").c_str());
  if (rc != 0) {
    why = "gnuplot failed or is missing (apt-get install gnuplot-nox)";
    return false;
  }
  return true;
}

}  // namespace shpb::runner::fit
