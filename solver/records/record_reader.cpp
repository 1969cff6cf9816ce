// The record description and the reader of the text record (lab_record.hpp): every bad key, line
// or column an error that names it.
#include "solver/records/lab_record.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <numbers>
#include <sstream>

#include "solver/input_file.hpp"

namespace shpb::solver::records {

using nlohmann::json;

namespace {

using detail::fail;
using detail::num;

// --- the description (JSON) ---

class Reader {
 public:
  Reader(const json& j, std::string name) : root_(j), name_(std::move(name)) {}
  const json* at(const std::string& ptr, bool required) const {
    const json::json_pointer p(ptr);
    if (!root_.contains(p)) {
      if (required) fail(name_ + ": " + ptr + ": missing");
      return nullptr;
    }
    return &root_.at(p);
  }
  double number(const std::string& ptr, double lo, double hi, bool required, double fallback = 0.0) const {
    const json* v = at(ptr, required);
    if (!v) return fallback;
    if (!v->is_number()) fail(name_ + ": " + ptr + ": expected a number, got " + escaped_prefix(v->dump()));
    const double x = v->get<double>();
    if (!std::isfinite(x) || !(x > lo) || x > hi)
      fail(name_ + ": " + ptr + ": " + num(x) + " out of range: expected > " + num(lo) + " and <= " + num(hi));
    return x;
  }
  std::string string(const std::string& ptr, const std::vector<std::string>& allowed, bool required,
                     const std::string& fallback = "") const {
    const json* v = at(ptr, required);
    if (!v) return fallback;
    if (!v->is_string()) fail(name_ + ": " + ptr + ": expected a string, got " + escaped_prefix(v->dump()));
    const std::string s = v->get<std::string>();
    if (!allowed.empty() && std::find(allowed.begin(), allowed.end(), s) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + json(a).dump();
      fail(name_ + ": " + ptr + ": unknown value " + json(escaped_prefix(s)).dump() + ": expected one of " + list);
    }
    return s;
  }
  bool boolean(const std::string& ptr, bool fallback) const {
    const json* v = at(ptr, false);
    if (!v) return fallback;
    if (!v->is_boolean()) fail(name_ + ": " + ptr + ": expected true or false, got " + escaped_prefix(v->dump()));
    return v->get<bool>();
  }
  // Unknown keys of an object are errors (a typo must not become a silent default).
  void keys(const std::string& ptr, const std::vector<std::string>& known) const {
    const json* v = ptr.empty() ? &root_ : at(ptr, false);
    if (!v) return;
    if (!v->is_object()) fail(name_ + ": " + (ptr.empty() ? "/" : ptr) + ": expected an object");
    for (const auto& [key, value] : v->items())
      if (std::find(known.begin(), known.end(), key) == known.end()) {
        std::string list;
        for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
        fail(name_ + ": " + ptr + "/" + escaped_prefix(key) + ": unknown key (expected one of: " + list + ")");
      }
  }
  const std::string& name() const { return name_; }

