# GoogleTest suites. shpb_add_test(NAME SOURCES ... LIBS ... [LABELS ...])
include(GoogleTest)
function(shpb_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE SHPB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${T_LABELS}")
endfunction()

# --- solver core ---
shpb_add_test(test_neighbor SOURCES test_neighbor.cpp LIBS shpb_solver)
shpb_add_test(test_world SOURCES test_world.cpp LIBS shpb_solver)
shpb_add_test(test_law_table SOURCES test_law_table.cpp LIBS shpb_solver)
# It includes the contact loop's templates (law_style.hpp): the solver's flags for them, so that its
# instantiations are the ones the solver's law_table.cpp makes.
set_source_files_properties(test_law_table.cpp PROPERTIES COMPILE_OPTIONS "-fopenmp-simd;-fno-math-errno")
shpb_add_test(test_packing SOURCES test_packing.cpp LIBS shpb_solver)
if(SHPB_BUILD_BENCHMARKS)
  # Google Benchmark cases (benchmarks, not tests): World::step on a small and a medium specimen.
  find_package(benchmark REQUIRED)
  add_executable(bench_contacts bench/bench_contacts.cpp)
  target_link_libraries(bench_contacts PRIVATE shpb_solver benchmark::benchmark)
endif()
shpb_add_test(test_contact_law SOURCES test_contact_law.cpp LIBS shpb_solver)
shpb_add_test(test_filtered_bond SOURCES test_filtered_bond.cpp LIBS shpb_solver)
shpb_add_test(test_scene SOURCES test_scene.cpp LIBS shpb_solver)
shpb_add_test(test_shared_start SOURCES test_shared_start.cpp LIBS shpb_solver)
shpb_add_test(test_stability SOURCES test_stability.cpp LIBS shpb_solver LABELS stability)

# --- bars, waves, analysis ---
shpb_add_test(test_bar SOURCES test_bar.cpp LIBS shpb_solver)
shpb_add_test(test_wave SOURCES test_wave.cpp LIBS shpb_solver)
shpb_add_test(test_analysis SOURCES test_analysis.cpp LIBS shpb_solver)
# Lab records: import, analysis, record-driven runs, two-gauge separation, Pochhammer-Chree dispersion.
shpb_add_test(test_records SOURCES test_records.cpp LIBS shpb_api shpb_fake_ops LABELS records)
shpb_add_test(test_records_signal SOURCES test_records_signal.cpp LIBS shpb_solver LABELS records)

# --- runner and api ---
# The service tests run over a fake solver (fake_scene_ops.cpp); shpb_fake is the `shpb` command line
# built with it, started as real worker / coordinator processes by test_service_processes.
add_library(shpb_fake_ops STATIC fake_scene_ops.cpp synthetic_run_h5.cpp)
target_include_directories(shpb_fake_ops PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shpb_fake_ops PUBLIC nlohmann_json::nlohmann_json shpb_runner PRIVATE HDF5::HDF5)
add_executable(shpb_fake fake_shpb_main.cpp)
target_link_libraries(shpb_fake PRIVATE shpb_api shpb_fake_ops)
shpb_add_test(test_runner_study SOURCES test_runner_study.cpp LIBS shpb_runner shpb_fake_ops LABELS service)
shpb_add_test(test_runner_store SOURCES test_runner_store.cpp LIBS shpb_runner shpb_fake_ops LABELS service)
shpb_add_test(test_runner_export SOURCES test_runner_export.cpp LIBS shpb_runner shpb_fake_ops LABELS service)
shpb_add_test(test_runner_pool SOURCES test_runner_pool.cpp LIBS shpb_runner LABELS service)
shpb_add_test(test_perf_static SOURCES test_perf_static.cpp LIBS shpb_solver)
shpb_add_test(test_perf_queue SOURCES test_perf_queue.cpp LIBS shpb_runner shpb_fake_ops LABELS service)
shpb_add_test(test_runner_worker SOURCES test_runner_worker.cpp LIBS shpb_runner shpb_fake_ops LABELS service)
shpb_add_test(test_api_handlers SOURCES test_api_handlers.cpp LIBS shpb_api shpb_fake_ops LABELS service)
shpb_add_test(test_queue_handlers SOURCES test_queue_handlers.cpp LIBS shpb_api shpb_fake_ops LABELS service)
# The route table walked: 405 and Allow on every pattern.
shpb_add_test(test_routes SOURCES test_routes.cpp LIBS shpb_api shpb_fake_ops LABELS service)
# The command line in-process (flags, errors, --help) over the fake solver.
shpb_add_test(test_cli SOURCES test_cli.cpp LIBS shpb_api shpb_fake_ops LABELS cli)
# Inputs from outside (docs/scenes.md, "Input limits and trust"): the solver and planner side, then the CLI
# and `shpb serve` side with the real solver behind SceneOps.
shpb_add_test(test_input_hardening SOURCES test_input_hardening.cpp LIBS shpb_solver shpb_runner)
shpb_add_test(test_input_hardening_cli SOURCES test_input_hardening_cli.cpp ${PROJECT_SOURCE_DIR}/api/solver_ops.cpp
              LIBS shpb_api LABELS cli)
# The shared start of an SHPB wave's runs through `shpb study run`, the real solver behind its worker.
shpb_add_test(test_shared_start_study SOURCES test_shared_start_study.cpp LIBS shpb_solver LABELS cli)
target_compile_definitions(test_shared_start_study PRIVATE SHPB_EXE="$<TARGET_FILE:shpb>")
add_dependencies(test_shared_start_study shpb)
shpb_add_test(test_service_processes SOURCES test_service_processes.cpp LIBS shpb_runner shpb_fake_ops LABELS service)
target_compile_definitions(test_service_processes PRIVATE FAKE_SHPB="$<TARGET_FILE:shpb_fake>")
add_dependencies(test_service_processes shpb_fake)
# The HTTP queue with real processes: shpb_fake serve and remote shpb_fake worker --server.
shpb_add_test(test_remote_workers SOURCES test_remote_workers.cpp LIBS shpb_runner shpb_fake_ops LABELS service)
target_compile_definitions(test_remote_workers PRIVATE FAKE_SHPB="$<TARGET_FILE:shpb_fake>"
                                                   TAIL_THREADS=$<IF:$<BOOL:${SHPB_THREADS}>,3,1>)
add_dependencies(test_remote_workers shpb_fake)
# The HTTP server against hostile or careless clients: the request screen, and a real shpb_fake serve.
shpb_add_test(test_http_hardening SOURCES test_http_hardening.cpp LIBS shpb_api shpb_fake_ops PkgConfig::HTTPLIB LABELS service)
target_compile_definitions(test_http_hardening PRIVATE FAKE_SHPB="$<TARGET_FILE:shpb_fake>")
add_dependencies(test_http_hardening shpb_fake)
# shpb slurm: its script always; a real job array where a Slurm controller answers (else skipped).
shpb_add_test(test_slurm SOURCES test_slurm.cpp LIBS shpb_api shpb_fake_ops LABELS service slurm)
target_compile_definitions(test_slurm PRIVATE FAKE_SHPB="$<TARGET_FILE:shpb_fake>")
add_dependencies(test_slurm shpb_fake)

# --- convergence in the time step (28 runs at resolution scale 3) and resolution (scales 3 and 2): CPU minutes ---
shpb_add_test(test_convergence SOURCES test_convergence.cpp LIBS shpb_solver LABELS convergence)

# --- figures and the web page ---
# Figures from synthetic run.h5 files and fake studies (gnuplot); the web page's handlers; the page in
# headless Chromium (driven over the DevTools pipe; skipped with a message where Chromium is missing).
shpb_add_test(test_figures SOURCES test_figures.cpp LIBS shpb_figures shpb_fake_ops LABELS figures)
shpb_add_test(test_web_handlers SOURCES test_web_handlers.cpp LIBS shpb_api shpb_fake_ops LABELS web)
shpb_add_test(test_web_browser SOURCES test_web_browser.cpp LIBS shpb_runner shpb_fake_ops PkgConfig::HTTPLIB LABELS web)
target_compile_definitions(test_web_browser PRIVATE FAKE_SHPB="$<TARGET_FILE:shpb_fake>")
add_dependencies(test_web_browser shpb_fake)
shpb_add_test(test_calibrate SOURCES test_calibrate.cpp LIBS shpb_solver LABELS calibration)
target_compile_definitions(test_calibrate PRIVATE SHPB_EXE="$<TARGET_FILE:shpb>" SHPB_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(test_calibrate shpb)
# The store and worker processes under trouble (read-only, full, empty or garbage data folders;
# dying workers and coordinators), identical submissions, retry and exports, with real processes.
shpb_add_test(test_store_hardening SOURCES test_store_hardening.cpp LIBS shpb_api shpb_fake_ops PkgConfig::HTTPLIB LABELS service)
target_compile_definitions(test_store_hardening PRIVATE FAKE_SHPB="$<TARGET_FILE:shpb_fake>")
add_dependencies(test_store_hardening shpb_fake)

# shpb fit: the search on a synthetic law in-process, a closed loop with the real solver at resolution
# scale 4.5 (about 10 s of CPU), a killed fit resumed and a coarse fit corrected at a finer scale with
# real processes over the fake solver.
shpb_add_test(test_fit SOURCES test_fit.cpp ${PROJECT_SOURCE_DIR}/api/solver_ops.cpp LIBS shpb_api shpb_fake_ops LABELS fit)
target_compile_definitions(test_fit PRIVATE FAKE_SHPB="$<TARGET_FILE:shpb_fake>")
add_dependencies(test_fit shpb_fake)
# shpb fit on lab records: a record's checks, the transmitted-RMS objective, the closed loop on a
# record written from a simulation's gauges (about 10 s of CPU).
shpb_add_test(test_fit_records SOURCES test_fit_records.cpp ${PROJECT_SOURCE_DIR}/api/solver_ops.cpp LIBS shpb_api shpb_fake_ops LABELS fit)
