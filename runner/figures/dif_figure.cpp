// runner/figures/dif_figure: see dif_figure.hpp.
#include "runner/figures/dif_figure.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include "runner/figures/figure_util.hpp"
#include "runner/figures/literature_dif.hpp"
#include "solver/scenes/kind_names.hpp"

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

std::string render_dif_figure(const Table& table, const DifFigureOptions& o, Format format) {
  if (o.rate_method < 1 || o.rate_method > 3)
    throw std::invalid_argument("rate method " + std::to_string(o.rate_method) + " (expected 1, 2 or 3)");
  const Column& rate_column = column("strain_rate_" + std::to_string(o.rate_method) + "_per_s");
  const Column& dif_column = column("DIF");
  std::vector<std::pair<std::string, std::vector<std::pair<double, double>>>> series;
  std::map<std::string, size_t> index;
  double lo = INFINITY, hi = 0;
  for (const auto& r : table.rows) {
    const auto dif = number_of(dif_column.value(r));
    const auto rate = number_of(rate_column.value(r));
    if (!dif || !rate || !(*rate > 0) || !std::isfinite(*dif) || !std::isfinite(*rate)) continue;
    const std::string name = label_text(column("wave").value(r)) + " beta'=(" + label_text(column("beta_n").value(r)) +
                             ", " + label_text(column("beta_s").value(r)) + ")";
    auto [it, inserted] = index.try_emplace(name, series.size());
    if (inserted) series.push_back({name, {}});
    series[it->second].second.emplace_back(*rate, *dif);
    lo = std::min(lo, *rate), hi = std::max(hi, *rate);
  }
  const bool paper = o.paper == PaperOverlay::on || (o.paper == PaperOverlay::automatic && is_paper_study(table));
  if (series.empty() && !paper && !o.literature)
    throw std::runtime_error("no run has both a DIF and a positive strain rate yet: nothing to plot");
  if (paper)
    for (const auto& p : paper_table7()) lo = std::min(lo, p.rate[o.rate_method - 1]), hi = std::max(hi, p.rate[o.rate_method - 1]);
  if (!(hi > 0)) lo = 1, hi = 1000;
  const double x0 = std::pow(10.0, std::floor(std::log10(lo))), x1 = std::pow(10.0, std::ceil(std::log10(hi * 1.0001)));

  Plot p;
  std::string& s = p.script;
  // The key sits right of the axes, one entry a line: the figure grows with the series.
  s += "set logscale x\nset grid\nset key outside right top vertical Left reverse samplen 2 noenhanced maxrows __ROWS__\n";
  s += "set xrange [" + gp_number(x0) + ":" + gp_number(x1) + "]\n";
  s += "set xlabel " + gp_quote(text("strain rate, method (%d) [1/s]", o.rate_method)) + " noenhanced\n";
  s += "set ylabel 'DIF = dynamic / static strength [-]' noenhanced\n";
  if (!table.title.empty()) s += "set title " + gp_quote(table.title) + " noenhanced\n";
  std::vector<std::string> plots;
  for (size_t i = 0; i < series.size(); ++i) {
    auto& pts = series[i].second;
    std::sort(pts.begin(), pts.end());
    std::string rows;
    for (const auto& [x, y] : pts) rows += gp_number(x) + " " + gp_number(y) + "\n";
    plots.push_back(p.data_file("run" + std::to_string(i) + ".dat", rows) + " using 1:2 with linespoints pt " +
                    std::to_string(5 + 2 * (i % 4)) + " lc " + std::to_string(i % 8 + 1) + " title " +
                    gp_quote(series[i].first) + " noenhanced");
  }
  if (paper) {
    s += "set label 'paper points: beta''_n/beta''_s x1e4' at graph 0.01, graph 0.96 font ',7' noenhanced\n";
    const char* colours[] = {"#555555", "#8c564b", "#9467bd"};
    for (int wave = 1; wave <= 3; ++wave) {
      std::string rows;
      for (const auto& q : paper_table7())
        if (q.wave == wave) {
          const double x = q.rate[o.rate_method - 1];
          rows += gp_number(x) + " " + gp_number(q.dif) + "\n";
          s += "set label " + gp_quote(text("%g/%g", q.beta_n / 1e4, q.beta_s / 1e4)) + " at " + gp_number(x) + "," +
               gp_number(q.dif) + " offset 0.6,0.35 font ',6' tc rgb '" + colours[wave - 1] + "' noenhanced\n";
        }
      plots.push_back(p.data_file("paper" + std::to_string(wave) + ".dat", rows) +
                      " using 1:2 with points pt 6 ps 1.3 lw 1.5 lc rgb '" + colours[wave - 1] + "' title " +
                      gp_quote(text("Table 7 (paper), wave %d", wave)) + " noenhanced");
    }
  }
  if (o.literature) {
    std::string ceb, fib;
    for (int i = 0; i <= 200; ++i) {
      const double x = x0 * std::pow(x1 / x0, i / 200.0);
      ceb += gp_number(x) + " " + gp_number(ceb_fip_1990_tension_dif(x, o.fcm_MPa)) + "\n";
      fib += gp_number(x) + " " + gp_number(fib_mc2010_tension_dif(x)) + "\n";
    }
    plots.push_back(p.data_file("ceb.dat", ceb) + " using 1:2 with lines lw 1.5 dt 2 lc rgb '#000000' title " +
                    gp_quote(text("CEB-FIP 1990 (f_cm = %g MPa)", o.fcm_MPa)) + " noenhanced");
    plots.push_back(p.data_file("fib.dat", fib) +
                    " using 1:2 with lines lw 1.5 dt 4 lc rgb '#000000' title 'fib Model Code 2010' noenhanced");
  }
  s.replace(s.find("__ROWS__"), 8, std::to_string(plots.size()));  // one column
  s += "plot ";
  for (size_t i = 0; i < plots.size(); ++i) s += (i ? ", \\\n     " : "") + plots[i];
  s += "\n";
  return p.render(format, /*wide=*/true, std::max(3.4, 1.2 + 0.16 * static_cast<double>(plots.size())));
}

}  // namespace shpb::runner::figures
