// lab_record.hpp: a measured SHPB record in, the waves the model and its analysis use out.
//
// Owns: the record description (columns, units and gain, bars, gauge stations, specimen; JSON), the
// reader of the text record (header lines, a time column and gauge channels separated by ',', ';' or
// tabs, decimal point or decimal comma; through the bounded reader), volts -> strain, the incident
// pulse's toe, front and end (shaped pulses: see ImportedRecord), the baseline offset and noise of
// each channel from the quiet pre-trigger, the checks of the setup (stations, separations, bar
// strains, polarity), the pair average of a station's gauges, the separation of incident and reflected
// waves (time window, or the two-gauge method where the incident bar has two stations), the shift to
// the faces (optionally dispersion-corrected) and the files `shpb record import` writes.
//
// Errors: every problem is a RecordError whose text names the file, the line and the column (or the
// description's JSON pointer); a field is quoted as a short escaped prefix, never more of the file.
// Bounds: a record is at most kMaxRecordBytes and kMaxRecordRows rows of at most kMaxColumns columns.
//
// Units: SI inside (s, m, Pa); the description and the files carry their units in their key names.
// Signs: strains tension > 0 (a compressive incident wave is negative), as in analysis.hpp.
#pragma once

#include <cstddef>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "solver/scenes/analysis.hpp"

