# shpb_api: the command line (CLI11) and the HTTP server; `shpb` is its thin executable.
# cli_flags.cpp: the parse and the flag helpers; cli.cpp: the command tree; the subcommands' flags and
# bodies: cli_solver.cpp (pack, run, scene defaults), cli_calibrate.cpp, cli_convergence.cpp, cli_bench.cpp, service_cli.cpp.
# solver_ops.cpp (the real solver behind runner::SceneOps) goes into the executable only, so the
# service tests link shpb_api with a fake solver.
find_package(CLI11 2 REQUIRED)
# The web page's files (api/web/), embedded at configure time: `shpb serve` needs nothing beside it.
include(${PROJECT_SOURCE_DIR}/runner/embed_files.cmake)
shpb_embed_files(${CMAKE_CURRENT_BINARY_DIR}/web_files.cpp shpb::api web_file
  ${CMAKE_CURRENT_SOURCE_DIR}/web/index.html ${CMAKE_CURRENT_SOURCE_DIR}/web/app.js ${CMAKE_CURRENT_SOURCE_DIR}/web/style.css)

add_library(shpb_api STATIC
  cli.cpp
  cli_flags.cpp
  cli_solver.cpp
  cli_calibrate.cpp
  cli_convergence.cpp
  cli_bench.cpp
  service_cli.cpp
  cli_figures.cpp
  handlers.cpp
  queue_handlers.cpp
  queue_routes.cpp
  routes.cpp
  study_actions.cpp
  web_handlers.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/web_files.cpp
  server.cpp
  cli_slurm.cpp
  cli_record.cpp
  cli_fit.cpp
)
target_include_directories(shpb_api PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shpb_api PUBLIC shpb_figures shpb_runner shpb_solver CLI11::CLI11 PkgConfig::HTTPLIB nlohmann_json::nlohmann_json)

add_executable(shpb shpb_main.cpp solver_ops.cpp)
target_link_libraries(shpb PRIVATE shpb_api)
