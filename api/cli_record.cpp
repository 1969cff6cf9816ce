// `shpb record import RECORD --describe DESCR.json --out DIR` and `shpb record analyse DIR`
// (docs/lab-records.md). A bad record or description is an input error (exit 2) whose reason names
// the file, the line and the column, or the description's key.
#include "api/cli_record.hpp"

#include <filesystem>
#include <iostream>

#include <nlohmann/json.hpp>

#include "solver/records/lab_record.hpp"
#include "solver/records/record_analysis.hpp"

namespace shpb::api {

namespace {

using nlohmann::json;
namespace rec = shpb::solver::records;

struct ImportFlags {
  std::string record, describe, out;
  bool dispersion = false;
  double resolution_scale = 0.0;  // 0: the description's (else 1)
};
struct AnalyseFlags {
  std::string dir;
  std::string definitions;  // "": the record's (chosen at import), else model | isrm
  std::string stress, strain_rate, loading_rate;
  double rise_from = 0.0, rise_to = 0.0;  // 0: the record's
};

void declare_import(CLI::App& app, ImportFlags& f) {
  app.add_option("RECORD", f.record, "the gauge record: header lines, a time column, gauge channels")->required();
  app.add_option("--describe", f.describe, "its description (JSON): columns, units and gain, bars, gauges, specimen")
      ->required()
      ->type_name("DESCR.json");
  app.add_option("--out", f.out, "folder for incident_wave.csv, measured_waves.csv, record.json, scene.json")
      ->required()
      ->type_name("DIR");
  app.add_flag(
      "--dispersion-correction", f.dispersion,
      "shift the waves to the faces with the Pochhammer-Chree phase velocity (also /analysis/dispersion_correction)");
  add_number(
      app, "--resolution-scale", f.resolution_scale, NumberKind::positive,
      "the written scene.json's /specimen/resolution_scale (also /specimen/resolution_scale; default 1, or the least "
      "that keeps the run within its particle limit)");
  app.footer(
      "Takes each channel's baseline offset and noise from the quiet pre-trigger, finds the incident pulse's\n"
      "toe, front (back-extrapolated rise) and end (its own fall), averages gauge pairs, separates incident\n"
      "and reflected waves (time window, or the two-gauge method with two incident stations) and writes the\n"
      "incident pulse as a wave CSV plus the three waves at the faces. Prints record.json (times and margins\n"
      "under \"detection\").");
}

int cmd_import(const ImportFlags& f, std::ostream& out, std::ostream& err) {
  try {
    rec::RecordDescription d = rec::load_description(f.describe);
    if (f.dispersion) d.dispersion_correction = true;
    if (f.resolution_scale > 0) {
      if (f.resolution_scale > 100)
        throw rec::RecordError("--resolution-scale: " + std::to_string(f.resolution_scale) +
                               ": expected > 0 and <= 100");
      d.specimen.resolution_scale = f.resolution_scale;
      d.specimen.resolution_scale_given = true;
    }
    const rec::RecordTable table = rec::read_record_file(f.record, d);
    const rec::ImportedRecord r = rec::import_record(table, d);
    const json summary = rec::write_import(r, d, f.out, std::filesystem::path(f.record).filename().string());
    out << summary.dump(2) << "\n";
    for (const std::string& w : r.warnings) err << "shpb record import: warning: " << w << "\n";
    if (!d.bars.poisson_given)
      err << "shpb record import: note: the bars' Poisson's ratio is the default 0.3 (no /bars/poisson; it sets the "
             "dispersion correction)\n";
    return 0;
  } catch (const std::invalid_argument& e) {  // RecordError, InputFileError: the input's fault
    err << "shpb record import: " << e.what() << "\n";
    return 2;
  } catch (const std::filesystem::filesystem_error& e) {  // --out names a file, or a folder it may not write
    err << "shpb record import: --out '" << rec::escaped_prefix(f.out) << "': " << e.code().message() << "\n";
    return 2;
  }
}

void declare_analyse(CLI::App& app, AnalyseFlags& f) {
  app.add_option("DIR", f.dir, "a folder written by shpb record import (or its record.json)")->required();
  app.add_option(
         "--definitions", f.definitions,
         "model (the project's analysis) or isrm (Zhou et al. 2012); default: the record's (/analysis/definitions)")
      ->check(one_of({"model", "isrm"}));
  app.add_option("--stress", f.stress, "back (1-wave, F_b), front (2-wave, F_a) or mean (3-wave)")
      ->check(one_of({"back", "front", "mean"}));
  app.add_option("--strain-rate", f.strain_rate, "reflected (1-wave, 2 c eps_R / L_s) or three_wave (compression)")
      ->check(one_of({"reflected", "three_wave"}));
  app.add_option("--loading-rate", f.loading_rate, "rise (strength / rise time) or linear_fit (30-70 % slope)")
      ->check(one_of({"rise", "linear_fit"}));
  add_number(app, "--rate-rise-from", f.rise_from, NumberKind::positive,
             "the rise strain rate from this fraction of the peak stress (default the record's, 0.5)");
  add_number(app, "--rate-rise-to", f.rise_to, NumberKind::positive,
             "... to this fraction of it (1: the peak; default the record's, 1)");
  app.footer(
      "Runs the project's SHPB analysis on the measured waves of the loading pulse: strength, the three\n"
      "strain rates, the rise strain rate (mean over a stated part of the rise), loading rate, equilibrium\n"
      "(and strain at failure in compression), each definition named in the output.");
}

int cmd_analyse(const AnalyseFlags& f, std::ostream& out, std::ostream& err) {
  try {
    std::filesystem::path file(f.dir);
    if (std::filesystem::is_directory(file)) file /= "record.json";
    const rec::StoredRecord r = rec::load_stored_record(file);
    const rec::AnalysisOptions o =
        analysis_choices(r.options, f.definitions, f.stress, f.strain_rate, f.loading_rate, f.rise_from, f.rise_to);
    json j = rec::analyse_waves(r.faces, r.bars, r.specimen, o).fields;
    j["definitions_set"] = o.definitions;
    j["record"] = r.summary.value("record", "");
    out << j.dump(2) << "\n";
    return 0;
  } catch (const std::invalid_argument& e) {
    err << "shpb record analyse: " << e.what() << "\n";
    return 2;
  }
}

}  // namespace

rec::AnalysisOptions analysis_choices(const rec::AnalysisOptions& imported, const std::string& definitions,
                                      const std::string& stress, const std::string& strain_rate,
                                      const std::string& loading_rate, double rise_from, double rise_to) {
  rec::AnalysisOptions o = imported;
  if (!definitions.empty()) {
    o = definitions == "isrm" ? rec::isrm_options() : rec::AnalysisOptions{};
    o.window_end_s = imported.window_end_s;
    o.rise_from = imported.rise_from;
    o.rise_to = imported.rise_to;
  }
  if (rise_from > 0) o.rise_from = rise_from;
  if (rise_to > 0) o.rise_to = rise_to;
  if (!stress.empty()) o.stress = stress;
  if (!strain_rate.empty()) o.strain_rate = strain_rate;
  if (!loading_rate.empty()) o.loading_rate = loading_rate;
  return o;
}

void add_record_commands(CLI::App& root, std::ostream& out, std::ostream& err, Chosen& chosen) {
  CLI::App* group = add_group(root, "record", "lab records: import a gauge record, analyse its waves");
  add_command(
      *group, "import", "a lab gauge record -> the incident pulse (wave CSV) and the waves at the faces",
      declare_import, [&out, &err](const ImportFlags& f) { return cmd_import(f, out, err); }, chosen);
  add_command(
      *group, "analyse", "the SHPB analysis of an imported record's waves, lab definitions as options", declare_analyse,
      [&out, &err](const AnalyseFlags& f) { return cmd_analyse(f, out, err); }, chosen);
}

}  // namespace shpb::api
