// A small RAII layer over the HDF5 C API for the solver's outputs: create/open a file, make groups,
// write and read double datasets (1D or N x 3) and string/number attributes. Errors throw
// std::runtime_error naming the file and the object. HDF5's own error printing is switched off.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace shpb::solver::h5 {

class File {
 public:
  static File create(const std::string& path);  // truncates
  static File open_read(const std::string& path);
  ~File();
  File(File&& other) noexcept;
  File& operator=(File&&) = delete;
  File(const File&) = delete;

  void group(const std::string& name);  // creates intermediate groups too
  // Dataset of `rows` x `cols` doubles (cols = 1 writes a 1D dataset).
  void write(const std::string& name, const std::vector<double>& data, std::size_t cols = 1);
  std::vector<double> read(const std::string& name) const;
  void attr(const std::string& object, const std::string& name, const std::string& value);
  void attr(const std::string& object, const std::string& name, double value);
  std::string attr_string(const std::string& object, const std::string& name) const;
  double attr_double(const std::string& object, const std::string& name) const;

 private:
  File(std::int64_t id, std::string path) : id_(id), path_(std::move(path)) {}
  std::int64_t id_;
  std::string path_;
};

}  // namespace shpb::solver::h5
