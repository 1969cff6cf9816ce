// runner/figures/figure_gauges: the strain gauge signals against time, as the paper's Fig. 12: the
// incident bar's gauge (the incident wave, then the reflected one) and the transmission bar's gauge, in
// microstrain (tension > 0, as stored). The three waves are labelled at their extremes: the incident
// pulse is the incident gauge's compressive minimum, the reflected pulse its tensile maximum (a
// Brazilian disk reflects most of the pulse in tension), the transmitted pulse the transmission gauge's
// minimum.
#include "runner/figures/figure_util.hpp"
#include "runner/figures/run_figures.hpp"

namespace shpb::runner::figures {

namespace {

void draw(const RunData& run, Plot& p) {
  const auto& t = run.at("/gauges/time");
  const auto& inc = run.at("/gauges/incident_strain");
  const auto& tr = run.at("/gauges/transmission_strain");
  const double gi = scene_number(run, "/bars/incident_gauge_mm", 930),
               gt = scene_number(run, "/bars/transmission_gauge_mm", 605);
  const std::string a = p.data_file("incident.dat", xy_rows(t, inc, 1e6, 1e6));
  const std::string b = p.data_file("transmission.dat", xy_rows(t, tr, 1e6, 1e6));
  std::string& s = p.script;
  s += "set title " + gp_quote(run_title(run)) + " noenhanced\n";
  s += "set xlabel 'time [us]' noenhanced\nset ylabel 'strain [1e-6] (tension > 0)' noenhanced\n";
  // The key below the axes (never over a signal); the ranges leave room for the labels inside them.
  s += "set grid\nset key below Left reverse font ',7' samplen 2\nset xzeroaxis\n";
  const Range x = range_of({&t}, 1e6), y = range_of({&inc, &tr}, 1e6).padded(0.18);
  if (x.valid()) s += "set xrange [" + gp_number(x.lo) + ":" + gp_number(x.hi) + "]\n";
  if (y.valid()) s += "set yrange [" + gp_number(y.lo) + ":" + gp_number(y.hi) + "]\n";
  const auto label = [&](const char* what, const std::vector<double>& v, bool at_min) {
    size_t k = 0;
    for (size_t i = 1; i < v.size() && i < t.size(); ++i)
      if (at_min ? v[i] < v[k] : v[i] > v[k]) k = i;
    if (k >= t.size() || !std::isfinite(v[k]) || v[k] == 0) return;
    s += "set label " + gp_quote(what) + " at " + gp_number(t[k] * 1e6) + "," + gp_number(v[k] * 1e6) +
         inside(x, t[k] * 1e6) + (at_min ? ",-0.8" : ",0.8") + " noenhanced font ',7'\n";
  };
  label("incident", inc, true);
  label("reflected", inc, false);
  label("transmitted", tr, true);
  s += "plot " + a + " using 1:2 with lines lw 1.5 lc rgb '#1f77b4' title " +
       gp_quote(text("incident bar gauge (%g mm from face a)", gi)) + " noenhanced, \\\n     " + b +
       " using 1:2 with lines lw 1.5 lc rgb '#d62728' title " +
       gp_quote(text("transmission bar gauge (%g mm from face b)", gt)) + " noenhanced\n";
}

}  // namespace

const RunFigure& gauges_figure() {
  static const RunFigure f{"gauges", "strain gauge signals against time (Fig. 12)",
                           [](const RunData& r) { return r.has("/gauges/time"); }, draw};
  return f;
}

}  // namespace shpb::runner::figures