 private:
  const json& root_;
  std::string name_;
};

// strain per volt from a "gain" object at `ptr`: {"strain_per_volt"} or the bridge's numbers.
// Bridge output V = G V_ex n GF eps / 4 (n the bridge factor: 1 quarter, 2 half, 4 full bridge).
double read_gain(const Reader& r, const std::string& ptr) {
  r.keys(ptr, {"strain_per_volt", "bridge_factor", "gauge_factor", "excitation_V", "amplifier_gain"});
  if (r.at(ptr + "/strain_per_volt", false)) {
    if (r.at(ptr + "/bridge_factor", false) || r.at(ptr + "/gauge_factor", false))
      fail(r.name() + ": " + ptr + ": give strain_per_volt or bridge_factor, gauge_factor and excitation_V, not both");
    return r.number(ptr + "/strain_per_volt", 0.0, 1e6, true);
  }
  const double n = r.number(ptr + "/bridge_factor", 0.0, 100.0, true);
  const double gf = r.number(ptr + "/gauge_factor", 0.0, 1000.0, true);
  const double vex = r.number(ptr + "/excitation_V", 0.0, 1000.0, true);
  const double g = r.number(ptr + "/amplifier_gain", 0.0, 1e9, false, 1.0);
  return 4.0 / (n * gf * vex * g);
}

std::vector<GaugeStation> read_stations(const Reader& r, const std::string& ptr, const RecordDescription& d,
                                        double default_gain, bool have_default) {
  const json* v = r.at(ptr, true);
  if (!v->is_array() || v->empty() || v->size() > 4)
    fail(r.name() + ": " + ptr + ": expected a list of 1 to 4 gauge stations {distance_mm, columns}");
  std::vector<GaugeStation> out;
  for (std::size_t k = 0; k < v->size(); ++k) {
    const std::string p = ptr + "/" + std::to_string(k);
    r.keys(p, {"distance_mm", "columns", "gain"});
    GaugeStation g;
    g.distance_m = r.number(p + "/distance_mm", 0.0, 1e5, true) * 1e-3;
    const json* cols = r.at(p + "/columns", true);
    if (!cols->is_array() || cols->empty() || cols->size() > 2)
      fail(r.name() + ": " + p + "/columns: expected 1 or 2 column names (one gauge or a diametral pair)");
    for (std::size_t c = 0; c < cols->size(); ++c) {
      const std::string name = r.string(p + "/columns/" + std::to_string(c), {}, true);
      if (std::find(d.columns.begin(), d.columns.end(), name) == d.columns.end())
        fail(r.name() + ": " + p + "/columns/" + std::to_string(c) + ": " + json(escaped_prefix(name)).dump() +
             " is not one of /format/columns");
      if (name == d.time_column)
        fail(r.name() + ": " + p + "/columns/" + std::to_string(c) + ": the time column is not a gauge");
      g.columns.push_back(name);
    }
    if (r.at(p + "/gain", false)) g.strain_per_volt = read_gain(r, p + "/gain");
    else if (have_default) g.strain_per_volt = default_gain;
    else if (d.volts) fail(r.name() + ": " + p + ": channels in volts need /channels/gain or a station gain");
    if (!d.volts) g.strain_per_volt = default_gain;
    out.push_back(std::move(g));
  }
  return out;
}

}  // namespace

double BarsSpec::wave_speed() const { return std::sqrt(modulus_Pa / density_kg_m3); }
double BarsSpec::area() const { return std::numbers::pi * diameter_m * diameter_m / 4.0; }

std::string escaped_prefix(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size() && i < 24; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f && c != '\\' && c != '\'') out += static_cast<char>(c);
    else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  if (s.size() > 24) out += "...";
  return out;
}

