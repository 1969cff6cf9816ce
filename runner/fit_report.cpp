// runner/fit_report: the fit's report: fit.json (result_json), the table of every measured point
// (CSV, Markdown), the summary (fit.md) and the figure (gnuplot). See fit.hpp.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "runner/fit.hpp"
#include "runner/fit_util.hpp"
#include "runner/gnuplot_quote.hpp"
#include "runner/study.hpp"

namespace shpb::runner::fit {

using detail::num;
using nlohmann::json;

namespace {

json stat_json(const PointStat& s) {
  const auto n = [](double v) { return std::isfinite(v) ? json(v) : json(); };
  return {{"n", s.n},
          {"mean", n(s.mean)},
          {"sd", n(s.sd)},
          {"se", n(s.se)},
          {"n_lower_bound", s.n_lower_bound},
          {"values", s.values},
          {"strain_rate_2_per_s", n(s.strain_rate_2)},
          {"transmitted_rms", n(s.rms_mean)},
          {"transmitted_rms_se", n(s.rms_se)}};
}

std::string x_text(const FitSpec& spec, const std::vector<double>& x) {
  std::string s;
  for (size_t p = 0; p < x.size(); ++p) s += (p ? ", " : "") + spec.parameters[p].path + " = " + num(x[p], 4);
  return s;
}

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
      if (!g.record.empty()) {
        j["record"] = g.record;
        j["record_definitions"] = g.record_definitions;
        j["record_strain_rate_2_per_s"] = n(g.record_strain_rate_2);
        j["value_from"] = g.value_given ? "the fit file's strength_MPa" : "the record's analysis";
        if (g.rms_weight > 0) j["transmitted_rms_weight"] = g.rms_weight;
      }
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
  o << ",override,target,label,quantity,target_value,n,mean,sd,se,n_lower_bound,residual,transmitted_rms\n";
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
        << num(s.mean - t.value) << "," << num(s.rms_mean) << "\n";
    }
  return o.str();
}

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
    if (std::isfinite(t.stat.rms_mean))
      pred += "; transmitted RMS " + pm(t.stat.rms_mean, t.stat.rms_se, 3) + " of the recorded peak";
    o << "| " << md(g.label) << " | " << g.quantity << " | " << num(g.value, 4) << " | " << pred << " | "
      << num(t.stat.strain_rate_2, 3) << " | " << num(t.residual, 3) << " (" << num(100 * t.residual / g.value, 3)
      << " %) | " << role << " |\n";
  };
  for (const auto& t : r.fitted) row(t, "fitted");
  for (const auto& t : r.held_out) row(t, "held out (predicted)");
  bool records = false;
  for (const auto& g : spec.targets) records |= !g.record.empty();
  if (records) {
    o << "\nrecord targets (the simulated strength is the run's own: the model's 1-wave, back-face stress):";
    for (size_t i = 0; i < spec.targets.size(); ++i) {
      const Target& g = spec.targets[i];
      if (g.record.empty()) continue;
      o << "\n- " << md(g.label) << ": " << md(g.record) << ", "
        << (g.value_given ? "strength_MPa as given" : "its strength by the record's analysis");
      if (g.record_definitions.is_object() && g.record_definitions.contains("stress"))
        o << " (stress: " << md(g.record_definitions["stress"].get<std::string>()) << ")";
      if (std::isfinite(g.record_strain_rate_2))
        o << ", measured strain rate (2) " << num(g.record_strain_rate_2, 4) << " 1/s";
      if (g.rms_weight > 0) o << ", transmitted RMS weight " << num(g.rms_weight, 4);
    }
    o << "\n";
  }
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
