// Converting, separating and writing a measured SHPB record (lab_record.hpp); the description and
// the text reader are in record_reader.cpp.
#include "solver/records/lab_record.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>

#include "solver/fnv1a.hpp"
#include "solver/input_file.hpp"
#include "solver/records/dispersion.hpp"
#include "solver/records/two_gauge.hpp"
#include "solver/scenes/kind_names.hpp"

namespace shpb::solver::records {

using nlohmann::json;

namespace {

using detail::fail;
using detail::num;

bool blank(const std::string& s) { return s.find_first_not_of(" \r\t") == std::string::npos; }

}  // namespace

namespace {

double mean_of(const std::vector<double>& v, std::size_t a, std::size_t b) {
  double s = 0.0;
  for (std::size_t i = a; i < b; ++i) s += v[i];
  return s / static_cast<double>(b - a);
}

double median_of(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// A station's channels in strain (tension > 0), each without its baseline over samples [0, nb).
struct StationSignal {
  std::vector<double> strain;
  std::vector<ChannelInfo> info;
};

StationSignal station_strain(const RecordTable& t, const GaugeStation& g, bool compression_positive,
                             std::size_t nb, const std::string& bar) {
  StationSignal out;
  out.strain.assign(t.time_s.size(), 0.0);
  const double sign = compression_positive ? -1.0 : 1.0;
  for (const std::string& name : g.columns) {
    const std::vector<double>& raw = t.column(name);
    ChannelInfo info;
    info.column = name;
    info.bar = bar;
    info.distance_m = g.distance_m;
    info.baseline = mean_of(raw, 0, nb);
    info.baseline_strain = sign * g.strain_per_volt * info.baseline;
    double ss = 0.0;
    for (std::size_t i = 0; i < raw.size(); ++i) {
      const double e = sign * g.strain_per_volt * (raw[i] - info.baseline);
      out.strain[i] += e / static_cast<double>(g.columns.size());
      if (i < nb) ss += e * e;
    }
    info.noise_strain = std::sqrt(ss / static_cast<double>(nb));
    out.info.push_back(info);
  }
  return out;
}

}  // namespace

ImportedRecord import_record(const RecordTable& t, const RecordDescription& d) {
  ImportedRecord r;
  const std::size_t n = t.time_s.size();
  const double dt = (t.time_s.back() - t.time_s.front()) / static_cast<double>(n - 1);
  const double t0 = t.time_s.front();
  const double c = d.bars.wave_speed();
  const GaugeStation& gi = d.incident.front();
  const GaugeStation& gt = d.transmission.front();
  const double travel = 2.0 * gi.distance_m / c;  // incident front -> reflected front at the gauge

  // Rough baseline (median of the first 5 %) to find the front; the baseline proper is then the mean
  // of everything before the front, so a pre-trigger of any length serves.
  const std::size_t n5 = std::max<std::size_t>(20, n / 20);
  StationSignal rough = station_strain(t, gi, d.compression_positive, n5, "incident");
  const double b0 = median_of(std::vector<double>(rough.strain.begin(), rough.strain.begin() + static_cast<long>(n5)));
  double big = 0.0;
  for (double& v : rough.strain) big = std::max(big, std::abs(v - b0));
  if (!(big > 0.0)) fail("record: the incident channel is flat: no pulse");
  std::size_t i20 = 0;
  while (i20 < n && std::abs(rough.strain[i20] - b0) < 0.2 * big) ++i20;
  // Walk back to the start of the rise: the first sample of the excursion above 5 % of it.
  std::size_t onset = i20;
  while (onset > 0 && std::abs(rough.strain[onset - 1] - b0) > 0.05 * big) --onset;
  const auto guard = static_cast<std::size_t>(std::ceil(5e-6 / dt));
  const std::size_t nb = onset > guard ? onset - guard : 0;
  if (nb < 20)
    fail("record: " + std::to_string(nb) + " samples before the incident front at " + num(t.time_s[onset] * 1e6) +
         " us: expected at least 20 to measure the baseline offsets (record a longer pre-trigger)");

  StationSignal inc = station_strain(t, gi, d.compression_positive, nb, "incident");
  StationSignal tr = station_strain(t, gt, d.compression_positive, nb, "transmission");
  for (auto* s : {&inc, &tr}) r.channels.insert(r.channels.end(), s->info.begin(), s->info.end());
  r.incident_gauge = Signal{t0, dt, inc.strain};
  r.transmission_gauge = Signal{t0, dt, tr.strain};

  // Incident peak within the time the incident wave has the gauge to itself.
  const auto window = static_cast<std::size_t>(travel / dt);
  const std::size_t last = std::min(n - 1, onset + window);
  std::size_t ip = onset;
  for (std::size_t i = onset; i <= last; ++i)
    if (std::abs(inc.strain[i]) > std::abs(inc.strain[ip])) ip = i;
  const double peak = inc.strain[ip];
  if (peak > 0.0)
    fail("record: the incident pulse is tensile (peak " + num(peak * 1e6) + " microstrain at " + num(t.time_s[ip] * 1e6) +
         " us): bar strains are tension > 0 here; for channels that read compression as positive set "
         "/channels/compression_positive true");
  double noise = 0.0;
  for (const auto& ch : inc.info) noise = std::max(noise, ch.noise_strain);
  const double level = std::max(d.front_fraction * std::abs(peak), 5.0 * noise / std::sqrt(double(gi.columns.size())));
  // Front: the last upward crossing of `level` (in |eps|) before the peak, interpolated.
  std::size_t k = ip;
  while (k > 0 && std::abs(inc.strain[k - 1]) > level) --k;
  const double a0 = std::abs(inc.strain[k > 0 ? k - 1 : 0]), a1 = std::abs(inc.strain[k]);
  r.front_s = t.time_s[k > 0 ? k - 1 : 0] + (a1 > a0 && k > 0 ? (level - a0) / (a1 - a0) * dt : 0.0);

  // End of the incident pulse: the last sample above `level` before the reflected front returns.
  const double reflected_arrival = r.front_s + travel;
  const auto ia = static_cast<std::size_t>(std::min<double>(double(n - 1), std::floor((reflected_arrival - t0) / dt) - 1));
  std::size_t end = ip;
  for (std::size_t i = ip; i <= ia && i < n; ++i)
    if (std::abs(inc.strain[i]) > level) end = i;
  const double end_s = t.time_s[end];
  const bool overlaps = end_s > reflected_arrival - 3e-6;
  // The transmitted pulse tells how long the incident one lasts when the reflected hides its end.
  double tr_peak = 0.0;
  for (double v : tr.strain) tr_peak = std::max(tr_peak, std::abs(v));
  std::size_t tr_first = n, tr_last = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (std::abs(tr.strain[i]) > std::max(d.front_fraction * tr_peak, 5.0 * noise)) {
      tr_first = std::min(tr_first, i);
      tr_last = i;
    }
  const double tr_duration = tr_first < tr_last ? double(tr_last - tr_first) * dt : 0.0;

  const double lead = std::min(10e-6, r.front_s - t0 - 20 * dt);
  const double wi = gi.distance_m / c;
  if (!overlaps) {
    r.separation = "time_window";
    r.pulse_duration_s = end_s - r.front_s;
    r.split_s = r.front_s + wi + 0.5 * r.pulse_duration_s;
    const IncidentGaugeParts parts = split_incident_gauge(r.incident_gauge, r.split_s);
    r.incident_part = parts.incident;
    r.reflected_part = parts.reflected;
  } else if (d.incident.size() >= 2) {
    // Two stations on the incident bar: separate the up- and down-going waves (two_gauge.hpp).
    const GaugeStation& g2 = d.incident[1];
    StationSignal second = station_strain(t, g2, d.compression_positive, nb, "incident");
    r.channels.insert(r.channels.end(), second.info.begin(), second.info.end());
    const Signal s2{t0, dt, second.strain};
    const TwoGaugeWaves w = separate_two_gauges(r.incident_gauge, s2, gi.distance_m, g2.distance_m, c);
    r.incident_part = w.toward_specimen;
    r.reflected_part = w.away_from_specimen;
    r.separation = "two_gauge";
    r.split_s = std::numeric_limits<double>::quiet_NaN();
    // The pulse's end on the separated incident wave.
    std::size_t e2 = ip;
    for (std::size_t i = ip; i < n; ++i)
      if (std::abs(r.incident_part.values[i]) > level) e2 = i;
    r.pulse_duration_s = t.time_s[e2] - r.front_s;
  } else {
    const double need = c * std::max(tr_duration, end_s - r.front_s) / 2.0;
    fail("record: the incident pulse at the gauge " + num(gi.distance_m * 1e3) + " mm from the specimen lasts longer than " +
         num(travel * 1e6) + " us (2 L_g / c): the reflected wave returns before it has passed and overlaps it" +
         (tr_duration > 0 ? " (the transmitted pulse lasts " + num(tr_duration * 1e6) + " us)" : std::string()) +
         ". A gauge at least " + num(need * 1e3) + " mm from the specimen would separate them, or give a second "
         "incident-bar station (/gauges/incident/1) for the two-gauge separation");
  }
  r.pulse_start_s = r.front_s - lead;

  // End reflections: the incident bar's loaded end returns the reflected wave to the gauge 2 (L - L_g) / c
  // after it passed; the transmission bar's free end the transmitted wave 2 (L_t - L_tg) / c after.
  const double back_i = 2.0 * (d.bars.incident_length_m - gi.distance_m) / c;
  const double back_t = 2.0 * (d.bars.transmission_length_m - gt.distance_m) / c;
  if (back_i < r.pulse_duration_s)
    r.warnings.push_back("the reflection from the incident bar's far end reaches the incident gauge " + num(back_i * 1e6) +
                         " us after the reflected front, inside the " + num(r.pulse_duration_s * 1e6) + " us pulse");
  if (back_t < r.pulse_duration_s)
    r.warnings.push_back("the reflection from the transmission bar's free end reaches the transmission gauge " +
                         num(back_t * 1e6) + " us after the transmitted front, inside the " +
                         num(r.pulse_duration_s * 1e6) + " us pulse");
  if (d.specimen.diameter_m > d.bars.diameter_m * (1 + 1e-9) && d.specimen.type == "compression")
    r.warnings.push_back("the specimen (" + num(d.specimen.diameter_m * 1e3) + " mm) is wider than the bars (" +
                         num(d.bars.diameter_m * 1e3) + " mm)");

  const GaugeLayout layout{gi.distance_m, gt.distance_m, c, c};
  if (d.dispersion_correction) {
    const DispersionModel model{c, d.bars.poisson, 0.5 * d.bars.diameter_m};
    r.faces = FaceStrains{propagate_dispersive(r.incident_part, +gi.distance_m, model),
                          propagate_dispersive(r.reflected_part, -gi.distance_m, model),
                          propagate_dispersive(r.transmission_gauge, -gt.distance_m, model)};
  } else {
    r.faces = shift_to_faces(r.incident_part, r.reflected_part, r.transmission_gauge, layout);
  }

  // The pulse for the scenes: the incident part from `lead` before the front to `lead` after its end
  // (or to the reflected front), compression > 0.
  const double stop = std::min(r.front_s + r.pulse_duration_s + lead, r.front_s + std::max(travel, r.pulse_duration_s) - dt);
  const auto count = static_cast<std::size_t>(std::floor((stop - r.pulse_start_s) / dt)) + 1;
  r.pulse_stress = Signal{0.0, dt, std::vector<double>(count)};
  // With the dispersion correction the pulse is the corrected incident wave at face a carried back to
  // the gauge at c0: the model's bars are 1D (non-dispersive), so its face then sees what the real
  // face saw. Without it, the gauge's own samples.
  for (std::size_t i = 0; i < count; ++i) {
    const double at = r.pulse_start_s + double(i) * dt;
    const double eps = d.dispersion_correction ? value_at(r.faces.incident, at + wi) : value_at(r.incident_part, at);
    r.pulse_stress.values[i] = -d.bars.modulus_Pa * eps;
  }
  return r;
}

nlohmann::json write_import(const ImportedRecord& r, const RecordDescription& d, const std::filesystem::path& dir,
                            const std::string& record_name) {
  std::filesystem::create_directories(dir);
  const double c = d.bars.wave_speed();
  const double wi = d.incident.front().distance_m / c;
  {
    std::ofstream out(dir / "incident_wave.csv");
    out << "time_us,stress_MPa\n" << std::setprecision(10);
    for (std::size_t i = 0; i < r.pulse_stress.size(); ++i)
      out << r.pulse_stress.time(i) * 1e6 << "," << r.pulse_stress.values[i] / 1e6 << "\n";
    if (!out) fail((dir / "incident_wave.csv").string() + ": cannot write");
  }
  // The face waves from the pulse's t = 0 at face a, for the pulse and as long again after it.
  const double origin = r.pulse_start_s + wi;
  const double dt = r.incident_gauge.dt_s;
  double span = 2.0 * r.pulse_stress.end_time() + 100e-6;
  for (const Signal* s : {&r.faces.reflected, &r.faces.transmitted}) span = std::min(span, s->end_time() - origin);
  const auto count = static_cast<std::size_t>(std::max(0.0, std::floor(span / dt))) + 1;
  {
    std::ofstream out(dir / "measured_waves.csv");
    out << "time_us,incident_strain,reflected_strain,transmitted_strain\n" << std::setprecision(10);
    for (std::size_t i = 0; i < count; ++i) {
      const double t = origin + double(i) * dt;
      out << double(i) * dt * 1e6 << "," << value_at(r.faces.incident, t) << "," << value_at(r.faces.reflected, t) << ","
          << value_at(r.faces.transmitted, t) << "\n";
    }
    if (!out) fail((dir / "measured_waves.csv").string() + ": cannot write");
  }
  json channels = json::array();
  for (const ChannelInfo& ch : r.channels)
    channels.push_back({{"column", ch.column}, {"bar", ch.bar}, {"distance_mm", ch.distance_m * 1e3},
                        {d.volts ? "baseline_V" : "baseline", ch.baseline},
                        {"baseline_microstrain", ch.baseline_strain * 1e6}, {"noise_microstrain", ch.noise_strain * 1e6}});
  const json bars = {{"modulus_GPa", d.bars.modulus_Pa / 1e9},
                     {"density_kg_m3", d.bars.density_kg_m3},
                     {"diameter_mm", d.bars.diameter_m * 1e3},
                     {"incident_length_mm", d.bars.incident_length_m * 1e3},
                     {"transmission_length_mm", d.bars.transmission_length_m * 1e3},
                     {"incident_gauge_mm", d.incident.front().distance_m * 1e3},
                     {"transmission_gauge_mm", d.transmission.front().distance_m * 1e3}};
  json summary = {
      {"format", "shpb-record 1"},
      {"record", record_name},
      {"samples", r.incident_gauge.size()},
      {"sample_interval_us", dt * 1e6},
      {"bars", bars},
      {"bar_poisson", d.bars.poisson},
      {"bar_wave_speed_m_per_s", c},
      {"specimen", {{"type", d.specimen.type}, {"diameter_mm", d.specimen.diameter_m * 1e3},
                    {"length_mm", d.specimen.length_m * 1e3}, {"modulus_GPa", d.specimen.modulus_Pa / 1e9},
                    {"poisson", d.specimen.poisson}}},
      {"channels", channels},
      {"incident_front_us", r.front_s * 1e6},
      {"pulse_start_us", r.pulse_start_s * 1e6},
      {"pulse_lead_us", (r.front_s - r.pulse_start_s) * 1e6},
      {"pulse_duration_us", r.pulse_duration_s * 1e6},
      {"incident_peak_microstrain", -peak_value(scaled(r.incident_part, -1.0)) * 1e6},
      {"separation", r.separation},
      {"dispersion_correction", d.dispersion_correction},
      {"incident_wave_file", "incident_wave.csv"},
      {"measured_waves_file", "measured_waves.csv"},
      {"warnings", r.warnings}};
  if (r.separation == "time_window") summary["split_us"] = r.split_s * 1e6;
  {
    std::ofstream out(dir / "record.json");
    out << summary.dump(2) << "\n";
    if (!out) fail((dir / "record.json").string() + ": cannot write");
  }
  json bars_block = bars;
  json scene = {{"type", d.specimen.type == "compression" ? kind_names::kShpbCompression : kind_names::kShpbBrazilian},
                {"specimen", {{"diameter_mm", d.specimen.diameter_m * 1e3}, {"thickness_mm", d.specimen.length_m * 1e3}}},
                {"contact", {{"rock_modulus_GPa", d.specimen.modulus_Pa / 1e9}, {"rock_poisson", d.specimen.poisson}}},
                {"wave", {{"record", std::filesystem::absolute(dir / "record.json").lexically_normal().string()}}},
                {"bars", bars_block}};
  {
    std::ofstream out(dir / "scene.json");
    out << scene.dump(2) << "\n";
  }
  return summary;
}

namespace {

double get_number(const json& j, const char* key, const std::string& file) {
  if (!j.contains(key) || !j.at(key).is_number()) fail(file + ": missing number '" + key + "'");
  return j.at(key).get<double>();
}

}  // namespace

StoredRecord load_stored_record(const std::filesystem::path& record_json) {
  const std::string name = record_json.string();
  // Regular files under a size limit only (a FIFO or /dev/zero named as a record must not hang a run).
  std::string summary_text;
  try {
    summary_text = read_input_file(name, kMaxRecordBytes);
  } catch (const std::exception& e) {
    fail(std::string(e.what()) + " (expected the record.json of `shpb record import`)");
  }
  StoredRecord s;
  try {
    s.summary = json::parse(summary_text);
  } catch (const json::parse_error& e) {
    fail(name + ": invalid JSON: " + e.what());
  }
  const json& j = s.summary;
  if (!j.is_object() || j.value("format", "") != "shpb-record 1")
    fail(name + ": not a record summary (expected \"format\": \"shpb-record 1\", written by shpb record import)");
  try {
    const json& b = j.at("bars");
    s.bars.modulus_Pa = get_number(b, "modulus_GPa", name) * 1e9;
    s.bars.density_kg_m3 = get_number(b, "density_kg_m3", name);
    s.bars.diameter_m = get_number(b, "diameter_mm", name) * 1e-3;
    s.bars.incident_length_m = get_number(b, "incident_length_mm", name) * 1e-3;
    s.bars.transmission_length_m = get_number(b, "transmission_length_mm", name) * 1e-3;
    s.bars.poisson = get_number(j, "bar_poisson", name);
    s.incident_gauge_m = get_number(b, "incident_gauge_mm", name) * 1e-3;
    s.transmission_gauge_m = get_number(b, "transmission_gauge_mm", name) * 1e-3;
    const json& sp = j.at("specimen");
    s.specimen.type = sp.at("type").get<std::string>();
    s.specimen.diameter_m = get_number(sp, "diameter_mm", name) * 1e-3;
    s.specimen.length_m = get_number(sp, "length_mm", name) * 1e-3;
    s.specimen.modulus_Pa = get_number(sp, "modulus_GPa", name) * 1e9;
    s.specimen.poisson = get_number(sp, "poisson", name);
    s.pulse_duration_s = get_number(j, "pulse_duration_us", name) * 1e-6;
    s.lead_s = get_number(j, "pulse_lead_us", name) * 1e-6;
    const std::filesystem::path folder = record_json.parent_path();
    s.incident_wave_file = folder / j.at("incident_wave_file").get<std::string>();
    const std::filesystem::path waves = folder / j.at("measured_waves_file").get<std::string>();
    const std::string waves_text = read_input_file(waves.string(), kMaxRecordBytes);
    const std::string pulse_text = read_input_file(s.incident_wave_file.string(), kMaxRecordBytes);
    s.content_hash = hex64(fnv1a(summary_text + '\0' + pulse_text + '\0' + waves_text));
    std::istringstream w(waves_text);
    std::string line;
    std::getline(w, line);
    std::vector<double> tt, a, b2, c;
    std::size_t number = 1;
    while (std::getline(w, line)) {
      ++number;
      if (blank(line)) continue;
      std::istringstream row(line);
      double v[4];
      char comma;
      if (!(row >> v[0] >> comma >> v[1] >> comma >> v[2] >> comma >> v[3]))
        fail(waves.string() + ":" + std::to_string(number) + ": expected 4 numbers (time_us and three strains)");
      tt.push_back(v[0] * 1e-6);
      a.push_back(v[1]);
      b2.push_back(v[2]);
      c.push_back(v[3]);
      if (tt.size() > kMaxRecordRows) fail(waves.string() + ": too many rows");
    }
    if (tt.size() < 10) fail(waves.string() + ": fewer than 10 rows");
    const double dt = (tt.back() - tt.front()) / double(tt.size() - 1);
    s.faces = FaceStrains{Signal{tt.front(), dt, a}, Signal{tt.front(), dt, b2}, Signal{tt.front(), dt, c}};
  } catch (const json::exception& e) {
    fail(name + ": " + e.what());
  }
  return s;
}

}  // namespace shpb::solver::records
