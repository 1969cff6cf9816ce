// HDF5 C API wrapper (see h5_file.hpp).
#include "solver/io/h5_file.hpp"

#include <hdf5.h>

#include <stdexcept>

namespace shpb::solver::h5 {

namespace {

struct Handle {  // closes an HDF5 id with its own close function
  hid_t id;
  herr_t (*close)(hid_t);
  ~Handle() {
    if (id >= 0) close(id);
  }
};

void quiet() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error("HDF5 " + path + ": " + what);
}

}  // namespace

File File::create(const std::string& path) {
  quiet();
  const hid_t id = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  if (id < 0) fail(path, "cannot create the file");
  return File(id, path);
}

File File::open_read(const std::string& path) {
  quiet();
  const hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (id < 0) fail(path, "cannot open the file");
  return File(id, path);
}

File::~File() {
  if (id_ >= 0) H5Fclose(static_cast<hid_t>(id_));
}

File::File(File&& other) noexcept : id_(other.id_), path_(std::move(other.path_)) { other.id_ = -1; }

void File::group(const std::string& name) {
  Handle lcpl{H5Pcreate(H5P_LINK_CREATE), H5Pclose};
  H5Pset_create_intermediate_group(lcpl.id, 1);
  Handle g{H5Gcreate2(static_cast<hid_t>(id_), name.c_str(), lcpl.id, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
  if (g.id < 0) fail(path_, "cannot create group " + name);
}

void File::write(const std::string& name, const std::vector<double>& data, std::size_t cols) {
  const hsize_t dims[2] = {cols > 0 ? data.size() / cols : 0, cols};
  Handle space{H5Screate_simple(cols == 1 ? 1 : 2, dims, nullptr), H5Sclose};
  Handle lcpl{H5Pcreate(H5P_LINK_CREATE), H5Pclose};
  H5Pset_create_intermediate_group(lcpl.id, 1);
  Handle set{
      H5Dcreate2(static_cast<hid_t>(id_), name.c_str(), H5T_IEEE_F64LE, space.id, lcpl.id, H5P_DEFAULT, H5P_DEFAULT),
      H5Dclose};
  if (set.id < 0) fail(path_, "cannot create dataset " + name);
  if (!data.empty() && H5Dwrite(set.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0)
    fail(path_, "cannot write dataset " + name);
}

std::vector<double> File::read(const std::string& name) const {
  Handle set{H5Dopen2(static_cast<hid_t>(id_), name.c_str(), H5P_DEFAULT), H5Dclose};
  if (set.id < 0) fail(path_, "no dataset " + name);
  Handle space{H5Dget_space(set.id), H5Sclose};
  const hssize_t n = H5Sget_simple_extent_npoints(space.id);
  std::vector<double> data(static_cast<std::size_t>(n));
  if (n > 0 && H5Dread(set.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0)
    fail(path_, "cannot read dataset " + name);
  return data;
}

void File::attr(const std::string& object, const std::string& name, const std::string& value) {
  Handle type{H5Tcopy(H5T_C_S1), H5Tclose};
  H5Tset_size(type.id, value.size() + 1);
  Handle space{H5Screate(H5S_SCALAR), H5Sclose};
  Handle a{H5Acreate_by_name(static_cast<hid_t>(id_), object.c_str(), name.c_str(), type.id, space.id, H5P_DEFAULT,
                             H5P_DEFAULT, H5P_DEFAULT),
           H5Aclose};
  if (a.id < 0 || H5Awrite(a.id, type.id, value.c_str()) < 0)
    fail(path_, "cannot write attribute " + object + "@" + name);
}

void File::attr(const std::string& object, const std::string& name, double value) {
  Handle space{H5Screate(H5S_SCALAR), H5Sclose};
  Handle a{H5Acreate_by_name(static_cast<hid_t>(id_), object.c_str(), name.c_str(), H5T_IEEE_F64LE, space.id,
                             H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
           H5Aclose};
  if (a.id < 0 || H5Awrite(a.id, H5T_NATIVE_DOUBLE, &value) < 0)
    fail(path_, "cannot write attribute " + object + "@" + name);
}

std::string File::attr_string(const std::string& object, const std::string& name) const {
  Handle a{H5Aopen_by_name(static_cast<hid_t>(id_), object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
  if (a.id < 0) fail(path_, "no attribute " + object + "@" + name);
  Handle type{H5Aget_type(a.id), H5Tclose};
  std::string value(H5Tget_size(type.id), '\0');
  if (H5Aread(a.id, type.id, value.data()) < 0) fail(path_, "cannot read attribute " + name);
  while (!value.empty() && value.back() == '\0') value.pop_back();
  return value;
}

double File::attr_double(const std::string& object, const std::string& name) const {
  Handle a{H5Aopen_by_name(static_cast<hid_t>(id_), object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
  double value = 0.0;
  if (a.id < 0 || H5Aread(a.id, H5T_NATIVE_DOUBLE, &value) < 0) fail(path_, "no attribute " + object + "@" + name);
  return value;
}

}  // namespace shpb::solver::h5
