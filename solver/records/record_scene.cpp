// Scenes driven by a record and their comparison with it (record_scene.hpp).
#include "solver/records/record_scene.hpp"

#include <cmath>
#include <sstream>

#include "solver/records/lab_record.hpp"
#include "solver/records/record_analysis.hpp"
#include "solver/scenes/kind_names.hpp"
#include "solver/io/result_keys.hpp"
#include "solver/io/run_layout.hpp"

namespace shpb::solver::records {

namespace {

std::string num(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

std::filesystem::path resolved(const std::string& file, const std::string& base_dir) {
  std::filesystem::path p(file);
  if (p.is_relative() && !base_dir.empty()) p = std::filesystem::path(base_dir) / p;
  return p;
}

Signal dataset_signal(const RunRecord& rec, const std::string& group, const std::string& name, double offset) {
  const Dataset *time = nullptr, *values = nullptr;
  for (const Dataset& d : rec.datasets) {
    if (d.path == group + "/time") time = &d;
    if (d.path == group + "/" + name) values = &d;
  }
  if (!time || !values || time->values.size() < 2)
    throw std::runtime_error("record comparison: the run has no " + group + "/" + name);
  const auto& t = time->values;
  return Signal{t.front() - offset, (t.back() - t.front()) / double(t.size() - 1), values->values};
}

double field(const RunRecord& rec, const std::string& name) {
  for (const ResultField& f : rec.fields)
    if (f.name == name && std::holds_alternative<double>(f.value)) return std::get<double>(f.value);
  throw std::runtime_error("record comparison: the run has no field " + name);
}

}  // namespace

std::optional<Wave> load_record_wave(const std::string& file, const std::string& base_dir,
                                     std::vector<InputError>& errors, std::string& resolved_path,
                                     std::string& content) {
  try {
    resolved_path = resolved(file, base_dir).string();
    const StoredRecord r = load_stored_record(resolved_path);
    content = r.content_hash;
    return load_wave_csv(r.incident_wave_file.string());
  } catch (const std::exception& e) {
    errors.push_back({"/wave/record", e.what()});
    return std::nullopt;
  }
}

std::string record_file(const Scene& s) {
  const std::string& w = s.shpb.wave_name;
  return w.rfind(kRecordWavePrefix, 0) == 0 ? w.substr(std::string(kRecordWavePrefix).size()) : std::string();
}

void check_scene_against_record(const Scene& s, std::vector<InputError>& errors) {
  const std::string file = record_file(s);
  if (file.empty()) return;
  StoredRecord r;
  try {
    r = load_stored_record(file);
  } catch (const std::exception& e) {
    return;  // load_record_wave has named it
  }
  const SplitBarsDef& b = s.shpb.bars;
  const auto same = [](double x, double y) { return std::abs(x - y) <= 1e-6 * std::max(std::abs(x), std::abs(y)); };
  const auto check = [&](const char* path, double scene_value, double record_value, double unit, const char* u) {
    if (!same(scene_value, record_value))
      errors.push_back({path, num(scene_value / unit) + " " + u + " differs from the record's " +
                                  num(record_value / unit) + " " + u + " (" + file +
                                  "): a record-driven scene uses the record's bars and specimen"});
  };
  check("/bars/modulus_GPa", b.incident.modulus_Pa, r.bars.modulus_Pa, 1e9, "GPa");
  check("/bars/density_kg_m3", b.incident.density_kg_m3, r.bars.density_kg_m3, 1.0, "kg/m^3");
  check("/bars/diameter_mm", b.incident.diameter_m, r.bars.diameter_m, 1e-3, "mm");
  check("/bars/incident_gauge_mm", b.incident_gauge_m, r.incident_gauge_m, 1e-3, "mm");
  check("/bars/transmission_gauge_mm", b.transmission_gauge_m, r.transmission_gauge_m, 1e-3, "mm");
  check("/specimen/diameter_mm", s.specimen.diameter, r.specimen.diameter_m, 1e-3, "mm");
  check("/specimen/thickness_mm", s.specimen.thickness, r.specimen.length_m, 1e-3, "mm");
  const bool compression = std::string(s.kind->name) == kind_names::kShpbCompression;
  if (compression != (r.specimen.type == "compression"))
    errors.push_back({"/type", std::string(s.kind->name) + " does not match the record's " + r.specimen.type +
                                   " test (" + file + ")"});
}

nlohmann::json record_comparison(const RunRecord& rec, const std::filesystem::path& out_dir) {
  const std::string file = record_file(rec.scene);
  if (file.empty()) return nullptr;
  const SplitBarsDef& b = rec.scene.shpb.bars;
  // The run's clock from the pulse's t = 0 at face a: the front reaches face a at L / c.
  const double arrival = b.incident.length_m / std::sqrt(b.incident.modulus_Pa / b.incident.density_kg_m3);
  SimulatedWaves sim;
  sim.incident = dataset_signal(rec, run_layout::kWavesIncident, run_layout::kStrain, arrival);
  sim.run_clock_offset_s = arrival;
  sim.reflected = dataset_signal(rec, run_layout::kWavesReflected, run_layout::kStrain, arrival);
  sim.transmitted = dataset_signal(rec, run_layout::kWavesTransmitted, run_layout::kStrain, arrival);
  sim.stress = dataset_signal(rec, run_layout::kSpecimen, run_layout::kStress, arrival);
  sim.strength_Pa = field(rec, result_keys::kDynamicStrength) * 1e6;
  for (int k = 0; k < 3; ++k) sim.strain_rate[k] = field(rec, "strain_rate_" + std::to_string(k + 1) + "_per_s");
  sim.peak_time_s = field(rec, "peak_time_us") * 1e-6 - arrival;
  sim.particle_window_end_s = field(rec, "particle_window_us") * 1e-6 - b.wake_lead_s;
  if (!out_dir.empty()) std::filesystem::create_directories(out_dir);
  return compare_with_record(sim, file, out_dir.empty() ? std::filesystem::path() : out_dir / "record_comparison.svg");
}

}  // namespace shpb::solver::records
