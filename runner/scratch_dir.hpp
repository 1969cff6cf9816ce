// runner/scratch_dir: a private temporary folder (mkdtemp under the system's temporary directory),
// removed with everything in it when the owner goes out of scope, on an exception too. For work files
// nobody keeps: gnuplot scripts and data (figures::Plot, the svg export), a calibration's packings and child runs.
#pragma once

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>

namespace shpb::runner {

class ScratchDir {
 public:
  // `prefix` names the folder ("shpb-figure" -> /tmp/shpb-figure-Ab12Cd); throws when it cannot be made.
  explicit ScratchDir(const std::string& prefix) {
    std::string name = (std::filesystem::temp_directory_path() / (prefix + "-XXXXXX")).string();
    if (!mkdtemp(name.data()))
      throw std::runtime_error("cannot make a temporary folder " + name + ": " + std::strerror(errno));
    path_ = name;
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;

  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace shpb::runner
