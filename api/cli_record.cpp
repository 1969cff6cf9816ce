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
};
struct AnalyseFlags {
  std::string dir;
  std::string definitions = "model";
  std::string stress, strain_rate, loading_rate;
};

void declare_import(CLI::App& app, ImportFlags& f) {
  app.add_option("RECORD", f.record, "the gauge record: header lines, a time column, gauge channels")->required();
  app.add_option("--describe", f.describe, "its description (JSON): columns, units and gain, bars, gauges, specimen")
      ->required()
      ->type_name("DESCR.json");
  app.add_option("--out", f.out, "folder for incident_wave.csv, measured_waves.csv, record.json, scene.json")
      ->required()
      ->type_name("DIR");
  app.add_flag("--dispersion-correction", f.dispersion,
               "shift the waves to the faces with the Pochhammer-Chree phase velocity (also /analysis/dispersion_correction)");
  app.footer("Removes each channel's baseline offset, finds the incident front, averages gauge pairs, separates\n"
             "incident and reflected waves (time window, or the two-gauge method with two incident stations) and\n"
             "writes the incident pulse as a wave CSV plus the three waves at the faces. Prints record.json.");
}

int cmd_import(const ImportFlags& f, std::ostream& out, std::ostream& err) {
  try {
    rec::RecordDescription d = rec::load_description(f.describe);
    if (f.dispersion) d.dispersion_correction = true;
    const rec::RecordTable table = rec::read_record_file(f.record, d);
    const rec::ImportedRecord r = rec::import_record(table, d);
    const json summary = rec::write_import(r, d, f.out, std::filesystem::path(f.record).filename().string());
    out << summary.dump(2) << "\n";
    for (const std::string& w : r.warnings) err << "shpb record import: warning: " << w << "\n";
    return 0;
  } catch (const rec::RecordError& e) {
    err << "shpb record import: " << e.what() << "\n";
    return 2;
  }
}

void declare_analyse(CLI::App& app, AnalyseFlags& f) {
  app.add_option("DIR", f.dir, "a folder written by shpb record import (or its record.json)")->required();
  app.add_option("--definitions", f.definitions, "model (the project's analysis) or isrm (Zhou et al. 2012)")
      ->check(one_of({"model", "isrm"}))
      ->default_str("model");
  app.add_option("--stress", f.stress, "back (1-wave, F_b), front (2-wave, F_a) or mean (3-wave)")
      ->check(one_of({"back", "front", "mean"}));
  app.add_option("--strain-rate", f.strain_rate, "reflected (1-wave, 2 c eps_R / L_s) or three_wave (compression)")
      ->check(one_of({"reflected", "three_wave"}));
  app.add_option("--loading-rate", f.loading_rate, "rise (strength / rise time) or linear_fit (30-70 % slope)")
      ->check(one_of({"rise", "linear_fit"}));
  app.footer("Runs the project's SHPB analysis on the measured waves: strength, the three strain rates, loading\n"
             "rate, equilibrium (and strain at failure in compression), each definition named in the output.");
}

int cmd_analyse(const AnalyseFlags& f, std::ostream& out, std::ostream& err) {
  try {
    std::filesystem::path file(f.dir);
    if (std::filesystem::is_directory(file)) file /= "record.json";
    const rec::StoredRecord r = rec::load_stored_record(file);
    rec::AnalysisOptions o = f.definitions == "isrm" ? rec::isrm_options() : rec::AnalysisOptions{};
    if (!f.stress.empty()) o.stress = f.stress;
    if (!f.strain_rate.empty()) o.strain_rate = f.strain_rate;
    if (!f.loading_rate.empty()) o.loading_rate = f.loading_rate;
    json j = rec::analyse_waves(r.faces, r.bars, r.specimen, o).fields;
    j["definitions_set"] = f.definitions;
    j["record"] = r.summary.value("record", "");
    out << j.dump(2) << "\n";
    return 0;
  } catch (const std::invalid_argument& e) {
    err << "shpb record analyse: " << e.what() << "\n";
    return 2;
  }
}

}  // namespace

void add_record_commands(CLI::App& root, std::ostream& out, std::ostream& err, Chosen& chosen) {
  CLI::App* group = add_group(root, "record", "lab records: import a gauge record, analyse its waves");
  add_command(*group, "import", "a lab gauge record -> the incident pulse (wave CSV) and the waves at the faces",
              declare_import, [&out, &err](const ImportFlags& f) { return cmd_import(f, out, err); }, chosen);
  add_command(*group, "analyse", "the SHPB analysis of an imported record's waves, lab definitions as options",
              declare_analyse, [&out, &err](const AnalyseFlags& f) { return cmd_analyse(f, out, err); }, chosen);
}

}  // namespace shpb::api