RecordDescription parse_description(const json& j, const std::string& name) {
  Reader r(j, name);
  if (!j.is_object()) fail(name + ": expected a JSON object");
  r.keys("", {"format", "channels", "bars", "gauges", "specimen", "analysis"});
  RecordDescription d;
  r.keys("/format", {"header_lines", "separator", "decimal", "columns", "time_column", "time_unit"});
  if (const json* h = r.at("/format/header_lines", false)) {
    if (!h->is_number_integer() || h->get<long long>() < 0 || h->get<long long>() > 10000)
      fail(name + ": /format/header_lines: expected an integer in [0, 10000], got " + escaped_prefix(h->dump()));
    d.header_lines = h->get<std::size_t>();
  }
  const std::string sep = r.string("/format/separator", {",", ";", "tab", "auto"}, false, "auto");
  d.separator = sep == "," ? ',' : sep == ";" ? ';' : sep == "tab" ? '\t' : 0;
  d.decimal = r.string("/format/decimal", {".", ","}, false, ".")[0];
  if (d.decimal == ',' && d.separator == ',')
    fail(name + ": /format/decimal: a decimal comma needs /format/separator \";\" or \"tab\"");
  const json* cols = r.at("/format/columns", true);
  if (!cols->is_array() || cols->size() < 3 || cols->size() > kMaxColumns)
    fail(name + ": /format/columns: expected a list of 3 to " + std::to_string(kMaxColumns) + " column names");
  for (std::size_t c = 0; c < cols->size(); ++c) {
    const std::string n = r.string("/format/columns/" + std::to_string(c), {}, true);
    if (n.empty() || std::find(d.columns.begin(), d.columns.end(), n) != d.columns.end())
      fail(name + ": /format/columns/" + std::to_string(c) + ": empty or repeated name " +
           json(escaped_prefix(n)).dump());
    d.columns.push_back(n);
  }
  d.time_column = r.string("/format/time_column", {}, false, d.columns.front());
  if (std::find(d.columns.begin(), d.columns.end(), d.time_column) == d.columns.end())
    fail(name + ": /format/time_column: " + json(escaped_prefix(d.time_column)).dump() +
         " is not one of /format/columns");
  const std::string unit = r.string("/format/time_unit", {"s", "ms", "us"}, false, "s");
  d.time_unit_s = unit == "s" ? 1.0 : unit == "ms" ? 1e-3 : 1e-6;

  r.keys("/channels", {"unit", "gain", "compression_positive"});
  const std::string cu = r.string("/channels/unit", {"V", "strain", "microstrain"}, false, "V");
  d.volts = cu == "V";
  d.compression_positive = r.boolean("/channels/compression_positive", false);
  double gain = cu == "microstrain" ? 1e-6 : 1.0;
  bool have_gain = !d.volts;
  if (r.at("/channels/gain", false)) {
    if (!d.volts) fail(name + ": /channels/gain: only for channels in volts (/channels/unit \"V\")");
    gain = read_gain(r, "/channels/gain");
    have_gain = true;
  }
  r.keys("/gauges", {"incident", "transmission"});
  d.incident = read_stations(r, "/gauges/incident", d, gain, have_gain);
  d.transmission = read_stations(r, "/gauges/transmission", d, gain, have_gain);
  if (d.transmission.size() > 1)
    fail(name + ": /gauges/transmission: " + std::to_string(d.transmission.size()) +
         " stations: expected one (the analysis uses one transmission station)");
  if (d.incident.size() > 2)
    fail(name + ": /gauges/incident: " + std::to_string(d.incident.size()) +
         " stations: expected one, or two for the two-gauge separation");

  r.keys("/bars", {"modulus_GPa", "density_kg_m3", "diameter_mm", "poisson", "incident_length_mm",
                   "transmission_length_mm", "yield_MPa"});
  d.bars.modulus_Pa = r.number("/bars/modulus_GPa", 0.0, 1e4, true) * 1e9;
  d.bars.density_kg_m3 = r.number("/bars/density_kg_m3", 0.0, 1e5, true);
  d.bars.diameter_m = r.number("/bars/diameter_mm", 0.0, 1e4, true) * 1e-3;
  d.bars.poisson = r.number("/bars/poisson", -1e-12, 0.5, false, 0.3);
  d.bars.poisson_given = r.at("/bars/poisson", false) != nullptr;
  d.bars.yield_Pa = r.number("/bars/yield_MPa", 0.0, 1e5, false, 0.0) * 1e6;
  d.bars.incident_length_m = r.number("/bars/incident_length_mm", 0.0, 1e5, true) * 1e-3;
  d.bars.transmission_length_m = r.number("/bars/transmission_length_mm", 0.0, 1e5, true) * 1e-3;
  for (const auto* stations : {&d.incident, &d.transmission}) {
    const bool inc = stations == &d.incident;
    const double length = inc ? d.bars.incident_length_m : d.bars.transmission_length_m;
    for (std::size_t k = 0; k < stations->size(); ++k)
      if ((*stations)[k].distance_m >= length)
        fail(name + ": /gauges/" + (inc ? "incident/" : "transmission/") + std::to_string(k) + "/distance_mm: " +
             num((*stations)[k].distance_m * 1e3) + " mm lies outside the bar (length " + num(length * 1e3) + " mm)");
  }
  if (d.incident.size() == 2 && std::abs(d.incident[0].distance_m - d.incident[1].distance_m) < 1e-3)
    fail(name + ": /gauges/incident/1/distance_mm: " + num(d.incident[1].distance_m * 1e3) +
         " mm: the two incident stations lie at one distance (/gauges/incident/0/distance_mm " +
         num(d.incident[0].distance_m * 1e3) +
         " mm): a diametral pair at one position is one station with two "
         "columns (\"columns\": [A, B]); two stations for the two-gauge separation lie at least 1 mm apart");
  r.keys("/specimen",
         {"type", "diameter_mm", "length_mm", "modulus_GPa", "poisson", "density_kg_m3", "resolution_scale"});
  d.specimen.type = r.string("/specimen/type", {"compression", "brazilian"}, true);
  d.specimen.diameter_m = r.number("/specimen/diameter_mm", 0.0, 1e4, true) * 1e-3;
  d.specimen.length_m = r.number("/specimen/length_mm", 0.0, 1e4, true) * 1e-3;
  d.specimen.modulus_Pa = r.number("/specimen/modulus_GPa", 0.0, 1e4, true) * 1e9;
  d.specimen.poisson = r.number("/specimen/poisson", -1e-12, 0.5, false, 0.2);
  d.specimen.density_kg_m3 = r.number("/specimen/density_kg_m3", 0.0, 1e5, false, 0.0);
  d.specimen.resolution_scale = r.number("/specimen/resolution_scale", 0.0, 100.0, false, 1.0);
  d.specimen.resolution_scale_given = r.at("/specimen/resolution_scale", false) != nullptr;
  r.keys("/analysis", {"dispersion_correction", "front_fraction", "max_bar_strain", "definitions", "stress",
                       "strain_rate", "loading_rate", "rate_rise_from", "rate_rise_to"});
  d.dispersion_correction = r.boolean("/analysis/dispersion_correction", false);
  d.front_fraction = r.number("/analysis/front_fraction", 0.0, 0.5, false, 0.02);
  d.max_bar_strain = r.number("/analysis/max_bar_strain", 0.0, 0.2, false, 0.0);
  AnalysisOptions& o = d.analysis;
  o.definitions = r.string("/analysis/definitions", {"model", "isrm"}, false, "model");
  if (o.definitions == "isrm") {  // the ISRM suggested method's (record_analysis.hpp isrm_options)
    o.stress = "mean";
    o.strain_rate = "three_wave";
    o.loading_rate = "linear_fit";
  }
  o.stress = r.string("/analysis/stress", {"back", "front", "mean"}, false, o.stress);
  o.strain_rate = r.string("/analysis/strain_rate", {"reflected", "three_wave"}, false, o.strain_rate);
  o.loading_rate = r.string("/analysis/loading_rate", {"rise", "linear_fit"}, false, o.loading_rate);
  o.rise_from = r.number("/analysis/rate_rise_from", 0.0, 1.0, false, 0.5);
  o.rise_to = r.number("/analysis/rate_rise_to", 0.0, 1.0, false, 1.0);
  if (!(o.rise_from < o.rise_to))
    fail(name + ": /analysis/rate_rise_to: " + num(o.rise_to) + ": expected above /analysis/rate_rise_from (" +
         num(o.rise_from) + ")");
  return d;
}

