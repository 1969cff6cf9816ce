# shpb_solver: the physics library (particles, contact bonds, FE bars, scenes, analysis, HDF5 output).
# No SQLite, HTTP or queue code here.
add_library(shpb_solver STATIC
  version.cpp
  neighbor.cpp
  walls.cpp
  world.cpp
  timestep.cpp
  packing.cpp
  h5_file.cpp
  shpb_coupling.cpp
  scene.cpp
  scene_json.cpp
  scene_run.cpp
  run_output.cpp
  run_scene.cpp
  bar.cpp
  wave.cpp
  analysis.cpp
)
target_include_directories(shpb_solver PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(shpb_solver PRIVATE SHPB_SOLVER_VERSION="${SHPB_SOLVER_VERSION}")
target_link_libraries(shpb_solver PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE HDF5::HDF5)
