// runner/figures/figure_faces: the waves shifted to the specimen's faces (strain, tension > 0, left axis) with the face
// forces F_a = E A (eps_I + eps_R) and F_b = E A eps_T (kN, right axis, compression > 0), and the
// equilibrium window shaded: the loading phase the analysis checks (solver/analysis.cpp, docs/model.md
// "Analysis"), from the last time F_b is below 2 % of its peak before the peak, to the peak. The
// window is recomputed here from /faces/b (run.h5 does not store it); its equilibrium error and verdict
// are result.json's.
#include "runner/figures/figure_util.hpp"
#include "runner/figures/run_figures.hpp"

namespace shpb::runner::figures {

namespace {

void draw(const RunData& run, Plot& p) {
  std::string& s = p.script;
  s += "set title " + gp_quote(run_title(run)) + " noenhanced\n";
  s += "set xlabel 'time at the faces [us]' noenhanced\nset ylabel 'strain [1e-6]' noenhanced\n";
  s += "set y2label 'face force [kN]' noenhanced\nset ytics nomirror\nset y2tics\n";
  // The key below the axes, in two columns of a wide figure: over the axes it covered F_b and the y axis.
  s += "set grid\nset key below horizontal Left reverse font ',7' samplen 2 width -6 maxcols 2\nset xzeroaxis\n";
  const auto& tb = run.at("/faces/b/time");
  const auto& fb = run.at("/faces/b/force");
  std::string window_key;  // the shaded window's key entry
  if (!fb.empty()) {
    const size_t k = argmax(fb);
    size_t j = k;
    while (j > 0 && fb[j - 1] >= 0.02 * fb[k]) --j;
    if (fb[k] > 0 && k < tb.size()) {
      const auto eq = run.number("equilibrium_error");
      const bool ok = run.result.contains("equilibrium_ok") && run.result["equilibrium_ok"].is_boolean() &&
                      run.result["equilibrium_ok"].get<bool>();
      s += "set object 1 rectangle from " + gp_number(tb[j] * 1e6) + ", graph 0 to " + gp_number(tb[k] * 1e6) +
           ", graph 1 behind fillcolor rgb '#e6e6e6' fillstyle solid 1.0 noborder\n";
      window_key = "keyentry with boxes fillstyle solid 1.0 noborder fillcolor rgb '#e6e6e6' title " +
                   gp_quote(eq ? text("equilibrium window: error %.3f (%s)", *eq, ok ? "passes 0.15" : "fails 0.15")
                               : std::string("equilibrium window")) +
                   " noenhanced, \\\n     ";
    }
  }
  Range strain;
  for (const char* w : {"incident", "reflected", "transmitted"})
    if (run.has(std::string("/waves/") + w + "/strain")) {
      const Range r = range_of({&run.at(std::string("/waves/") + w + "/strain")}, 1e6);
      strain.lo = std::min(strain.lo, r.lo), strain.hi = std::max(strain.hi, r.hi);
    }
  if (strain.valid())
    s += "set yrange [" + gp_number(strain.padded(0.08).lo) + ":" + gp_number(strain.padded(0.08).hi) + "]\n";
  const Range force = range_of({&fb, &run.at("/faces/a/force")}, 1e-3).padded(0.08);
  if (force.valid()) s += "set y2range [" + gp_number(force.lo) + ":" + gp_number(force.hi) + "]\n";
  std::string plot = "plot " + window_key;
  const char* colours[] = {"#1f77b4", "#ff7f0e", "#2ca02c"};
  int i = 0;
  for (const char* w : {"incident", "reflected", "transmitted"}) {
    const std::string g = std::string("/waves/") + w;
    if (!run.has(g + "/time")) continue;
    plot += p.data_file(std::string(w) + ".dat", xy_rows(run.at(g + "/time"), run.at(g + "/strain"), 1e6, 1e6)) +
            " using 1:2 axes x1y1 with lines lw 1.2 lc rgb '" + colours[i++] + "' title " +
            gp_quote(std::string(w) + " wave") + " noenhanced, \\\n     ";
  }
  plot +=
      p.data_file("fa.dat", xy_rows(run.at("/faces/a/time"), run.at("/faces/a/force"), 1e6, 1e-3)) +
      " using 1:2 axes x1y2 with lines lw 2 dt 2 lc rgb '#000000' title 'F_a (incident face)' noenhanced, \\\n     ";
  plot += p.data_file("fb.dat", xy_rows(tb, fb, 1e6, 1e-3)) +
          " using 1:2 axes x1y2 with lines lw 2 lc rgb '#d62728' title 'F_b (transmission face)' noenhanced\n";
  s += plot;
}

}  // namespace

const RunFigure& faces_figure() {
  static const RunFigure f{"faces", "waves shifted to the faces with F_a, F_b and the equilibrium window",
                           [](const RunData& r) { return r.has("/faces/b/time") && r.has("/faces/a/time"); }, draw,
                           /*wide=*/true};  // room for its key's two columns below the axes
  return f;
}

}  // namespace shpb::runner::figures