namespace {

// The JSON pointer of the value a parse failed at (a number that overflows a double, "1e999", is
// a parse error of the JSON library that names no key): a SAX pass that keeps the path.
class PathTracker : public json::json_sax_t {
 public:
  std::string pointer() const {
    std::string p;
    for (const Frame& f : stack_) p += "/" + (f.array ? std::to_string(f.index) : escape(f.key));
    return p.empty() ? "/" : p;
  }
  bool null() override { return value(); }
  bool boolean(bool) override { return value(); }
  bool number_integer(number_integer_t) override { return value(); }
  bool number_unsigned(number_unsigned_t) override { return value(); }
  bool number_float(number_float_t, const string_t&) override { return value(); }
  bool string(string_t&) override { return value(); }
  bool binary(binary_t&) override { return value(); }
  bool start_object(std::size_t) override {
    stack_.push_back({false, 0, ""});
    return true;
  }
  bool key(string_t& k) override {
    stack_.back().key = k;
    return true;
  }
  bool end_object() override { return close(); }
  bool start_array(std::size_t) override {
    stack_.push_back({true, 0, ""});
    return true;
  }
  bool end_array() override { return close(); }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override { return false; }

 private:
  struct Frame {
    bool array;
    std::size_t index;
    std::string key;
  };
  static std::string escape(const std::string& k) {
    std::string out;
    for (char ch : k) out += ch == '~' ? "~0" : ch == '/' ? "~1" : std::string(1, ch);
    return escaped_prefix(out);
  }
  bool value() {
    if (!stack_.empty() && stack_.back().array) ++stack_.back().index;
    return true;
  }
  bool close() {
    stack_.pop_back();
    return value();
  }
  std::vector<Frame> stack_;
};

}  // namespace

