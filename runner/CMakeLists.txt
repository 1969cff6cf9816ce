# shpb_runner: studies, the SQLite queue, workers and aggregation. It never calls the solver: the
# physics comes in as SceneOps function objects (runner/scene_ops.hpp), so this library and its tests
# build without the solver's implementation.
add_library(shpb_runner STATIC
  sqlite_db.cpp
  run_hash.cpp
  study.cpp
  store.cpp
  worker.cpp
  pool.cpp
  aggregate.cpp
)
target_include_directories(shpb_runner PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shpb_runner PUBLIC SQLite::SQLite3 nlohmann_json::nlohmann_json Threads::Threads)
