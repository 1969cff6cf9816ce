# shpb_solver: the physics library. Layers (each includes only the ones before it): errors.hpp;
# dem/ + laws/ (the engine and the contact-law room); bars/; scenes/; records/; io/; run_scene (the entry
# points). No SQLite, HTTP or queue code here.
add_library(shpb_solver STATIC
  version.cpp
  dem/neighbor.cpp
  dem/walls.cpp
  dem/world.cpp
  dem/task_pool.cpp
  dem/bond_kernel.cpp
  dem/particle_kernel.cpp
  laws/law_table.cpp
  dem/timestep.cpp
  dem/packing.cpp
  io/h5_file.cpp
  bars/shpb_coupling.cpp
  scenes/scene.cpp
  scenes/scene_kinds.cpp
  scenes/platen_rig.cpp
  scenes/bar_rig.cpp
  scenes/shared_start.cpp
  scenes/kinds/static_ucs.cpp
  scenes/kinds/static_brazilian.cpp
  scenes/kinds/shpb_brazilian.cpp
  scenes/kinds/shpb_compression.cpp
  io/scene_json.cpp
  scenes/scene_run.cpp
  io/run_output.cpp
  io/packing_file.cpp
  run_scene.cpp
  calibrate.cpp
  calibrate_start.cpp
  calibrate_search.cpp
  bars/bar.cpp
  bars/wave.cpp
  scenes/analysis.cpp
  records/record_reader.cpp
  records/lab_record.cpp
  records/two_gauge.cpp
  records/dispersion.cpp
  records/record_analysis.cpp
  records/record_scene.cpp
)
# calibrate_search.cpp: NLopt for the derivative-free calibration search.
find_package(NLopt REQUIRED)
target_include_directories(shpb_solver PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(shpb_solver PRIVATE SHPB_SOLVER_VERSION="${SHPB_SOLVER_VERSION}")
target_link_libraries(shpb_solver PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE HDF5::HDF5 NLopt::nlopt)
# `#pragma omp simd` in the bond and particle kernels: vectorisation hints only, no OpenMP runtime; no errno
# from sqrt (nothing reads it), which would otherwise keep the loop scalar.
set_source_files_properties(dem/bond_kernel.cpp dem/particle_kernel.cpp laws/law_table.cpp PROPERTIES COMPILE_OPTIONS "-fopenmp-simd;-fno-math-errno")
# Threads inside one run: the solver's own task pool (dem/task_pool.hpp) on std::thread.
if(SHPB_THREADS)
  find_package(Threads REQUIRED)
  target_link_libraries(shpb_solver PUBLIC Threads::Threads)
  target_compile_definitions(shpb_solver PUBLIC SHPB_THREADS=1)
endif()
