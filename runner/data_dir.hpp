// runner/data_dir: the file layout of a data folder (the embedded store's files and the worker's
// scratch space). No SQLite here: an HTTP worker keeps its own local DataDir for tmp/ and packings/.
//
// Layout: DATA/shpb.sqlite (the study database), DATA/runs/HASH.h5 (one file per done run),
// DATA/tmp/HASH-TOKEN/ (one folder per attempt, removed after it), DATA/packings/ (the packing cache),
// DATA/exports/ (what `shpb study run` writes).
#pragma once

#include <filesystem>
#include <string>

namespace shpb::runner {

// DATA folder: --data DIR wins, then $SHPB_DATA, then ./data.
std::filesystem::path resolve_data_dir(const std::string& flag_value);

class DataDir {
 public:
  // Creates runs/, tmp/ and packings/ when missing.
  explicit DataDir(std::filesystem::path root);

  const std::filesystem::path& root() const { return root_; }
  std::filesystem::path db_path() const { return root_ / "shpb.sqlite"; }
  std::filesystem::path h5_path(const std::string& hash) const { return root_ / "runs" / (hash + ".h5"); }
  std::filesystem::path tmp_dir() const { return root_ / "tmp"; }
  std::filesystem::path packing_cache() const { return root_ / "packings"; }
  // The SHPB runs' shared starts (made by the solver when first needed; at most 2 GiB, the most
  // recently used kept).
  std::filesystem::path start_folder() const { return root_ / "starts"; }
  std::filesystem::path exports_dir() const { return root_ / "exports"; }

 private:
  std::filesystem::path root_;
};

}  // namespace shpb::runner
