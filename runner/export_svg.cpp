// runner/export_svg: the DIF figure, drawn by gnuplot (svg terminal): DIF against the strain rate of
// method 1, 2 or 3 (ExportOptions::rate_method) on a log x axis, one series per (wave, beta'_n,
// beta'_s) group, titled with Table::title. Only done runs with a DIF and a positive rate are plotted.
// Escaping (gp_quote): every string in the script is a single-quoted gnuplot string, in which only a
// quote is special (written twice); gnuplot does no backslash, backquote (shell) or macro substitution
// inside single quotes, and `noenhanced` keeps ^ _ @ & { } literal. Control characters (a newline
// would end the command) become spaces. gnuplot writes & < > into the SVG as entities itself.
// gnuplot runs from PATH with the script as its only argument (posix_spawnp, no shell).
// A program linking the figures library draws the page's DIF figure instead (runner/figures/dif_figure:
// colour by wave, marker by beta' pair, beta' in 1e4): it sets dif_svg_renderer() when it is loaded, so
// `shpb study export --format svg`, the study's exports and /export/svg show one figure. This drawing
// is what a program of the runner library alone gets.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <fstream>
#include <map>
#include <ostream>
#include <sstream>
#include <stdexcept>

#include "runner/table_writer.hpp"
#include "runner/gnuplot_quote.hpp"
#include "runner/scratch_dir.hpp"

extern char** environ;

namespace shpb::runner {

std::function<std::string(const Table&, int)>& dif_svg_renderer();  // declared in runner/figures/dif_figure.cpp too

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::optional<double> number(const json& v) {
  if (v.is_number()) return v.get<double>();
  return std::nullopt;
}

std::string plot(const Table& table, int rate_method) {
  // Group plottable runs (done, DIF known, positive rate) by (wave, beta'_n, beta'_s).
  const Column& rate_column =
      column("strain_rate_" + std::to_string(rate_method == 1 || rate_method == 3 ? rate_method : 2) + "_per_s");
  const Column& dif_column = column("DIF");
  std::vector<std::pair<std::string, std::vector<std::pair<double, double>>>> series;
  std::map<std::string, size_t> index;
  for (const auto& r : table.rows) {
    const auto dif = number(dif_column.value(r));
    const auto rate = number(rate_column.value(r));
    if (!dif || !rate || !(*rate > 0)) continue;
    const std::string name = label_text(column("wave").value(r)) + " beta'=(" + label_text(column("beta_n").value(r)) +
                             ", " + label_text(column("beta_s").value(r)) + ")";
    auto [it, inserted] = index.try_emplace(name, series.size());
    if (inserted) series.push_back({name, {}});
    series[it->second].second.emplace_back(*rate, *dif);
  }
  if (series.empty()) throw NothingToPlot("no run has both a DIF and a positive strain rate yet: nothing to plot");

  const ScratchDir scratch("shpb-plot");
  const fs::path& dir = scratch.path();
  {
    std::ofstream data(dir / "dif.dat");
    for (auto& [name, pts] : series) {
      std::sort(pts.begin(), pts.end());
      for (const auto& [x, y] : pts) data << number_text(x, 10) << " " << number_text(y, 10) << "\n";
      data << "\n\n";
    }
    std::ofstream gp(dir / "plot.gp");
    gp << "set terminal svg size 800,560 dynamic font 'Helvetica,12'\n"
       << "set output " << gp_quote((dir / "dif.svg").string()) << "\n"
       << "set logscale x\nset grid\nset key outside right top\n"
       << "set xlabel 'strain rate (method " << rate_method << ") [1/s]'\nset ylabel 'DIF [-]'\n";
    if (!table.title.empty()) gp << "set title " << gp_quote(table.title) << " noenhanced\n";
    gp << "plot ";
    for (size_t i = 0; i < series.size(); ++i)
      gp << (i ? ", \\\n     " : "") << gp_quote((dir / "dif.dat").string()) << " index " << i
         << " using 1:2 with linespoints pt " << (5 + 2 * (i % 4)) << " title " << gp_quote(series[i].first)
         << " noenhanced";
    gp << "\n";
  }
  const std::string script = (dir / "plot.gp").string();
  std::vector<char*> argv = {const_cast<char*>("gnuplot"), const_cast<char*>(script.c_str()), nullptr};
  pid_t pid = 0;
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 2, (dir / "gnuplot.err").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  const int rc = posix_spawnp(&pid, "gnuplot", &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    throw std::runtime_error("gnuplot not found on PATH: the SVG figure needs it (Debian: apt install gnuplot-nox)");
  }
  int status = 0;
  waitpid(pid, &status, 0);
  std::ifstream in(dir / "dif.svg");
  std::stringstream ss;
  ss << in.rdbuf();
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || ss.str().empty()) {
    std::ifstream e(dir / "gnuplot.err");
    std::stringstream es;
    es << e.rdbuf();
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    throw std::runtime_error(code == 127
                                 ? "gnuplot not found on PATH: the SVG figure needs it (apt install gnuplot-nox)"
                                 : "gnuplot failed: " + es.str());
  }
  return ss.str();
}

class SvgWriter : public TableWriter {
 public:
  std::string name() const override { return "svg"; }
  std::string extension() const override { return "svg"; }
  std::string content_type() const override { return "image/svg+xml"; }
  bool has_summary() const override { return false; }
  bool is_figure() const override { return true; }
  void write(const Table& table, const ExportOptions& options, std::ostream& out) const override {
    const auto& drawn = dif_svg_renderer();
    out << (drawn ? drawn(table, options.rate_method) : plot(table, options.rate_method));
  }
};

}  // namespace

std::function<std::string(const Table&, int)>& dif_svg_renderer() {
  static std::function<std::string(const Table&, int)> renderer;
  return renderer;
}

const TableWriter& svg_writer() {
  static const SvgWriter w;
  return w;
}

}  // namespace shpb::runner
