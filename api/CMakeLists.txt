# shpb_api: the command-line front end and the HTTP server; `shpb` is its thin executable.
# solver_ops.cpp (the real solver behind runner::SceneOps) goes into the executable only, so the
# service tests link shpb_api with a fake solver.
set(SHPB_API_SOURCES
  cli.cpp
  service_cli.cpp
  handlers.cpp
  server.cpp
)
list(APPEND SHPB_API_SOURCES cli_solver.cpp cli_convergence.cpp cli_bench.cpp)
add_library(shpb_api STATIC ${SHPB_API_SOURCES})
target_include_directories(shpb_api PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shpb_api PUBLIC shpb_runner shpb_solver PkgConfig::HTTPLIB nlohmann_json::nlohmann_json)

add_executable(shpb shpb_main.cpp solver_ops.cpp)
target_link_libraries(shpb PRIVATE shpb_api)
