// runner/figures/run_data: see run_data.hpp. HDF5's own error printing is switched off; every failure
// is a runtime_error naming the file.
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
  if (it == series.end()) throw std::runtime_error(h5_path.string() + " has no dataset " + name);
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

std::optional<std::string> string_attr(hid_t file, const char* name) {
  if (H5Aexists(file, name) <= 0) return std::nullopt;
  Id a{H5Aopen(file, name, H5P_DEFAULT), H5Aclose};
  Id type{H5Aget_type(a.id), H5Tclose};
  if (H5Tget_class(type.id) != H5T_STRING || H5Tis_variable_str(type.id) > 0) return std::nullopt;
  std::string value(H5Tget_size(type.id), '\0');
  if (H5Aread(a.id, type.id, value.data()) < 0) return std::nullopt;
  value.resize(value.find('\0') == std::string::npos ? value.size() : value.find('\0'));
  return value;
}

std::optional<double> number_attr(hid_t file, const char* name) {
  if (H5Aexists(file, name) <= 0) return std::nullopt;
  Id a{H5Aopen(file, name, H5P_DEFAULT), H5Aclose};
  Id type{H5Aget_type(a.id), H5Tclose};
  if (H5Tget_class(type.id) != H5T_FLOAT && H5Tget_class(type.id) != H5T_INTEGER) return std::nullopt;
  double value = 0.0;
  if (H5Aread(a.id, H5T_NATIVE_DOUBLE, &value) < 0) return std::nullopt;
  return value;
}

std::string number_text(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

// The 1D dataset, or the flattened 2D one; (rows, cols).
std::vector<double> read_dataset(hid_t file, const std::string& name, size_t* cols = nullptr) {
  Id set{H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose};
  if (set.id < 0) return {};
  Id space{H5Dget_space(set.id), H5Sclose};
  hsize_t dims[2] = {0, 1};
  const int rank = H5Sget_simple_extent_ndims(space.id);
  if (rank < 1 || rank > 2) return {};
  H5Sget_simple_extent_dims(space.id, dims, nullptr);
  std::vector<double> v(static_cast<size_t>(dims[0] * (rank == 2 ? dims[1] : 1)));
  if (cols) *cols = rank == 2 ? static_cast<size_t>(dims[1]) : 1;
  if (!v.empty() && H5Dread(set.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
    throw std::runtime_error("cannot read dataset " + name);
  return v;
}

bool link_exists(hid_t file, const std::string& path) {
  // Each component must exist before the next is asked (H5Lexists on a missing parent is an error).
  size_t pos = 0;
  while ((pos = path.find('/', pos + 1)) != std::string::npos)
    if (H5Lexists(file, path.substr(0, pos).c_str(), H5P_DEFAULT) <= 0) return false;
  return H5Lexists(file, path.c_str(), H5P_DEFAULT) > 0;
}

}  // namespace

RunData read_run(const fs::path& path) {
  RunData d;
  d.h5_path = fs::is_directory(path) ? path / "run.h5" : path;
  if (!fs::exists(d.h5_path)) throw std::runtime_error(d.h5_path.string() + ": no such file");
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (H5Fis_hdf5(d.h5_path.c_str()) <= 0) throw std::runtime_error(d.h5_path.string() + " is not an HDF5 file");
  Id file{H5Fopen(d.h5_path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  if (file.id < 0) throw std::runtime_error("cannot open " + d.h5_path.string());

  const auto type = string_attr(file.id, layout::kSceneTypeAttr);
  if (!type) throw std::runtime_error(d.h5_path.string() + " has no scene_type attribute: not a run.h5 of shpb");
  const auto version = number_attr(file.id, layout::kLayoutVersionAttr);
  if (!version || *version != layout::kLayoutVersion)
    throw std::runtime_error(d.h5_path.string() + ": run.h5 layout_version " +
                             (version ? number_text(*version) : std::string("(none)")) + ", expected " +
                             number_text(layout::kLayoutVersion) + " (written by another solver version)");
  d.scene_type = *type;
  if (const auto s = string_attr(file.id, layout::kSceneAttr)) d.scene = json::parse(*s, nullptr, false);
  if (const auto r = string_attr(file.id, layout::kResultAttr)) {
    d.result = json::parse(*r, nullptr, false);
  } else if (const fs::path beside = d.h5_path.parent_path() / "result.json"; fs::exists(beside)) {
    d.result = json::parse(std::ifstream(beside), nullptr, false);  // older files: the result beside run.h5
  }
  if (d.result.is_discarded()) d.result = json::object();
  if (d.scene.is_discarded() || d.scene.is_null()) d.scene = d.result.value("scene", json::object());

  for (const char* n : layout::kSeries)
    if (link_exists(file.id, n)) d.series[n] = read_dataset(file.id, n);
  if (link_exists(file.id, layout::kCracksPosition)) {
    size_t cols = 0;
    const std::vector<double> p = read_dataset(file.id, layout::kCracksPosition, &cols);
    if (cols != 3 && !p.empty()) throw std::runtime_error(d.h5_path.string() + ": /cracks/position is not M x 3");
    const auto& t = d.series[layout::kCracksTime];
    const auto& m = d.series[layout::kCracksMode];
    for (size_t i = 0; i < p.size() / 3 && i < t.size() && i < m.size(); ++i) {
      d.cracks.time.push_back(t[i]);
      d.cracks.position.push_back({p[3 * i], p[3 * i + 1], p[3 * i + 2]});
      d.cracks.mode.push_back(static_cast<int>(std::lround(m[i])));
    }
  }
  return d;
}

}  // namespace shpb::runner::figures
