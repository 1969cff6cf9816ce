// runner/figures/figure_stress: specimen stress against time, as the paper's Fig. 14: sigma_t = 2 P /
// (pi D t) of a Brazilian disk (sigma = F_b / A_s in compression) in MPa, with the peak (the dynamic
// strength) marked, and for a Brazilian disk tau' (from 2 % of the peak to the peak: the arrow ending
// at the peak) and the least-squares line over the fit window (30-70 % of the peak) whose slope / E_s
// is strain rate (2). tau_prime_us, fit_window_us, peak_time_us and dynamic_strength_MPa are
// result.json's (the "result" attribute of run.h5); the line is refitted here over that window.
#include "runner/figures/figure_util.hpp"
#include "runner/figures/run_figures.hpp"
#include "solver/scenes/kind_names.hpp"
#include "solver/io/result_keys.hpp"

namespace shpb::runner::figures {

namespace {

void draw(const RunData& run, Plot& p) {
  const auto& t = run.at("/specimen/time");
  const auto& sigma = run.at("/specimen/stress");
  const bool brazilian = run.scene_type == solver::kind_names::kShpbBrazilian;
  std::string& s = p.script;
  s += "set title " + gp_quote(run_title(run)) + " noenhanced\n";
  s += "set xlabel 'time at the faces [us]' noenhanced\n";
  s += std::string("set ylabel ") +
       (brazilian ? "'tensile stress 2P/(pi D t) [MPa]'" : "'axial stress F_b/A_s [MPa]'") +
       " noenhanced\nset grid\nset key top left font ',7' samplen 2\nset xzeroaxis\n";
  const size_t k = argmax(sigma);
  const double peak = sigma.empty() ? 0 : sigma[k] * 1e-6;
  const double tp = run.number("peak_time_us").value_or(k < t.size() ? t[k] * 1e6 : 0);
  const double strength = run.number(solver::result_keys::kDynamicStrength).value_or(peak);
  std::string extra;
  if (peak > 0) {
    double lo = 0;
    for (double v : sigma) lo = std::min(lo, v * 1e-6);
    s += "set yrange [" + gp_number(lo - 0.05 * peak) + ":" + gp_number(1.3 * peak) + "]\n";
    extra += ", \\\n     " + p.data_file("peak.dat", gp_number(tp) + " " + gp_number(strength) + "\n") +
             " using 1:2 with points pt 7 ps 1.2 lc rgb '#d62728' title " +
             gp_quote(text("peak: %.3g MPa at %.4g us", strength, tp)) + " noenhanced";
  }
  if (const auto tau = run.number("tau_prime_us"); brazilian && tau && peak > 0) {
    const double y = 1.12 * peak;
    s += "set arrow 1 from " + gp_number(tp - *tau) + "," + gp_number(y) + " to " + gp_number(tp) + "," + gp_number(y) +
         " heads size screen 0.01,90 lw 1.2 lc rgb '#444444'\n";
    s += "set label 1 " + gp_quote(text("tau' = %.4g us", *tau)) + " at " + gp_number(tp - *tau / 2) + "," +
         gp_number(y) + " center offset 0,0.7 noenhanced font ',7'\n";
  }
  const auto& w = run.result.contains("fit_window_us") ? run.result["fit_window_us"] : nlohmann::json();
  if (brazilian && w.is_array() && w.size() == 2 && w[0].is_number() && w[1].is_number()) {
    const double a = w[0], b = w[1];
    std::vector<double> tu(t.size()), su(sigma.size());
    for (size_t i = 0; i < t.size(); ++i) tu[i] = t[i] * 1e6;
    for (size_t i = 0; i < sigma.size(); ++i) su[i] = sigma[i] * 1e-6;
    if (const auto line = fit_line(tu, su, a, b)) {
      const double pad = 0.3 * (b - a);
      const auto y = [&](double x) { return line->first * x + line->second; };
      extra += ", \\\n     " +
               p.data_file("fit.dat", gp_number(a - pad) + " " + gp_number(y(a - pad)) + "\n" + gp_number(b + pad) +
                                          " " + gp_number(y(b + pad)) + "\n") +
               " using 1:2 with lines lw 2 lc rgb '#2ca02c' title " +
               gp_quote(text("fit over %.4g-%.4g us: %.4g GPa/s", a, b, line->first * 1e3)) + " noenhanced";
      s += "set object 2 rectangle from " + gp_number(a) + ", graph 0 to " + gp_number(b) +
           ", graph 1 behind fillcolor rgb '#eef6ee' fillstyle solid 1.0 noborder\n";
    }
  }
  s += "plot " + p.data_file("stress.dat", xy_rows(t, sigma, 1e6, 1e-6)) +
       " using 1:2 with lines lw 1.5 lc rgb '#1f77b4' title 'specimen stress' noenhanced" + extra + "\n";
}

}  // namespace

const RunFigure& stress_figure() {
  static const RunFigure f{"stress", "specimen stress against time with tau', the fitted slope and the peak (Fig. 14)",
                           [](const RunData& r) { return r.has("/specimen/time"); }, draw};
  return f;
}

}  // namespace shpb::runner::figures
