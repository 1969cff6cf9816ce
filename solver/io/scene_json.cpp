// JSON <-> Scene mapping with field-level validation (see scene_json.hpp).
#include "solver/io/scene_json.hpp"

#include "solver/records/record_scene.hpp"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <optional>
#include <set>
#include <sstream>

namespace shpb::solver {

using nlohmann::json;

namespace {

std::string show(const json& v) {
  std::string s = v.dump();
  return s.size() > 60 ? s.substr(0, 57) + "..." : s;
}

std::string fmt(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

// Reads the keys of one JSON object, recording errors by JSON pointer; finish() flags unknown keys.
class ObjectReader {
 public:
  ObjectReader(const json& parent, const std::string& key, std::string path, std::vector<InputError>& errors)
      : path_(std::move(path)), errors_(errors) {
    if (!parent.is_object() || !parent.contains(key)) return;
    const json& j = parent.at(key);
    if (!j.is_object()) {
      errors_.push_back({path_, "expected an object, got " + show(j)});
      return;
    }
    obj_ = &j;
  }
  ObjectReader(const json& root, std::vector<InputError>& errors) : errors_(errors) {
    if (!root.is_object()) errors_.push_back({"", "expected a scene object, got " + show(root)});
    else obj_ = &root;
  }

  bool present() const { return obj_ != nullptr; }
  const json& get(const std::string& key) const { return obj_->at(key); }
  bool has(const std::string& key) const { return obj_ && obj_->contains(key); }

  // A number in [lo, hi] given in the key's unit, stored after multiplying by `to_si`.
  void number(const std::string& key, double& out, double lo, double hi, double to_si = 1.0, bool lo_open = false) {
    seen_.insert(key);
    if (!has(key)) return;
    const json& v = obj_->at(key);
    const std::string where = path_ + "/" + key;
    if (!v.is_number()) {
      errors_.push_back({where, "expected a number, got " + show(v)});
      return;
    }
    const double x = v.get<double>();
    const bool low = lo_open ? !(x > lo) : !(x >= lo);
    if (!std::isfinite(x) || low || x > hi) {
      errors_.push_back({where, "value " + show(v) + " out of range: expected " + (lo_open ? "> " : ">= ") + fmt(lo) +
                                    " and <= " + fmt(hi)});
      return;
    }
    out = x * to_si;
  }
  void integer(const std::string& key, std::uint64_t& out, std::uint64_t lo, std::uint64_t hi) {
    seen_.insert(key);
    if (!has(key)) return;
    const json& v = obj_->at(key);
    if (!v.is_number_integer() || v.get<std::int64_t>() < 0 || v.get<std::uint64_t>() < lo ||
        v.get<std::uint64_t>() > hi) {
      errors_.push_back({path_ + "/" + key, "expected an integer in [" + std::to_string(lo) + ", " +
                                                std::to_string(hi) + "], got " + show(v)});
      return;
    }
    out = v.get<std::uint64_t>();
  }
  void integer(const std::string& key, int& out, int lo, int hi) {
    std::uint64_t u = static_cast<std::uint64_t>(out);
    integer(key, u, static_cast<std::uint64_t>(lo), static_cast<std::uint64_t>(hi));
    out = static_cast<int>(u);
  }
  void boolean(const std::string& key, bool& out) {
    seen_.insert(key);
    if (!has(key)) return;
    const json& v = obj_->at(key);
    if (!v.is_boolean()) errors_.push_back({path_ + "/" + key, "expected true or false, got " + show(v)});
    else out = v.get<bool>();
  }
  bool string(const std::string& key, std::string& out, const std::vector<std::string>& allowed = {}) {
    seen_.insert(key);
    if (!has(key)) return false;
    const json& v = obj_->at(key);
    if (!v.is_string()) {
      errors_.push_back({path_ + "/" + key, "expected a string, got " + show(v)});
      return false;
    }
    const std::string s = v.get<std::string>();
    if (!allowed.empty() && std::find(allowed.begin(), allowed.end(), s) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      errors_.push_back({path_ + "/" + key, "unknown value " + show(v) + ": expected one of " + list});
      return false;
    }
    out = s;
    return true;
  }
  void expect(const std::vector<std::string>& keys) { seen_.insert(keys.begin(), keys.end()); }
  void finish() {
    if (!obj_) return;
    for (const auto& [key, value] : obj_->items())
      if (!seen_.count(key)) {
        std::string list;
        for (const auto& k : seen_) list += (list.empty() ? "" : ", ") + k;
        errors_.push_back({path_ + "/" + key, "unknown key (expected one of: " + list + ")"});
      }
  }

 private:
  const json* obj_ = nullptr;
  std::string path_;
  std::vector<InputError>& errors_;
  std::set<std::string> seen_;
};

constexpr double kBig = 1e30;
constexpr double kMm = 1e-3, kUs = 1e-6, kMPa = 1e6, kGPa = 1e9, kMNm = 1e6;

std::vector<std::string> kind_names() {
  std::vector<std::string> names;
  for (const SceneKind* k : scene_kinds()) names.emplace_back(k->name);
  return names;
}

// A kind's own keys (SceneKind::keys), read in its rig's block into Scene::kind_options.
void read_kind_keys(ObjectReader& r, Scene& s) {
  s.kind_options = default_kind_options(*s.kind);
  for (std::size_t k = 0; k < s.kind->keys.size(); ++k) {
    const LawKey& key = s.kind->keys[k];
    r.number(key.name, s.kind_options[k], key.lo, key.hi, key.to_si);
  }
}

void write_kind_keys(json& block, const Scene& s) {
  for (std::size_t k = 0; k < s.kind->keys.size() && k < s.kind_options.size(); ++k)
    block[s.kind->keys[k].name] = s.kind_options[k] / s.kind->keys[k].to_si;
}

// The path of a wave file under `files`, or nullopt with the reason in `why`.
std::optional<std::string> wave_path(const std::string& file, const FileAccess& files, std::string& why) {
  if (!files.allowed) {
    why = "file paths are not accepted here: " + files.refusal;
    return std::nullopt;
  }
  if (file.empty() || file.find('\0') != std::string::npos) {
    why = "expected a file path";
    return std::nullopt;
  }
  std::filesystem::path p(file);
  if (p.is_relative() && !files.base_dir.empty()) p = std::filesystem::path(files.base_dir) / p;
  if (files.root.empty()) return p.string();
  // Inside the root once every symlink is followed: the realpath of the file against the root's. A
  // client of the server learns nothing about files outside it: a missing, unreadable or outside path
  // gets one and the same answer.
  std::error_code ec;
  const std::filesystem::path root = std::filesystem::canonical(files.root, ec);
  if (ec) {
    why = "the input folder (--input-dir) cannot be resolved";
    return std::nullopt;
  }
  why = "expected the name of a readable file inside the input folder (--input-dir)";
  const std::filesystem::path real = std::filesystem::canonical(p, ec);
  if (ec) return std::nullopt;
  const std::string r = root.string(), f = real.string();
  if (f.size() <= r.size() || f.compare(0, r.size(), r) != 0 || (r != "/" && f[r.size()] != '/')) return std::nullopt;
  if (!std::filesystem::is_regular_file(real, ec) || ::access(f.c_str(), R_OK) != 0) return std::nullopt;
  why.clear();
  return f;
}

// "samples": [[time_us, stress_MPa], ...], bounded in count before anything is copied.
bool read_samples(const json& v, std::vector<std::array<double, 2>>& out, std::vector<InputError>& errors) {
  if (!v.is_array()) {
    errors.push_back({"/wave/samples", "expected an array of [time_us, stress_MPa], got " + show(v)});
    return false;
  }
  if (v.size() > kMaxWaveSamples) {
    errors.push_back(
        {"/wave/samples", std::to_string(v.size()) + " samples: the limit is " + std::to_string(kMaxWaveSamples)});
    return false;
  }
  out.clear();
  for (std::size_t i = 0; i < v.size(); ++i) {
    const json& row = v[i];
    if (!row.is_array() || row.size() != 2 || !row[0].is_number() || !row[1].is_number()) {
      errors.push_back(
          {"/wave/samples/" + std::to_string(i), "expected [time_us, stress_MPa] (two numbers), got " + show(row)});
      return false;
    }
    out.push_back({row[0].get<double>(), row[1].get<double>()});
  }
  return true;
}

void read_measured(ObjectReader& r, Scene& s, std::vector<InputError>& errors, const FileAccess& files) {
  std::string file;
  const bool has_file = r.string("file", file);
  r.expect({"samples"});
  std::vector<std::array<double, 2>> samples;
  if (r.has("samples")) {
    // Given samples win; a "file" beside them is their label only and is not read.
    if (!read_samples(r.get("samples"), samples, errors)) return;
    try {
      s.shpb.bars.wave = measured_from_samples(samples);
    } catch (const std::exception& e) {
      errors.push_back({"/wave/samples", e.what()});
      return;
    }
  } else if (!has_file) {
    if (!r.has("file"))
      errors.push_back({"/wave",
                        "a csv wave needs \"samples\": [[time_us, stress_MPa], ...] or \"file\": a CSV "
                        "of time_us,stress_MPa"});
    return;
  } else {
    std::string why;
    const auto path = wave_path(file, files, why);
    if (!path) {
      errors.push_back({"/wave/file", why});
      return;
    }
    try {
      s.shpb.bars.wave = load_wave_csv(*path, &samples);
    } catch (const std::exception& e) {
      errors.push_back({"/wave/file", e.what()});
      return;
    }
  }
  s.shpb.wave_name = "csv";
  s.shpb.wave_samples = std::move(samples);
  s.shpb.wave_file = has_file ? file : std::string();
}

void read_wave(const json& root, Scene& s, std::vector<InputError>& errors, const FileAccess& files) {
  ObjectReader r(root, "wave", "/wave", errors);
  if (!r.present()) return;
  std::string preset, shape;
  if (r.has("record")) {  // the incident pulse of an imported lab record (solver/records)
    std::string file, path, content, expected;
    const bool pinned = r.string("record_content", expected);  // written by scene_to_json
    if (r.string("record", file)) {
      // The record is read under the same rules as a wave file (base folder, --input-dir, refusal).
      std::string why;
      if (const auto allowed = wave_path(file, files, why)) {
        if (auto w = records::load_record_wave(*allowed, "", errors, path, content)) {
          s.shpb.bars.wave = *w;
          s.shpb.wave_name = records::kRecordWavePrefix + path;
          s.shpb.wave_record_content = content;
          // A queued run must read the record it was submitted with, not one imported over it since.
          if (pinned && expected != content)
            errors.push_back({"/wave/record_content",
                              "the record's files changed since this scene was resolved "
                              "(content " +
                                  content + ", expected " + expected.substr(0, 16) + "): submit the scene again"});
        }
      } else {
        errors.push_back({"/wave/record", why});
      }
    }
    if (r.has("preset") || r.has("shape"))
      errors.push_back({"/wave", "give one of \"preset\", \"shape\" or \"record\""});
    r.expect({"preset", "shape"});
    r.finish();
    return;
  }
  const bool has_preset = r.has("preset");
  const bool has_shape = r.has("shape");
  if (has_preset == has_shape) {
    r.string("preset", preset);
    r.string("shape", shape);
    errors.push_back({"/wave",
                      "give exactly one of \"preset\" (wave1, wave2, wave3) or \"shape\" "
                      "(half_sine, trapezoid, csv)"});
    r.finish();
    return;
  }
  if (has_preset) {
    if (r.string("preset", preset, preset_names())) {
      s.shpb.wave_name = preset;
      s.shpb.bars.wave = preset_wave(preset);
    }
    r.finish();
    return;
  }
  if (!r.string("shape", shape, {"half_sine", "trapezoid", "csv"})) {
    r.finish();
    return;
  }
  if (shape == "half_sine") {
    HalfSine w = kDefaultHalfSine;
    r.number("amplitude_MPa", w.amplitude_Pa, 0.0, 1e5, kMPa, true);
    r.number("duration_us", w.duration_s, 0.0, 1e4, kUs, true);
    s.shpb.bars.wave = w;
  } else if (shape == "trapezoid") {
    Trapezoid w = kDefaultTrapezoid;
    r.number("amplitude_MPa", w.amplitude_Pa, 0.0, 1e5, kMPa, true);
    r.number("rise_us", w.rise_s, 0.0, 1e4, kUs);
    r.number("plateau_us", w.plateau_s, 0.0, 1e4, kUs);
    r.number("fall_us", w.fall_s, 0.0, 1e4, kUs);
    s.shpb.bars.wave = w;
  } else {
    read_measured(r, s, errors, files);
  }
  if (shape != "csv") s.shpb.wave_name = shape;
  r.finish();
}

}  // namespace

Scene parse_scene(const json& j, std::vector<InputError>& errors, const FileAccess& files) {
  Scene s;
  ObjectReader root(j, errors);
  if (!root.present()) return s;
  std::string type;
  if (!root.has("type")) errors.push_back({"/type", "missing: expected one of " + scene_kind_names(", ")});
  if (root.string("type", type, kind_names())) s.kind = find_scene_kind(type);
  const bool platens = s.kind->rig == TestRig::platens;
  s.solver.dt_safety = default_dt_safety(*s.kind);

  {
    ObjectReader r(j, "specimen", "/specimen", errors);
    std::string preset;
    r.string("preset", preset, {"paper"});
    SpecimenSpec& p = s.specimen;
    r.number("diameter_mm", p.diameter, 0.0, 1e4, kMm, true);
    r.number("thickness_mm", p.thickness, 0.0, 1e4, kMm, true);
    r.number("radius_min_mm", p.radius_min, 0.0, 1e3, kMm, true);
    r.number("radius_max_mm", p.radius_max, 0.0, 1e3, kMm, true);
    r.number("density_kg_m3", p.density, 0.0, 1e5, 1.0, true);
    r.number("genesis_pressure_GPa", p.genesis_pressure, 0.0, 1e3, kGPa, true);
    r.number("genesis_kn_MN_per_m", p.genesis_kn, 0.0, 1e12, kMNm, true);
    r.integer("seed", p.seed, 0, std::numeric_limits<std::uint32_t>::max());
    r.number("gap_tolerance", p.gap_tolerance, 0.0, 0.5);
    r.number("resolution_scale", s.resolution_scale, 0.1, 10.0);
    r.finish();
  }
  {
    ObjectReader r(j, "contact", "/contact", errors);
    ContactParams& c = s.contact;
    std::vector<std::string> laws, rates;
    for (const LawStyle* l : law_table()) laws.emplace_back(l->name);
    for (const RateVelocityChoice& rv : rate_velocity_choices()) rates.emplace_back(rv.name);
    c.law_name = default_law().name;
    const bool has_law = r.has("law");
    r.string("law", c.law_name, laws);
    std::string rate_velocity;
    if (r.string("rate_velocity", rate_velocity, rates)) {
      const char* law = "";
      for (const RateVelocityChoice& rv : rate_velocity_choices())
        if (rate_velocity == rv.name) law = rv.law;
      if (has_law && c.law_name != law)
        errors.push_back({"/contact/rate_velocity", "'" + rate_velocity + "' is the law '" + law +
                                                        "', but /contact/law is '" + c.law_name +
                                                        "': give one of them"});
      else c.law_name = law;
    }
    // The law's own keys, in its unit, stored in SI.
    c.law_options.clear();
    for (const LawKey& key : c.style().keys) {
      double v = key.default_value * key.to_si;
      if (key.integer) {
        int n = static_cast<int>(key.default_value);
        r.integer(key.name, n, static_cast<int>(key.lo), static_cast<int>(key.hi));
        v = n * key.to_si;
      } else {
        r.number(key.name, v, key.lo, key.hi, key.to_si);
      }
      c.law_options.push_back(v);
    }
    const CalibratedContact calibrated = default_contact(s.resolution_scale);  // the scale's calibrated set
    c.kn = calibrated.kn;
    c.ks = calibrated.ks;
    c.nb = calibrated.nb;
    c.sb = calibrated.sb;
    r.number("kn_MN_per_m", c.kn, 0.0, kBig, kMNm, true);
    r.number("ks_MN_per_m", c.ks, 0.0, kBig, kMNm, true);
    r.number("nb_N", c.nb, 0.0, kBig, 1.0, true);
    r.number("sb_N", c.sb, 0.0, kBig, 1.0, true);
    r.number("friction", c.friction, 0.0, 100.0);
    r.number("beta_n", c.beta_n_prime, 0.0, 1e12);
    r.number("beta_s", c.beta_s_prime, 0.0, 1e12);
    r.number("rock_modulus_GPa", c.rock_modulus, 0.0, 1e4, kGPa, true);
    r.number("rock_density_kg_m3", c.rock_density, 0.0, 1e5, 1.0, true);
    r.number("rock_poisson", c.rock_poisson, 0.0, 0.5);
    r.finish();
  }
  {
    ObjectReader r(j, "loading", "/loading", errors);
    StaticLoading& l = s.loading;
    r.number("platen_speed_m_per_s", l.platen_speed, 0.0, 100.0, 1.0, true);
    r.number("damping", l.damping, 0.0, 0.99);
    r.number("stop_drop", l.stop_drop, 0.0, 1.0, 1.0, true);
    r.number("max_strain", l.max_strain, 0.0, 0.5, 1.0, true);
    r.integer("record_every", l.record_every, 1, 1000000);
    if (platens) read_kind_keys(r, s);
    r.finish();
  }
  read_wave(j, s, errors, files);
  {
    ObjectReader r(j, "bars", "/bars", errors);
    SplitBarsDef& b = s.shpb.bars;
    double density = b.incident.density_kg_m3, modulus = b.incident.modulus_Pa, diameter = b.incident.diameter_m;
    r.number("density_kg_m3", density, 0.0, 1e5, 1.0, true);
    r.number("modulus_GPa", modulus, 0.0, 1e4, kGPa, true);
    r.number("diameter_mm", diameter, 0.0, 1e4, kMm, true);
    r.number("incident_length_mm", b.incident.length_m, 0.0, 1e5, kMm, true);
    r.number("transmission_length_mm", b.transmission.length_m, 0.0, 1e5, kMm, true);
    r.number("element_length_mm", b.element_length_m, 0.0, 1e3, kMm, true);
    r.number("incident_gauge_mm", b.incident_gauge_m, 0.0, 1e5, kMm, true);
    r.number("transmission_gauge_mm", b.transmission_gauge_m, 0.0, 1e5, kMm, true);
    r.number("face_friction", b.face_mu, 0.0, 100.0);
    r.number("damping", s.shpb.damping, 0.0, 0.99);
    r.number("equilibrium_tolerance", s.shpb.equilibrium_tolerance, 0.0, 10.0, 1.0, true);
    r.number("stop_drop", b.stop_drop, 0.0, 0.99);
    if (!platens) read_kind_keys(r, s);
    for (BarSegment* seg : {&b.incident, &b.transmission}) {
      seg->density_kg_m3 = density;
      seg->modulus_Pa = modulus;
      seg->diameter_m = diameter;
    }
    r.finish();
  }
  {
    ObjectReader r(j, "solver", "/solver", errors);
    r.number("dt_safety", s.solver.dt_safety, 0.0, 1.0, 1.0, true);
    r.number("dt_s", s.solver.dt, 0.0, 1.0);
    r.number("skin_ratio", s.solver.skin_ratio, 0.0, 5.0, 1.0, true);
    r.number("domain_mm", s.solver.domain_radius, 0.0, 1e5, kMm, true);
    r.finish();
  }
  {
    ObjectReader r(j, "output", "/output", errors);
    r.boolean("snapshots", s.output.snapshots);
    r.number("snapshot_every_us", s.output.snapshot_every, 0.0, 1e6, kUs, true);
    r.finish();
  }
  root.expect({"specimen", "contact", "loading", "wave", "bars", "solver", "output"});
  root.finish();
  for (const char* key : {"wave", "bars"})
    if (platens && root.has(key))
      errors.push_back({std::string("/") + key, "not used by the static scene " + type + " (SHPB scenes only)"});
  if (!platens && root.has("loading"))
    errors.push_back({"/loading", "not used by the SHPB scene " + type + " (static scenes only)"});
  for (auto& e : validate(s)) errors.push_back(std::move(e));
  records::check_scene_against_record(s, errors);
  return s;
}

json scene_to_json(const Scene& s) {
  const SpecimenSpec& p = s.specimen;
  const ContactParams& c = s.contact;
  const SplitBarsDef& b = s.shpb.bars;
  json j;
  j["type"] = s.kind->name;
  j["specimen"] = {{"diameter_mm", p.diameter / kMm},
                   {"thickness_mm", p.thickness / kMm},
                   {"radius_min_mm", p.radius_min / kMm},
                   {"radius_max_mm", p.radius_max / kMm},
                   {"density_kg_m3", p.density},
                   {"genesis_pressure_GPa", p.genesis_pressure / kGPa},
                   {"seed", p.seed},
                   {"gap_tolerance", p.gap_tolerance},
                   {"resolution_scale", s.resolution_scale}};
  if (p.genesis_kn > 0.0) j["specimen"]["genesis_kn_MN_per_m"] = p.genesis_kn / kMNm;  // only where given: hashes keep
  j["contact"] = {{"kn_MN_per_m", c.kn / kMNm},
                  {"ks_MN_per_m", c.ks / kMNm},
                  {"nb_N", c.nb},
                  {"sb_N", c.sb},
                  {"friction", c.friction},
                  {"beta_n", c.beta_n_prime},
                  {"beta_s", c.beta_s_prime},
                  {"rock_modulus_GPa", c.rock_modulus / kGPa},
                  {"rock_density_kg_m3", c.rock_density},
                  {"rock_poisson", c.rock_poisson}};
  // The law is always named (the run hash must change with it): the paper's bond by its rate
  // velocity, any other law by its name; then its own keys.
  const char* rate_velocity = nullptr;
  for (const RateVelocityChoice& rv : rate_velocity_choices())
    if (c.law_name == rv.law) rate_velocity = rv.name;
  if (rate_velocity) j["contact"]["rate_velocity"] = rate_velocity;
  else j["contact"]["law"] = c.law_name;
  const std::vector<LawKey>& keys = c.style().keys;
  for (std::size_t k = 0; k < keys.size(); ++k) {
    const double v = k < c.law_options.size() ? c.law_options[k] / keys[k].to_si : keys[k].default_value;
    if (keys[k].integer) j["contact"][keys[k].name] = static_cast<int>(std::lround(v));
    else j["contact"][keys[k].name] = v;
  }
  j["solver"] = {{"dt_safety", s.solver.dt_safety},
                 {"dt_s", s.solver.dt},
                 {"skin_ratio", s.solver.skin_ratio},
                 {"domain_mm", s.solver.domain_radius / kMm}};
  j["output"] = {{"snapshots", s.output.snapshots}, {"snapshot_every_us", s.output.snapshot_every / kUs}};
  if (s.kind->rig == TestRig::bars) {
    json wave;
    const std::string& name = s.shpb.wave_name;
    if (name.rfind(records::kRecordWavePrefix, 0) == 0) {
      wave = {{"record", records::record_file(s)}, {"record_content", s.shpb.wave_record_content}};
    } else if (name == "csv") {
      // The samples as written: the run reads them (not the file), so the run hash covers them.
      wave = {{"shape", "csv"}, {"samples", s.shpb.wave_samples}};
      if (!s.shpb.wave_file.empty()) wave["file"] = s.shpb.wave_file;
    } else if (const auto* h = std::get_if<HalfSine>(&b.wave); h && name == "half_sine") {
      wave = {{"shape", "half_sine"}, {"amplitude_MPa", h->amplitude_Pa / kMPa}, {"duration_us", h->duration_s / kUs}};
    } else if (const auto* t = std::get_if<Trapezoid>(&b.wave); t && name == "trapezoid") {
      wave = {{"shape", "trapezoid"},
              {"amplitude_MPa", t->amplitude_Pa / kMPa},
              {"rise_us", t->rise_s / kUs},
              {"plateau_us", t->plateau_s / kUs},
              {"fall_us", t->fall_s / kUs}};
    } else {
      wave = {{"preset", name}};
    }
    j["wave"] = wave;
    j["bars"] = {{"density_kg_m3", b.incident.density_kg_m3},
                 {"modulus_GPa", b.incident.modulus_Pa / kGPa},
                 {"diameter_mm", b.incident.diameter_m / kMm},
                 {"incident_length_mm", b.incident.length_m / kMm},
                 {"transmission_length_mm", b.transmission.length_m / kMm},
                 {"element_length_mm", b.element_length_m / kMm},
                 {"incident_gauge_mm", b.incident_gauge_m / kMm},
                 {"transmission_gauge_mm", b.transmission_gauge_m / kMm},
                 {"face_friction", b.face_mu},
                 {"damping", s.shpb.damping},
                 {"equilibrium_tolerance", s.shpb.equilibrium_tolerance},
                 {"stop_drop", b.stop_drop}};
    write_kind_keys(j["bars"], s);
  } else {
    const StaticLoading& l = s.loading;
    j["loading"] = {{"platen_speed_m_per_s", l.platen_speed},
                    {"damping", l.damping},
                    {"stop_drop", l.stop_drop},
                    {"max_strain", l.max_strain},
                    {"record_every", l.record_every}};
    write_kind_keys(j["loading"], s);
  }
  return j;
}

std::vector<InputError> inline_wave_file(json& scene, const FileAccess& files) {
  std::vector<InputError> errors;
  if (!scene.is_object() || !scene.contains("wave") || !scene["wave"].is_object()) return errors;
  json& wave = scene["wave"];
  if (wave.contains("record") && wave["record"].is_string()) {
    // A record is read where the scene runs, so it is not inlined; its path is checked under `files`
    // now, before anything reads it, and kept as the path that was allowed.
    std::string why;
    const auto path = wave_path(wave["record"].get<std::string>(), files, why);
    if (!path) errors.push_back({"/wave/record", why});
    else wave["record"] = *path;
    return errors;
  }
  if (wave.value("shape", json()) != "csv" || wave.contains("samples") || !wave.contains("file") ||
      !wave["file"].is_string())
    return errors;  // parse_scene reports anything malformed
  std::string why;
  const auto path = wave_path(wave["file"].get<std::string>(), files, why);
  if (!path) {
    errors.push_back({"/wave/file", why});
    return errors;
  }
  std::vector<std::array<double, 2>> samples;
  try {
    (void)load_wave_csv(*path, &samples);
  } catch (const std::exception& e) {
    errors.push_back({"/wave/file", e.what()});
    return errors;
  }
  wave["samples"] = samples;
  return errors;
}

}  // namespace shpb::solver
