// api/cli_figures: see cli_figures.hpp. Flags, then the body.
#include "api/cli_figures.hpp"

#include <filesystem>
#include <fstream>
#include <optional>
#include <ostream>

#include "api/cli_flags.hpp"
#include "runner/figures/dif_figure.hpp"
#include "runner/figures/run_figures.hpp"
#include "runner/store.hpp"

namespace shpb::api {

namespace fs = std::filesystem;
using nlohmann::json;
namespace figs = runner::figures;

void declare_figures(CLI::App& app, FiguresFlags& f) {
  app.add_option("RUN", f.run, "a run folder (with run.h5), a run.h5 file, or a run id of the data folder")
      ->type_name("RUN_DIR|RUN_ID");
  add_integer(app, "--study", f.study, 1, INT64_MAX, "a study's DIF against strain rate instead of a run's figures");
  app.add_option("--format", f.format, "figure format")->check(one_of({"svg", "pdf", "png"}))->capture_default_str();
  app.add_option("--out", f.out, "output folder (default RUN_DIR/figures, ./figures-run-ID or ./figures-study-ID)")
      ->type_name("DIR");
  app.add_option("--data", f.data, "data folder for run ids and studies; default $SHPB_DATA, else ./data")
      ->type_name("DIR");
  add_integer(app, "--rate", f.rate, 1, 3, "study: strain rate method of the x axis")->default_str("2");
  app.add_option("--paper", f.paper, "study: the paper's Table 7 points (auto: when the study has Table 7 points)")
      ->check(one_of({"auto", "on", "off"}))
      ->capture_default_str();
  app.add_flag("--literature", f.literature, "study: CEB-FIP 1990 and fib Model Code 2010 tension DIF curves");
  add_number(app, "--fcm-MPa", f.fcm_MPa, NumberKind::positive, "study: f_cm of the CEB-FIP 1990 curve")
      ->default_str("125");
  app.add_flag("--runs", f.runs, "study: also the figures of every done run, in OUT/run-ID/");
  app.footer(
      "Run figures (from run.h5 alone): gauges (Fig. 12), faces (waves at the faces, F_a, F_b, the\n"
      "equilibrium window), stress (Fig. 14: tau', the fitted slope, the peak), cracks_face (Fig. 16) and,\n"
      "in compression, cracks_side; stress_strain for static scenes. Study: dif_rateN.");
}

namespace {

json write_run(const figs::RunData& run, figs::Format format, const fs::path& dir) {
  json list = json::array();
  const auto files = figs::write_run_figures(run, format, dir);
  const auto figures = figs::figures_for(run);
  for (size_t i = 0; i < files.size(); ++i)
    list.push_back({{"name", figures[i]->name}, {"file", files[i].string()}, {"caption", figures[i]->caption}});
  return list;
}

}  // namespace

int cmd_figures(const FiguresFlags& f, std::ostream& out, std::ostream& err, const runner::SceneOps& ops) {
  if (f.run.empty() == (f.study == 0))
    throw UsageError("give either RUN (a run folder, run.h5 or run id) or --study ID");
  figs::Format format;
  try {
    format = figs::parse_format(f.format);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--format: ") + e.what());
  }
  json list = json::array();
  if (f.study == 0) {
    fs::path h5 = f.run, dir = f.out;
    if (!fs::exists(h5)) {
      const auto id = parse_integer(f.run, 1, INT64_MAX);
      if (!id) throw UsageError("RUN: '" + f.run + "' is neither a file, a folder nor a run id (an integer >= 1)");
      runner::Store store(runner::resolve_data_dir(f.data), ops.results);
      const auto info = store.reports().run_info(*id);
      if (!info) throw UsageError("RUN: no run with id " + f.run + " in " + store.files().root().string());
      if (!(*info)["h5_path"].is_string() || !fs::exists((*info)["h5_path"].get<std::string>()))
        throw std::runtime_error("run " + f.run + " has no run.h5 (state: " + (*info)["state"].get<std::string>() +
                                 ")");
      h5 = (*info)["h5_path"].get<std::string>();
      if (dir.empty()) dir = "figures-run-" + f.run;
    }
    if (dir.empty()) dir = (fs::is_directory(h5) ? h5 : h5.parent_path()) / "figures";
    std::optional<figs::RunData> run;
    try {
      run = figs::read_run(h5);
    } catch (const figs::RunFileError& e) {
      throw UsageError(std::string("RUN: ") + e.what());  // the file given is the input
    }
    list = write_run(*run, format, dir);
  } else {
    runner::Store store(runner::resolve_data_dir(f.data), ops.results);
    const auto status = store.catalog().status(f.study);
    if (!status) throw UsageError("--study: no study with id " + std::to_string(f.study));
    const fs::path dir = f.out.empty() ? fs::path("figures-study-" + std::to_string(f.study)) : fs::path(f.out);
    const runner::Table table{f.study, (*status)["name"].get<std::string>(), store.reports().table_rows(f.study)};
    figs::DifFigureOptions o;
    o.rate_method = f.rate;
    o.paper = f.paper == "on"    ? figs::PaperOverlay::on
              : f.paper == "off" ? figs::PaperOverlay::off
                                 : figs::PaperOverlay::automatic;
    o.literature = f.literature;
    o.fcm_MPa = f.fcm_MPa;
    const fs::path file = dir / ("dif_rate" + std::to_string(f.rate) + "." + figs::format_name(format));
    const std::string bytes = figs::render_dif_figure(table, o, format);  // drawn before any file is made
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) throw std::runtime_error("cannot create " + dir.string() + ": " + ec.message());
    if (!figs::write_file_whole(file, bytes))
      throw std::runtime_error("cannot write " + file.string() +
                               (fs::is_directory(file, ec) ? " (a folder is in its place)" : ""));
    list.push_back({{"name", file.stem().string()},
                    {"file", file.string()},
                    {"caption", "DIF against strain rate (method " + std::to_string(f.rate) + ")"}});
    if (f.runs)
      for (const auto& r : table.rows) {
        if (r.state != "done") continue;
        const auto info = store.reports().run_info(r.run_id);
        if (!info || !(*info)["h5_path"].is_string()) continue;
        try {
          for (auto& e : write_run(figs::read_run((*info)["h5_path"].get<std::string>()), format,
                                   dir / ("run-" + std::to_string(r.run_id))))
            list.push_back(e);
        } catch (const std::exception& e) {
          err << "shpb figures: run " << r.run_id << ": " << e.what() << " (skipped)\n";
        }
      }
  }
  out << json{{"figures", list}}.dump(2) << "\n";
  return 0;
}

}  // namespace shpb::api
