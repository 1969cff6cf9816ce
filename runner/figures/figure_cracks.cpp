// runner/figures/figure_cracks: where bonds broke, as the paper's Fig. 16: every break event of
// /cracks (its contact point) projected on a view of the specimen, in two panels, coloured by mode
// (tension, shear) and by time (us). Views, in the specimen's frame (centred at the origin, bars along x):
//   cracks_face  the disk's face (x, y) for a Brazilian disk (loaded along x); the end face (y, z) of the
//                cylinder in compression (and of a static UCS cylinder, axis z: (x, y));
//   cracks_side  compression only: the cylinder's side (x along the bars, y).
// The outline is the nominal specimen (specimen.diameter_mm, thickness_mm of the resolved scene).
#include "runner/figures/figure_util.hpp"
#include "runner/figures/run_figures.hpp"
#include "solver/scenes/kind_names.hpp"

namespace shpb::runner::figures {

namespace kinds = solver::kind_names;

namespace {

struct View {
  int u, v;  // projected coordinates (0 x, 1 y, 2 z)
  const char* xlabel;
  const char* ylabel;
  bool circle;  // circle of diameter D; else a D-by-thickness rectangle (side view)
};

View view_of(const RunData& run, bool side) {
  if (side) return {0, 1, "x, along the bars [mm]", "y [mm]", false};
  if (run.scene_type == kinds::kShpbCompression) return {1, 2, "y [mm]", "z [mm]", true};
  return {0, 1, run.scene_type == kinds::kShpbBrazilian ? "x, along the bars [mm]" : "x [mm]", "y [mm]", true};
}

void draw_view(const RunData& run, Plot& p, bool side) {
  const View view = view_of(run, side);
  const double d = scene_number(run, "/specimen/diameter_mm", 12.7),
               th = scene_number(run, "/specimen/thickness_mm", 12.7);
  const double hu = side ? th / 2 : d / 2, hv = d / 2, m = 1.08;
  std::string tension, shear, timed;
  const Cracks& c = run.cracks;
  for (size_t i = 0; i < c.time.size(); ++i) {
    const double a = c.position[i][view.u] * 1e3, b = c.position[i][view.v] * 1e3, tu = c.time[i] * 1e6;
    if (!std::isfinite(a) || !std::isfinite(b) || !std::isfinite(tu)) continue;
    const std::string row = gp_number(a) + " " + gp_number(b);
    (c.mode[i] == 2 ? shear : tension) += row + "\n";
    timed += row + " " + gp_number(tu) + "\n";
  }
  std::string& s = p.script;
  const std::string outline = view.circle ? "set object 1 circle at 0,0 size " + gp_number(d / 2) +
                                                " fillstyle empty border lc rgb '#000000' lw 1.5 front\n"
                                          : "set object 1 rectangle from " + gp_number(-hu) + "," + gp_number(-hv) +
                                                " to " + gp_number(hu) + "," + gp_number(hv) +
                                                " fillstyle empty border lc rgb '#000000' lw 1.5 front\n";
  const std::string axes = "set size ratio -1\nset xrange [" + gp_number(-m * hu) + ":" + gp_number(m * hu) +
                           "]\nset yrange [" + gp_number(-m * hv) + ":" + gp_number(m * hv) + "]\nset xlabel " +
                           gp_quote(view.xlabel) + " noenhanced\nset ylabel " + gp_quote(view.ylabel) +
                           " noenhanced\n" + outline;
  const std::string title = run_title(run);
  s += "set multiplot layout 1,2 title " + gp_quote(title) + " noenhanced font ',7'\n";
  // Left: by mode.
  s += axes + "set title " +
       gp_quote(text("by mode: %zu tension, %zu shear", run.result.value("bonds_broken_tension", size_t{0}),
                     run.result.value("bonds_broken_shear", size_t{0}))) +
       " noenhanced font ',7'\nset key below font ',7'\n";
  if (timed.empty()) {
    s += "set label 2 'no bond broke' at 0,0 center noenhanced\nplot 1/0 notitle\nunset label 2\n";
  } else {
    std::string plot = "plot ";
    if (!tension.empty())
      plot += p.data_file(side ? "tension_side.dat" : "tension.dat", tension) +
              " using 1:2 with points pt 7 ps 0.35 lc rgb '#1f77b4' title 'tension' noenhanced";
    if (!shear.empty())
      plot += std::string(tension.empty() ? "" : ", ") + p.data_file(side ? "shear_side.dat" : "shear.dat", shear) +
              " using 1:2 with points pt 5 ps 0.45 lc rgb '#d62728' title 'shear' noenhanced";
    s += plot + "\n";
  }
  // Right: by time.
  // The colour bar's unit is in the panel's title: a rotated bar title sat over its tick labels.
  s += "set title 'by break time [us]' noenhanced font ',7'\nunset key\nunset cblabel\n"
       "set palette rgbformulae 30,31,32\nset colorbox\n";
  if (timed.empty()) {
    s += "set label 2 'no bond broke' at 0,0 center noenhanced\nset cbrange [0:1]\nplot 1/0 notitle\n";
  } else {
    s += "plot " + p.data_file(side ? "timed_side.dat" : "timed.dat", timed) +
         " using 1:2:3 with points pt 7 ps 0.35 lc palette notitle\n";
  }
  s += "unset multiplot\n";
}

}  // namespace

const RunFigure& cracks_face_figure() {
  static const RunFigure f{"cracks_face", "break positions on the specimen's face by mode and by time (Fig. 16)",
                           [](const RunData& r) { return r.has("/cracks/time") || r.series.count("/cracks/time"); },
                           [](const RunData& r, Plot& p) { draw_view(r, p, false); }, /*wide=*/true};
  return f;
}

const RunFigure& cracks_side_figure() {
  static const RunFigure f{
      "cracks_side", "break positions on the cylinder's side by mode and by time (compression)",
      [](const RunData& r) { return r.scene_type == kinds::kShpbCompression && r.series.count("/cracks/time"); },
      [](const RunData& r, Plot& p) { draw_view(r, p, true); }, /*wide=*/true};
  return f;
}

}  // namespace shpb::runner::figures
