// runner/figures/dif_figure: see dif_figure.hpp.
#include "runner/figures/dif_figure.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include "runner/figures/figure_util.hpp"
#include "runner/figures/literature_dif.hpp"
#include "solver/scenes/kind_names.hpp"

namespace shpb::runner {
std::function<std::string(const Table&, int)>& dif_svg_renderer();  // runner/export_svg.cpp
}

namespace shpb::runner::figures {

std::string_view embedded_reference(std::string_view name);  // generated from studies/reference/ by CMake

using nlohmann::json;

const std::vector<Table7Point>& paper_table7() {
  static const std::vector<Table7Point> points = [] {
    std::vector<Table7Point> out;
    std::istringstream in{std::string(embedded_reference("paper_table7_dif.csv"))};
    bool header = true;
    for (std::string line; std::getline(in, line);) {
      if (line.empty() || line[0] == '#') continue;
      if (header) {  // wave,beta_n,beta_s,dynamic_tensile_strength_MPa,strain_rate_1..3_per_s,DIF
        header = false;
        continue;
      }
      Table7Point p;
      std::replace(line.begin(), line.end(), ',', ' ');
      std::istringstream row(line);
      row >> p.wave >> p.beta_n >> p.beta_s >> p.strength_MPa >> p.rate[0] >> p.rate[1] >> p.rate[2] >> p.dif;
      if (!row) throw std::logic_error("embedded paper_table7_dif.csv: bad row '" + line + "'");
      out.push_back(p);
    }
    return out;
  }();
  return points;
}

namespace {

std::optional<double> number_of(const json& v) {
  return v.is_number() ? std::optional<double>(v.get<double>()) : std::nullopt;
}

bool is_table7_row(const TableRow& r) {
  const json& l = r.labels;
  if (!l.is_object() || l.value("type", json()) != solver::kind_names::kShpbBrazilian) return false;
  const json w = l.value("wave", json());
  if (!w.is_string()) return false;
  const std::string ws = w;
  if (ws != "wave1" && ws != "wave2" && ws != "wave3") return false;
  const auto bn = number_of(l.value("beta_n", json())), bs = number_of(l.value("beta_s", json()));
  if (!bn || !bs) return false;
  for (const auto& p : paper_table7())
    if (p.wave == ws[4] - '0' && p.beta_n == *bn && p.beta_s == *bs) return true;
  return false;
}

}  // namespace

bool is_paper_study(const Table& table) { return std::any_of(table.rows.begin(), table.rows.end(), is_table7_row); }

namespace {

// Colour by wave: the paper's three waves first, any other wave (a file, a record) after them.
const char* const kWaveColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd",
                                    "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};
// Marker by beta' pair (filled shapes, open shapes, crosses); the open circle (pt 6) is the paper's.
const int kMarkers[] = {7, 5, 9, 11, 13, 15, 4, 8, 10, 12, 14, 1, 2, 3};
constexpr size_t kMarkerCount = sizeof kMarkers / sizeof kMarkers[0];
const double kMarkerSizes[] = {1.1, 1.6, 0.7};  // past kMarkerCount pairs, the shapes again at another size

// "12.7/1.27": a beta' pair in units of 1e4, as the paper prints it.
std::string beta_text(std::optional<double> n, std::optional<double> s) {
  const auto one = [](std::optional<double> v) { return v ? text("%g", *v / 1e4) : std::string("?"); };
  return one(n) + "/" + one(s);
}

struct Series {
  size_t wave = 0, beta = 0;                      // indices into the figure's waves and beta' pairs
  std::vector<std::pair<double, double>> points;  // (rate, DIF)
};

}  // namespace

SeriesStyle dif_series_style(size_t wave_index, size_t beta_index) {
  const size_t shapes = kMarkerCount * (sizeof kMarkerSizes / sizeof kMarkerSizes[0]);
  return {kWaveColours[wave_index % (sizeof kWaveColours / sizeof kWaveColours[0])],
          kMarkers[beta_index % kMarkerCount], kMarkerSizes[(beta_index % shapes) / kMarkerCount]};
}

std::string render_dif_figure(const Table& table, const DifFigureOptions& o, Format format) {
  if (o.rate_method < 1 || o.rate_method > 3)
    throw std::invalid_argument("rate method " + std::to_string(o.rate_method) + " (expected 1, 2 or 3)");
  const Column& rate_column = column("strain_rate_" + std::to_string(o.rate_method) + "_per_s");
  const Column& dif_column = column("DIF");
  // Waves in order of their names (wave1, wave2, wave3 first), beta' pairs in numeric order.
  std::vector<std::string> waves;
  std::vector<std::pair<std::optional<double>, std::optional<double>>> betas;
  struct Point {
    std::string wave;
    std::pair<std::optional<double>, std::optional<double>> beta;
    double rate, dif;
  };
  std::vector<Point> points;
  double lo = INFINITY, hi = 0;
  std::string bounds;  // runs whose DIF is only a lower bound, drawn again as upward triangles
  for (const auto& r : table.rows) {
    const auto dif = number_of(dif_column.value(r));
    const auto rate = number_of(rate_column.value(r));
    if (!dif || !rate || !(*rate > 0) || !std::isfinite(*dif) || !std::isfinite(*rate)) continue;
    if (r.dif_lower_bound.value_or(false)) bounds += gp_number(*rate) + " " + gp_number(*dif) + "\n";
    const auto bn = number_of(column("beta_n").value(r)), bs = number_of(column("beta_s").value(r));
    points.push_back({label_text(column("wave").value(r)), {bn, bs}, *rate, *dif});
    lo = std::min(lo, *rate), hi = std::max(hi, *rate);
  }
  const bool paper = o.paper == PaperOverlay::on || (o.paper == PaperOverlay::automatic && is_paper_study(table));
  if (points.empty() && !paper && !o.literature)
    throw NothingToPlot("no run has both a DIF and a positive strain rate yet: nothing to plot");
  if (paper)
    for (const char* w : {"wave1", "wave2", "wave3"}) waves.push_back(w);
  for (const auto& q : points) {
    if (std::find(waves.begin(), waves.end(), q.wave) == waves.end()) waves.push_back(q.wave);
    if (std::find(betas.begin(), betas.end(), q.beta) == betas.end()) betas.push_back(q.beta);
  }
  std::stable_sort(waves.begin(), waves.end());
  std::sort(betas.begin(), betas.end());
  const auto index_of = [](const auto& list, const auto& v) {
    return static_cast<size_t>(std::find(list.begin(), list.end(), v) - list.begin());
  };
  std::vector<Series> series;
  for (const auto& q : points) {
    const size_t w = index_of(waves, q.wave), b = index_of(betas, q.beta);
    auto it = std::find_if(series.begin(), series.end(), [&](const Series& x) { return x.wave == w && x.beta == b; });
    if (it == series.end()) it = series.insert(series.end(), Series{w, b, {}});
    it->points.emplace_back(q.rate, q.dif);
  }
  if (paper)
    for (const auto& p : paper_table7())
      lo = std::min(lo, p.rate[o.rate_method - 1]), hi = std::max(hi, p.rate[o.rate_method - 1]);
  if (!(hi > 0)) lo = 1, hi = 1000;
  const double x0 = std::pow(10.0, std::floor(std::log10(lo))), x1 = std::pow(10.0, std::ceil(std::log10(hi * 1.0001)));

  Plot p;
  std::string& s = p.script;
  // The key sits right of the axes, one entry a line: one per wave (its colour), one per beta' pair (its
  // marker), then the paper's points and the curves; the data series themselves carry no title. Its
  // width is widened by an eighth of the longest entry (gnuplot's estimate alone clips the svg's text).
  s += "set logscale x\nset grid\nset key outside right top vertical Left reverse samplen 1.5 noenhanced maxrows "
       "__ROWS__ "
       "width __WIDTH__ title 'wave: colour, beta''_n/beta''_s x1e4: marker' noenhanced font ',7'\n";
  s += "set xrange [" + gp_number(x0) + ":" + gp_number(x1) + "]\n";
  s += "set xlabel " + gp_quote(text("strain rate, method (%d) [1/s]", o.rate_method)) + " noenhanced\n";
  s += "set ylabel 'DIF = dynamic / static strength [-]' noenhanced\n";
  if (!table.title.empty()) s += "set title " + gp_quote(table.title) + " noenhanced\n";
  std::vector<std::string> plots, keys;
  size_t longest = std::string("wave: colour, beta'_n/beta'_s x1e4: marker").size();
  const auto key = [&](const std::string& entry, const std::string& title) {
    keys.push_back("keyentry " + entry + " title " + gp_quote(title) + " noenhanced");
    longest = std::max(longest, title.size() + 4);
  };
  for (size_t w = 0; w < waves.size(); ++w)
    key(std::string("with lines lw 4 lc rgb '") + dif_series_style(w, 0).colour + "'", waves[w]);
  for (size_t b = 0; b < betas.size(); ++b) {
    const SeriesStyle st = dif_series_style(0, b);
    key(text("with points pt %d ps %g lc rgb '#000000'", st.point_type, st.point_size),
        "beta' " + beta_text(betas[b].first, betas[b].second));
  }
  for (size_t i = 0; i < series.size(); ++i) {
    auto& pts = series[i].points;
    std::sort(pts.begin(), pts.end());
    std::string rows;
    for (const auto& [x, y] : pts) rows += gp_number(x) + " " + gp_number(y) + "\n";
    const SeriesStyle st = dif_series_style(series[i].wave, series[i].beta);
    plots.push_back(p.data_file("run" + std::to_string(i) + ".dat", rows) +
                    text(" using 1:2 with linespoints lw 1.2 pt %d ps %g lc rgb '%s' notitle", st.point_type,
                         st.point_size, st.colour));
  }
  // The seed spread: where a (wave, beta') group has several done runs, its mean with +-1 sample
  // standard deviation in both axes.
  std::string spread;
  for (const auto& g : summarize(table.rows)) {
    const Stat& r = o.rate_method == 1 ? g.rate1 : o.rate_method == 2 ? g.rate2 : g.rate3;
    if (g.dif.n < 2 || !g.dif.mean || !g.dif.std || !r.mean || !r.std || !(*r.mean > 0)) continue;
    spread += gp_number(*r.mean) + " " + gp_number(*g.dif.mean) + " " + gp_number(*r.std) + " " +
              gp_number(*g.dif.std) + "\n";
  }
  if (!spread.empty()) {
    key("with xyerrorbars pt 1 ps 1.5 lw 1.2 lc rgb '#444444'", "seed mean +- sd");
    plots.push_back(p.data_file("spread.dat", spread) +
                    " using 1:2:3:4 with xyerrorbars pt 1 ps 1.5 lw 1.2 lc rgb '#444444' notitle");
  }
  if (!bounds.empty()) {
    key("with points pt 8 ps 2 lw 1.5 lc rgb '#000000'", "lower bound (the pulse or the window set the peak)");
    plots.push_back(p.data_file("bounds.dat", bounds) +
                    " using 1:2 with points pt 8 ps 2 lw 1.5 lc rgb '#000000' notitle");
  }
  if (paper) {
    key("with points pt 6 ps 2 lw 1.5 lc rgb '#444444'", "Table 7 (paper), beta' x1e4 beside");
    for (int wave = 1; wave <= 3; ++wave) {
      const char* colour = dif_series_style(index_of(waves, "wave" + std::to_string(wave)), 0).colour;
      std::string rows;
      for (const auto& q : paper_table7())
        if (q.wave == wave) {
          const double x = q.rate[o.rate_method - 1];
          rows += gp_number(x) + " " + gp_number(q.dif) + "\n";
          s += "set label " + gp_quote(beta_text(q.beta_n, q.beta_s)) + " at " + gp_number(x) + "," + gp_number(q.dif) +
               " offset 0.9,0.45 font ',6' tc rgb '" + colour + "' noenhanced\n";
        }
      plots.push_back(p.data_file("paper" + std::to_string(wave) + ".dat", rows) +
                      " using 1:2 with points pt 6 ps 2 lw 1.5 lc rgb '" + colour + "' notitle");
    }
  }
  if (o.literature) {
    std::string ceb, fib;
    for (int i = 0; i <= 200; ++i) {
      const double x = x0 * std::pow(x1 / x0, i / 200.0);
      ceb += gp_number(x) + " " + gp_number(ceb_fip_1990_tension_dif(x, o.fcm_MPa)) + "\n";
      fib += gp_number(x) + " " + gp_number(fib_mc2010_tension_dif(x)) + "\n";
    }
    const std::string ceb_title = text("CEB-FIP 1990 (f_cm = %g MPa)", o.fcm_MPa);
    plots.push_back(p.data_file("ceb.dat", ceb) + " using 1:2 with lines lw 1.5 dt 2 lc rgb '#000000' title " +
                    gp_quote(ceb_title) + " noenhanced");
    plots.push_back(p.data_file("fib.dat", fib) +
                    " using 1:2 with lines lw 1.5 dt 4 lc rgb '#000000' title 'fib Model Code 2010' noenhanced");
    longest = std::max(longest, ceb_title.size() + 4);
  }
  const size_t entries = keys.size() + (o.literature ? 2 : 0);
  s.replace(s.find("__ROWS__"), 8, std::to_string(std::max<size_t>(entries, 1)));  // one column
  s.replace(s.find("__WIDTH__"), 9, std::to_string(2 + longest / 8));
  s += "plot ";
  std::vector<std::string> all = keys;
  all.insert(all.end(), plots.begin(), plots.end());
  for (size_t i = 0; i < all.size(); ++i) s += (i ? ", \\\n     " : "") + all[i];
  s += "\n";
  return p.render(format, /*wide=*/true, std::max(3.4, 1.2 + 0.16 * static_cast<double>(entries)));
}

namespace {

// The runner's svg export (runner/export_svg.cpp) draws this figure wherever this file is linked.
const bool registered = [] {
  runner::dif_svg_renderer() = [](const Table& table, int rate_method) {
    DifFigureOptions o;
    o.rate_method = rate_method == 1 || rate_method == 3 ? rate_method : 2;
    return render_dif_figure(table, o, Format::svg);
  };
  return true;
}();

}  // namespace

}  // namespace shpb::runner::figures
