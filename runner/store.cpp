// runner/store: see store.hpp.
#include "runner/store.hpp"

#include "runner/store_schema.hpp"

namespace shpb::runner {

Store::Store(const std::filesystem::path& data_dir, const ResultSchema& results)
    : files_(data_dir),
      db_(open_store_db(files_.db_path())),
      queue_(*db_, files_, results),
      catalog_(*db_),
      reports_(*db_, results) {}

}  // namespace shpb::runner