namespace shpb::solver::records {

class RecordError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

namespace detail {
// A number as record messages print it (6 significant digits), and the throw of every record error.
inline std::string num(double v) {
  std::ostringstream o;
  o << std::setprecision(6) << v;
  return o.str();
}
[[noreturn]] inline void fail(const std::string& what) { throw RecordError(what); }
}  // namespace detail

constexpr std::size_t kMaxRecordBytes = 256u << 20;  // 256 MiB
constexpr std::size_t kMaxRecordRows = 4'000'000;
constexpr std::size_t kMaxColumns = 64;
constexpr std::size_t kMaxLineBytes = 4096;
constexpr std::size_t kMaxDescriptionBytes = 1u << 20;  // 1 MiB

// One gauge station: its distance from the specimen face and its columns (one gauge, or a
// diametral pair whose mean cancels bending).
struct GaugeStation {
  double distance_m = 0.0;
  std::vector<std::string> columns;
  double strain_per_volt = 0.0;  // this station's gain (the description's, or its own "gain")
};

struct BarsSpec {
  double modulus_Pa = 0, density_kg_m3 = 0, diameter_m = 0, poisson = 0.3;
  bool poisson_given = false;  // false: the 0.3 default (stated in the import's output)
  double incident_length_m = 0, transmission_length_m = 0;
  double yield_Pa = 0;  // the bars' yield stress (0: not given)
  double wave_speed() const;
  double area() const;
};

struct SpecimenSpecRecord {
  std::string type = "compression";      // "compression" (shpb_compression) or "brazilian"
  double diameter_m = 0, length_m = 0;   // length: the cylinder's length or the disk's thickness
  double modulus_Pa = 0, poisson = 0.2;  // E_s and nu of the strain rates
  double density_kg_m3 = 0;              // written to scene.json when given (0: the scene's default)
  double resolution_scale = 1.0;         // written to scene.json (the scene's /specimen/resolution_scale)
  bool resolution_scale_given = false;   // false: 1, or the least that keeps the run within its particle limit
};

// The analysis definitions a record is analysed with (record_analysis.hpp names each in its output).
// `shpb record import` stores them in record.json from the description's /analysis block;
// `shpb record analyse` and a record-driven run's record_comparison use them.
struct AnalysisOptions {
  std::string definitions = "model";      // the set the others start from: model | isrm
  std::string stress = "back";            // back | front | mean
  std::string strain_rate = "reflected";  // reflected | three_wave
  std::string loading_rate = "";          // rise | linear_fit; "" = the kind's default
  double equilibrium_tolerance = 0.15;
  // The rise strain rate: the mean strain rate from rise_from x the peak stress (on the rise) to
  // rise_to x the peak (1: the peak itself).
  double rise_from = 0.5, rise_to = 1.0;
  // The analysis sees the waves up to this time only (face clock; the end of the loading pulse).
  double window_end_s = std::numeric_limits<double>::infinity();
};

struct RecordDescription {
  std::size_t header_lines = 0;
  char separator = 0;                // ',', ';', '\t'; 0 = detected from the first data line
  char decimal = '.';                // '.' or ','
  std::vector<std::string> columns;  // every column of the file, in order
  std::string time_column;
  double time_unit_s = 1.0;                          // "s", "ms" or "us"
  bool volts = true;                                 // channels in volts (else in strain)
  bool compression_positive = false;                 // the channels read compression as positive
  std::vector<GaugeStation> incident, transmission;  // stations, nearest the specimen first not required
  BarsSpec bars;
  SpecimenSpecRecord specimen;
  bool dispersion_correction = false;
  double front_fraction = 0.02;  // the pulse's end: where it falls below this fraction of its peak
  double max_bar_strain = 0.0;   // a stated limit of the bar strain (0: the yield's, else 1 %)
  AnalysisOptions analysis;      // the definitions record.json carries
};

constexpr double kDefaultMaxBarStrain = 0.01;  // without /bars/yield_MPa or /analysis/max_bar_strain

// Reads a description (JSON). Errors name the key by JSON pointer: "DESCR: /bars/modulus_GPa: ...".
RecordDescription parse_description(const nlohmann::json& j, const std::string& name);
RecordDescription load_description(const std::filesystem::path& file);

// The record's columns as numbers: time (s) and every other column by name.
struct RecordTable {
  std::vector<double> time_s;
  std::vector<std::string> names;
  std::vector<std::vector<double>> columns;  // names[k] -> columns[k]
  const std::vector<double>& column(const std::string& name) const;
};
RecordTable read_record_text(const std::string& text, const RecordDescription& d, const std::string& name);
RecordTable read_record_file(const std::filesystem::path& file, const RecordDescription& d);

// One channel after conversion.
struct ChannelInfo {
  std::string column, bar;
  double distance_m = 0, baseline = 0, baseline_strain = 0, noise_strain = 0;
};

// What the import found: the face waves, the pulse for the scenes, and the numbers that say how.
struct ImportedRecord {
  Signal incident_gauge;                 // the station nearest... the first incident station, pair mean, strain
  Signal transmission_gauge;             // the first transmission station, pair mean, strain
  Signal incident_part, reflected_part;  // at the first incident station
  FaceStrains faces;                     // shifted to the faces (time: record time)
  // Times at the first incident station (record time). The toe starts where the pulse leaves the
  // pre-trigger's noise; the front is the back-extrapolation of the main rise (40-80 % of the peak)
  // to zero, so a shaped pulse's slow toe does not move it; the end is where the pulse itself falls
  // below front_fraction of its peak.
  double toe_start_s = 0;
  double front_s = 0;
  double end_s = 0;
  double reflected_arrival_s = 0;  // toe start + 2 L_g / c: the reflected wave's toe at the gauge
  double pulse_start_s = 0;        // record time of the pulse file's t = 0 at that station
  double pulse_duration_s = 0;     // toe start to the end of the incident pulse
  double baseline_end_s = 0;       // the baseline and noise come from the samples before this
  double noise_microstrain = 0;    // the incident station's noise (pair mean) over the pre-trigger
  // The transmission station: the transmitted pulse's toe, its end (NaN: it had not ended when the
  // free end's reflection returned) and that return.
  double transmitted_start_s = 0, transmitted_end_s = 0, transmitted_reflection_s = 0;
  double peak_bar_strain = 0;           // the largest |strain| of the stations (after the baselines)
  double scene_resolution_scale = 1.0;  // scene.json's (SpecimenSpecRecord::resolution_scale)
  double scene_particles = 0;           // the particles a run of scene.json needs (scene.hpp estimate)
  double split_s = 0;                   // time-window split (NaN with the two-gauge separation)
  std::string separation;               // "time_window" or "two_gauge"
  Signal pulse_stress;                  // the incident pulse, Pa compression > 0, t0 = 0
  std::vector<ChannelInfo> channels;
  std::vector<std::string> warnings;
};

ImportedRecord import_record(const RecordTable& table, const RecordDescription& d);

// Writes DIR/incident_wave.csv (time_us,stress_MPa: a `wave.shape = csv` file), DIR/measured_waves.csv
// (the three waves at the faces, time from the pulse's t = 0 at face a), DIR/record.json (the
// summary `"wave": {"record": ...}` and `shpb record analyse` read) and DIR/scene.json (a scene of
// the record's bars, specimen and pulse). `record_name` is the record's file name (no folder).
nlohmann::json write_import(const ImportedRecord& r, const RecordDescription& d, const std::filesystem::path& dir,
                            const std::string& record_name);

// A written import read back: the face waves on one grid (time from the pulse's t = 0 at face a).
struct StoredRecord {
  nlohmann::json summary;  // record.json
  FaceStrains faces;
  BarsSpec bars;
  double incident_gauge_m = 0, transmission_gauge_m = 0;
  SpecimenSpecRecord specimen;
  double pulse_duration_s = 0, lead_s = 0;
  AnalysisOptions options;  // the definitions chosen at import (window_end_s: the loading window's end)
  std::filesystem::path incident_wave_file;
  // FNV-1a over the bytes of record.json, the incident pulse and the measured waves: a run driven by
  // the record is identified by what it reads, not by where it lies.
  std::string content_hash;
};
StoredRecord load_stored_record(const std::filesystem::path& record_json);

// Short printable form of a field for error messages: at most 24 characters, others as \xNN.
std::string escaped_prefix(const std::string& s);

}  // namespace shpb::solver::records