RecordDescription load_description(const std::filesystem::path& file) {
  std::string text;
  try {
    text = read_input_file(file.string(), kMaxDescriptionBytes);  // regular files under 1 MiB only
  } catch (const InputFileError& e) {
    fail(std::string(e.what()) + " (expected the record's description, JSON)");
  }
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    PathTracker where;
    json::sax_parse(text, &where);
    const bool overflow = e.id == 406;
    fail(file.filename().string() + ": " + where.pointer() + ": " +
         (overflow ? std::string("a number beyond the range of a double (expected a finite number)")
                   : "invalid JSON (" + std::string(e.what()).substr(0, 160) + ")"));
  }
  return parse_description(j, file.filename().string());
}

const std::vector<double>& RecordTable::column(const std::string& name) const {
  for (std::size_t k = 0; k < names.size(); ++k)
    if (names[k] == name) return columns[k];
  fail("record: no column " + escaped_prefix(name));
}

namespace {

std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \r");
  if (first == std::string_view::npos) return {};
  return s.substr(first, s.find_last_not_of(" \r") - first + 1);
}

const char* separator_name(char c) { return c == ',' ? "','" : c == ';' ? "';'" : "tab"; }

}  // namespace

RecordTable read_record_text(const std::string& text, const RecordDescription& d, const std::string& name) {
  if (text.size() > kMaxRecordBytes) fail(name + ": larger than " + std::to_string(kMaxRecordBytes >> 20) + " MiB");
  RecordTable t;
  const std::size_t ncol = d.columns.size();
  std::size_t time_index = 0;
  for (std::size_t k = 0; k < ncol; ++k) {
    if (d.columns[k] == d.time_column) time_index = k;
    else t.names.push_back(d.columns[k]);
  }
  t.columns.resize(t.names.size());
  char sep = d.separator;
  std::size_t pos = 0, line = 0;
  std::string field;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    const std::string_view raw(text.data() + pos, end - pos);
    pos = end + 1;
    ++line;
    if (line <= d.header_lines) continue;
    const std::string_view row = trim(raw);
    if (row.empty()) continue;
    const std::string where = name + ":" + std::to_string(line) + ": ";
    if (raw.size() > kMaxLineBytes) fail(where + "line longer than " + std::to_string(kMaxLineBytes) + " bytes");
    if (sep == 0)
      sep = row.find('\t') != std::string_view::npos ? '\t' : row.find(';') != std::string_view::npos ? ';' : ',';
    if (t.time_s.size() >= kMaxRecordRows) fail(where + "more than " + std::to_string(kMaxRecordRows) + " rows");
    std::size_t col = 0, start = 0;
    std::vector<std::string_view> fields;
    while (true) {
      const std::size_t s = row.find(sep, start);
      fields.push_back(row.substr(start, s == std::string_view::npos ? std::string_view::npos : s - start));
      if (s == std::string_view::npos || fields.size() > ncol + 1) break;
      start = s + 1;
    }
    if (fields.size() == ncol + 1 && trim(fields.back()).empty()) fields.pop_back();  // a trailing separator
    if (fields.size() != ncol) {
      std::string hint;
      for (char other : {',', ';', '\t'})
        if (other != sep && static_cast<std::size_t>(std::count(row.begin(), row.end(), other)) + 1 >= ncol) {
          hint = " (the line holds " + std::string(separator_name(other)) + ": is the separator right?)";
          break;
        }
      fail(where + "expected " + std::to_string(ncol) + " columns separated by " + separator_name(sep) + ", found " +
           (fields.size() > ncol ? "more" : std::to_string(fields.size())) + hint);
    }
    for (col = 0; col < ncol; ++col) {
      const std::string_view f = trim(fields[col]);
      const std::string at =
          where + "column " + std::to_string(col + 1) + " (" + escaped_prefix(d.columns[col]) + "): ";
      if (f.empty()) fail(at + "empty field");
      field.assign(f);
      if (d.decimal == ',') {
        if (field.find('.') != std::string::npos)
          fail(at + "'" + escaped_prefix(field) + "' has a decimal point; the description says decimal ','");
        std::replace(field.begin(), field.end(), ',', '.');
      } else if (field.find(',') != std::string::npos) {
        fail(at + "'" + escaped_prefix(field) + "' has a decimal comma; the description says decimal '.'");
      }
      double v = 0.0;
      const char* b = field.data();
      const char* e = b + field.size();
      if (*b == '+') ++b;
      const auto [ptr, ec] = std::from_chars(b, e, v);
      if (ec != std::errc() || ptr != e || !std::isfinite(v))
        fail(at + "'" + escaped_prefix(std::string(f)) + "' is not a finite number");
      if (col == time_index) t.time_s.push_back(v * d.time_unit_s);
      else t.columns[col < time_index ? col : col - 1].push_back(v);
    }
    const std::size_t n = t.time_s.size();
    if (n >= 2 && !(t.time_s[n - 1] > t.time_s[n - 2]))
      fail(where + "column " + std::to_string(time_index + 1) + " (" + escaped_prefix(d.time_column) +
           "): time does not increase");
  }
  const std::size_t n = t.time_s.size();
  if (n < 100) fail(name + ": " + std::to_string(n) + " data rows: expected at least 100");
  // The analysis needs uniform sampling: every step within 5 % of the mean step.
  const double dt = (t.time_s.back() - t.time_s.front()) / static_cast<double>(n - 1);
  std::size_t data_row = 0;
  line = 0;
  for (std::size_t i = 1; i < n; ++i) {
    const double step = t.time_s[i] - t.time_s[i - 1];
    if (std::abs(step - dt) > 0.05 * dt) {
      // Find the file line of data row i (the error names it).
      pos = 0;
      line = 0;
      data_row = 0;
      while (pos < text.size()) {
        std::size_t end = text.find('\n', pos);
        if (end == std::string::npos) end = text.size();
        ++line;
        if (line > d.header_lines && !trim(std::string_view(text.data() + pos, end - pos)).empty()) {
          if (data_row == i) break;
          ++data_row;
        }
        pos = end + 1;
      }
      fail(name + ":" + std::to_string(line) + ": column " + std::to_string(time_index + 1) + " (" +
           escaped_prefix(d.time_column) + "): time step " + num(step * 1e6) + " us differs from the record's mean " +
           num(dt * 1e6) + " us by more than 5 %: expected uniform sampling");
    }
  }
  return t;
}

RecordTable read_record_file(const std::filesystem::path& file, const RecordDescription& d) {
  std::string text;
  try {
    text = read_input_file(file.string(), kMaxRecordBytes);  // a FIFO, a device or /dev/zero: refused
  } catch (const InputFileError& e) {
    fail(std::string(e.what()) + " (expected the gauge record, text)");
  }
  return read_record_text(text, d, file.filename().string());
}

}  // namespace shpb::solver::records
