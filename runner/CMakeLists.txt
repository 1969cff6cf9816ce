# shpb_runner: studies, the SQLite queue and its HTTP client (http_queue.cpp, for remote workers),
# workers and the DIF table's exports. It never calls the solver: the physics comes in as SceneOps
# function objects (runner/scene_ops.hpp), so this library and its tests build without the solver's
# implementation.
add_library(shpb_runner STATIC
  sqlite_db.cpp
  run_hash.cpp
  study.cpp
  data_dir.cpp
  result_schema.cpp
  store_schema.cpp
  sqlite_queue.cpp
  catalog.cpp
  reports.cpp
  store.cpp
  worker.cpp
  http_queue.cpp
  pool.cpp
  table.cpp
  table_writer.cpp
  export_csv.cpp
  export_markdown.cpp
  export_latex.cpp
  export_json.cpp
  export_svg.cpp
  fit_spec.cpp
  fit_search.cpp
  fit_report.cpp
)
target_include_directories(shpb_runner PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shpb_runner PUBLIC SQLite::SQLite3 PkgConfig::HTTPLIB nlohmann_json::nlohmann_json Threads::Threads)
# fit_search.cpp: NLopt for the multi-parameter search, Eigen for its covariance.
find_package(NLopt REQUIRED)
target_link_libraries(shpb_runner PRIVATE NLopt::nlopt Eigen3::Eigen)
add_subdirectory(figures)
