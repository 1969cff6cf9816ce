// runner/figures/figure_static: a static test's stress against strain: the axial strain (compression > 0)
// and, to the left, minus the lateral strain (expansion > 0 as stored), both against the platen stress
// (UCS: F / A; Brazilian: 2 P / (pi D t)), with the E and nu window shaded: 40-60 % of the peak stress
// on the rise, where the solver takes E (axial slope) and nu (lateral over axial slope). The lines
// drawn are refitted here over that window; the E and nu printed are result.json's.
#include "runner/figures/figure_util.hpp"
#include "runner/figures/run_figures.hpp"

namespace shpb::runner::figures {

namespace {

void draw(const RunData& run, Plot& p) {
  const auto& strain = run.at("/curve/strain");
  const auto& stress = run.at("/curve/stress");
  const std::vector<double> none;
  const auto& lateral = run.has("/curve/lateral_strain") ? run.at("/curve/lateral_strain") : none;
  std::string& s = p.script;
  s += "set title " + gp_quote(run_title(run)) + " noenhanced\n";
  s += "set xlabel 'strain [1e-3] (axial > 0, lateral < 0)' noenhanced\nset ylabel 'stress [MPa]' noenhanced\n";
  s += "set grid\nset key bottom right font ',7' opaque samplen 2\nset yzeroaxis\n";
  const size_t k = argmax(stress);
  const double peak = stress.empty() ? 0 : stress[k] * 1e-6;
  std::string extra;
  const auto E = run.number("E_GPa"), nu = run.number("nu");
  bool has_lateral = false;
  for (double v : lateral) has_lateral = has_lateral || v != 0;
  if (peak > 0) {
    s += "set object 1 rectangle from graph 0, first " + gp_number(0.4 * peak) + " to graph 1, first " +
         gp_number(0.6 * peak) + " behind fillcolor rgb '#e6e6e6' fillstyle solid 1.0 noborder\n";
    s += "set label 1 " +
         gp_quote(std::string("40-60 % of the peak") + (E ? text(": E = %.3g GPa", *E) : std::string()) +
                  (nu && has_lateral ? text(", nu = %.3g", *nu) : std::string())) +
         " at graph 0.02, first " + gp_number(0.62 * peak) + " noenhanced font ',7'\n";
    // Refit the axial line over the window on the rise (stress in MPa against strain in 1e-3: GPa).
    std::vector<double> e, sg;
    for (size_t i = 0; i <= k && i < strain.size(); ++i)
      if (stress[i] * 1e-6 >= 0.4 * peak && stress[i] * 1e-6 <= 0.6 * peak)
        e.push_back(strain[i] * 1e3), sg.push_back(stress[i] * 1e-6);
    if (const auto line = fit_line(sg, e, 0.4 * peak, 0.6 * peak))  // strain as a function of stress
      extra += ", \\\n     " +
               p.data_file("e_fit.dat", gp_number(line->second) + " 0\n" +
                                            gp_number(line->first * 0.8 * peak + line->second) + " " +
                                            gp_number(0.8 * peak) + "\n") +
               " using 1:2 with lines lw 2 lc rgb '#2ca02c' title " +
               gp_quote(text("axial fit: %.3g GPa", 1.0 / line->first)) + " noenhanced";
    s += "set yrange [0:" + gp_number(1.15 * peak) + "]\n";
  }
  std::vector<double> minus_lateral(lateral.size());
  for (size_t i = 0; i < lateral.size(); ++i) minus_lateral[i] = -lateral[i];
  s += "plot " + p.data_file("axial.dat", xy_rows(strain, stress, 1e3, 1e-6)) +
       " using 1:2 with lines lw 1.5 lc rgb '#1f77b4' title 'axial strain' noenhanced";
  if (has_lateral)
    s += ", \\\n     " + p.data_file("lateral.dat", xy_rows(minus_lateral, stress, 1e3, 1e-6)) +
         " using 1:2 with lines lw 1.5 lc rgb '#ff7f0e' title 'lateral strain' noenhanced";
  s += extra + "\n";
}

}  // namespace

const RunFigure& static_curve_figure() {
  static const RunFigure f{"stress_strain", "static stress against strain with the E and nu window",
                           [](const RunData& r) { return r.has("/curve/stress") && r.has("/curve/strain"); }, draw};
  return f;
}

}  // namespace shpb::runner::figures
