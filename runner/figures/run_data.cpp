// runner/figures/run_data: see run_data.hpp. HDF5's own error printing is switched off; every failure
// is a runtime_error naming the file. Every bound is checked on the dataset's header (its type, shape and
// the bytes the file stores for it) before anything is allocated or read.
#include "runner/figures/run_data.hpp"

#include <hdf5.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "solver/io/run_layout.hpp"

namespace shpb::runner::figures {

namespace fs = std::filesystem;
namespace layout = solver::run_layout;
using nlohmann::json;

const std::vector<double>& RunData::at(const std::string& name) const {
  const auto it = series.find(name);
  if (it == series.end()) throw RunFileError(shown + " has no dataset " + name);
  return it->second;
}

std::optional<double> RunData::number(const std::string& key) const {
  if (!result.contains(key) || !result[key].is_number()) return std::nullopt;
  const double v = result[key].get<double>();
  return std::isfinite(v) ? std::optional<double>(v) : std::nullopt;
}

namespace {

struct Id {  // closes an HDF5 handle
  hid_t id;
  herr_t (*close)(hid_t);
  ~Id() {
    if (id >= 0) close(id);
  }
};

// Datasets of one group: all present ones have the same number of rows; `required` must be there when
// any is (the first is the one the figures test for).
struct Group {
  std::vector<const char*> names;
  size_t required;  // the first `required` names
};

const std::vector<Group>& groups() {
  namespace L = layout;
  static const std::vector<Group> g = {
      {{L::kGaugesTime, L::kGaugesIncidentStrain, L::kGaugesTransmissionStrain, L::kGaugesFaceAForce,
        L::kGaugesFaceBForce},
       3},
      {{L::kWavesIncidentTime, L::kWavesIncidentStrain}, 2},
      {{L::kWavesReflectedTime, L::kWavesReflectedStrain}, 2},
      {{L::kWavesTransmittedTime, L::kWavesTransmittedStrain}, 2},
      {{L::kFaceATime, L::kFaceAForce}, 2},
      {{L::kFaceBTime, L::kFaceBForce}, 2},
      {{L::kSpecimenTime, L::kSpecimenStress}, 2},
      {{L::kCurveStrain, L::kCurveStress, L::kCurveTime, L::kCurveDisplacement, L::kCurveForce, L::kCurveLateralStrain},
       2},
      {{L::kCracksTime, L::kCracksMode, L::kCracksPosition}, 3},
  };
  return g;
}

std::string number_text(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

struct Reader {
  hid_t file;
  const std::string& shown;
  hsize_t file_bytes;

  [[noreturn]] void fail(const std::string& what) const { throw RunFileError(shown + ": " + what); }

  std::optional<std::string> string_attr(const char* name) const {
    if (H5Aexists(file, name) <= 0) return std::nullopt;
    Id a{H5Aopen(file, name, H5P_DEFAULT), H5Aclose};
    Id type{H5Aget_type(a.id), H5Tclose};
    Id space{H5Aget_space(a.id), H5Sclose};
    if (H5Tget_class(type.id) != H5T_STRING || H5Tis_variable_str(type.id) > 0 ||
        H5Sget_simple_extent_npoints(space.id) != 1)
      fail(std::string("attribute ") + name +
           " is not a fixed-length string (expected one, as layout version 1 writes)");
    const size_t size = H5Tget_size(type.id);
    if (size > kMaxAttributeBytes)
      fail(std::string("attribute ") + name + " is " + std::to_string(size) + " bytes (at most " +
           std::to_string(kMaxAttributeBytes) + ")");
    std::string value(size, '\0');
    if (H5Aread(a.id, type.id, value.data()) < 0) fail(std::string("cannot read attribute ") + name);
    value.resize(value.find('\0') == std::string::npos ? value.size() : value.find('\0'));
    return value;
  }

  std::optional<double> number_attr(const char* name) const {
    if (H5Aexists(file, name) <= 0) return std::nullopt;
    Id a{H5Aopen(file, name, H5P_DEFAULT), H5Aclose};
    Id type{H5Aget_type(a.id), H5Tclose};
    Id space{H5Aget_space(a.id), H5Sclose};
    if ((H5Tget_class(type.id) != H5T_FLOAT && H5Tget_class(type.id) != H5T_INTEGER) ||
        H5Sget_simple_extent_npoints(space.id) != 1)
      return std::nullopt;
    double value = 0.0;
    if (H5Aread(a.id, H5T_NATIVE_DOUBLE, &value) < 0) return std::nullopt;
    return value;
  }

  bool link_exists(const std::string& path) const {
    // Each component must exist before the next is asked (H5Lexists on a missing parent is an error).
    size_t pos = 0;
    while ((pos = path.find('/', pos + 1)) != std::string::npos)
      if (H5Lexists(file, path.substr(0, pos).c_str(), H5P_DEFAULT) <= 0) return false;
    return H5Lexists(file, path.c_str(), H5P_DEFAULT) > 0;
  }

  // The rows of a dataset as its header declares them, after every check that needs no data.
  struct Shape {
    size_t rows = 0, cols = 1;
  };
  Shape shape(hid_t set, const std::string& name) const {
    Id type{H5Dget_type(set), H5Tclose};
    if (H5Tget_class(type.id) != H5T_FLOAT || H5Tget_size(type.id) != 8)
      fail("dataset " + name + " is not of 64-bit floats (expected them, as layout version 1 writes)");
    Id space{H5Dget_space(set), H5Sclose};
    const int rank = H5Sget_simple_extent_ndims(space.id);
    const bool matrix = name == layout::kCracksPosition;
    if (rank != (matrix ? 2 : 1))
      fail("dataset " + name + " has rank " + std::to_string(rank) + " (expected " + (matrix ? "2: M x 3" : "1") + ")");
    hsize_t dims[2] = {0, 1};
    H5Sget_simple_extent_dims(space.id, dims, nullptr);
    if (matrix && dims[1] != 3) fail("dataset " + name + " is not M x 3 (" + std::to_string(dims[1]) + " columns)");
    if (dims[0] > kMaxSamples)
      fail("dataset " + name + " declares " + std::to_string(dims[0]) + " rows (at most " +
           std::to_string(kMaxSamples) + ")");
    const hsize_t bytes = dims[0] * dims[1] * 8;
    // Layout version 1 stores each dataset contiguous and whole: what the header declares is in the file.
    if (H5Dget_storage_size(set) < bytes || bytes > file_bytes)
      fail("dataset " + name + " declares " + std::to_string(dims[0] * dims[1]) + " values but the file stores " +
           std::to_string(H5Dget_storage_size(set) / 8) + " of them");
    return {static_cast<size_t>(dims[0]), static_cast<size_t>(dims[1])};
  }

  std::vector<double> read(hid_t set, const std::string& name, const Shape& s) const {
    std::vector<double> v(s.rows * s.cols);
    if (!v.empty() && H5Dread(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
      fail("cannot read dataset " + name);
    for (size_t i = 0; i < v.size(); ++i)
      if (!std::isfinite(v[i]))
        fail("dataset " + name + " value " + std::to_string(i) + " is " + (std::isnan(v[i]) ? "NaN" : "infinite") +
             " (expected finite numbers)");
    return v;
  }
};

json parse_attr(const Reader& r, const std::string& text, const char* name) {
  json j = json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) r.fail(std::string("attribute ") + name + " is not a JSON object");
  return j;
}

// The result's fields that the figures read, each of its type when present.
void check_result(const Reader& r, const json& result) {
  for (const char* key :
       {"tau_prime_us", "peak_time_us", "dynamic_strength_MPa", "equilibrium_error", "E_GPa", "nu", "peak_stress_MPa"})
    if (result.contains(key) && !result[key].is_number() && !result[key].is_null())
      r.fail(std::string("result field ") + key + " is " + result[key].dump().substr(0, 40) + " (expected a number)");
  for (const char* key : {"bonds_broken_tension", "bonds_broken_shear"})
    if (result.contains(key) && !result[key].is_number_unsigned())
      r.fail(std::string("result field ") + key + " is " + result[key].dump().substr(0, 40) +
             " (expected a count: an integer >= 0)");
  if (result.contains("equilibrium_ok") && !result["equilibrium_ok"].is_boolean() &&
      !result["equilibrium_ok"].is_null())
    r.fail("result field equilibrium_ok is " + result["equilibrium_ok"].dump().substr(0, 40) +
           " (expected true or false)");
  if (result.contains("fit_window_us")) {
    const json& w = result["fit_window_us"];
    if (!w.is_null() && !(w.is_array() && w.size() == 2 && w[0].is_number() && w[1].is_number()))
      r.fail("result field fit_window_us is " + w.dump().substr(0, 40) + " (expected [from, to] in us)");
  }
}

}  // namespace

RunData read_run(const fs::path& path, const std::string& shown_as) {
  RunData d;
  d.h5_path = fs::is_directory(path) ? path / "run.h5" : path;
  d.shown = shown_as.empty() ? d.h5_path.string() : shown_as;
  if (!fs::exists(d.h5_path)) throw RunFileError(d.shown + ": no such file");
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (!fs::is_regular_file(d.h5_path) || H5Fis_hdf5(d.h5_path.c_str()) <= 0)
    throw RunFileError(d.shown + " is not an HDF5 file");
  Id file{H5Fopen(d.h5_path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  if (file.id < 0) throw RunFileError("cannot open " + d.shown);
  hsize_t file_bytes = 0;
  H5Fget_filesize(file.id, &file_bytes);
  const Reader reader{file.id, d.shown, file_bytes};

  const auto type = reader.string_attr(layout::kSceneTypeAttr);
  if (!type) throw RunFileError(d.shown + " has no scene_type attribute: not a run.h5 of shpb");
  const auto version = reader.number_attr(layout::kLayoutVersionAttr);
  if (!version || *version != layout::kLayoutVersion)
    reader.fail("run.h5 layout_version " + (version ? number_text(*version) : std::string("(none)")) + ", expected " +
                number_text(layout::kLayoutVersion) + " (written by another solver version)");
  d.scene_type = *type;
  if (const auto s = reader.string_attr(layout::kSceneAttr)) d.scene = parse_attr(reader, *s, "scene");
  if (const auto r = reader.string_attr(layout::kResultAttr)) {
    d.result = parse_attr(reader, *r, "result");
  } else if (const fs::path beside = d.h5_path.parent_path() / "result.json"; fs::is_regular_file(beside)) {
    // Older files: the result beside run.h5 (read bounded, as the attributes are).
    std::error_code ec;
    const auto size = fs::file_size(beside, ec);
    std::string text(ec || size > kMaxAttributeBytes ? 0 : static_cast<size_t>(size) + 1, '\0');
    std::ifstream in(beside, std::ios::binary);
    in.read(text.data(), static_cast<std::streamsize>(text.size()));
    text.resize(static_cast<size_t>(in.gcount()));
    if (text.size() > kMaxAttributeBytes || text.size() > size) text.clear();
    d.result = json::parse(text, nullptr, false);
    if (d.result.is_discarded() || !d.result.is_object()) d.result = json::object();
  }
  if (!d.result.is_object()) d.result = json::object();
  if (!d.scene.is_object())
    d.scene = d.result.contains("scene") && d.result["scene"].is_object() ? d.result["scene"] : json::object();
  check_result(reader, d.result);

  // Every header first: nothing is allocated before the whole file passed its bounds.
  struct Pending {
    std::string name;
    Reader::Shape shape;
  };
  std::vector<Pending> pending;
  size_t total = 0;
  for (const Group& g : groups()) {
    std::optional<size_t> rows;
    std::string first;
    for (size_t i = 0; i < g.names.size(); ++i) {
      const std::string n = g.names[i];
      if (!reader.link_exists(n)) {
        if (i < g.required && rows) reader.fail(first + " is there but " + n + " is not");
        continue;
      }
      if (i > 0 && i < g.required && !rows) reader.fail(n + " is there but " + std::string(g.names[0]) + " is not");
      Id set{H5Dopen2(file.id, n.c_str(), H5P_DEFAULT), H5Dclose};
      if (set.id < 0) reader.fail(n + " is not a dataset");
      const Reader::Shape s = reader.shape(set.id, n);
      if (rows && s.rows != *rows)
        reader.fail("dataset " + n + " has " + std::to_string(s.rows) + " rows but " + first + " has " +
                    std::to_string(*rows) + " (expected the same)");
      if (!rows) rows = s.rows, first = n;
      total += s.rows * s.cols;
      pending.push_back({n, s});
    }
  }
  if (total > kMaxTotalSamples)
    reader.fail("its datasets hold " + std::to_string(total) + " values together (at most " +
                std::to_string(kMaxTotalSamples) + ")");
  const json& bt = d.result.contains("bonds_broken_tension") ? d.result["bonds_broken_tension"] : json();
  const json& bs = d.result.contains("bonds_broken_shear") ? d.result["bonds_broken_shear"] : json();
  for (const auto& p : pending)
    if (p.name == layout::kCracksTime && bt.is_number_unsigned() && bs.is_number_unsigned() &&
        p.shape.rows > bt.get<std::uint64_t>() + bs.get<std::uint64_t>())
      reader.fail("/cracks holds " + std::to_string(p.shape.rows) + " break events but the result declares " +
                  std::to_string(bt.get<std::uint64_t>() + bs.get<std::uint64_t>()) + " broken bonds");

  std::vector<double> position;
  for (const auto& p : pending) {
    Id set{H5Dopen2(file.id, p.name.c_str(), H5P_DEFAULT), H5Dclose};
    std::vector<double> v = reader.read(set.id, p.name, p.shape);
    if (p.name == layout::kCracksPosition) {
      position = std::move(v);
      continue;
    }
    if (p.name == layout::kCracksMode)
      for (size_t i = 0; i < v.size(); ++i)
        if (v[i] != 1 && v[i] != 2)
          reader.fail("dataset /cracks/mode value " + std::to_string(i) + " is " + std::to_string(v[i]) +
                      " (expected 1 tension or 2 shear)");
    d.series[p.name] = std::move(v);
  }
  if (d.series.count(layout::kCracksTime)) {
    const auto& t = d.series[layout::kCracksTime];
    const auto& m = d.series[layout::kCracksMode];
    for (size_t i = 0; i < t.size(); ++i) {
      d.cracks.time.push_back(t[i]);
      d.cracks.position.push_back({position[3 * i], position[3 * i + 1], position[3 * i + 2]});
      d.cracks.mode.push_back(static_cast<int>(m[i]));
    }
  }
  return d;
}

}  // namespace shpb::runner::figures
