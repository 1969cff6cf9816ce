# shpb: SHPB simulator of rock with a bonded particle specimen and FE bars, plus the study service.
# One library per top-level folder (solver, runner, api), one executable `shpb`, GoogleTest suites.
cmake_minimum_required(VERSION 3.25)
project(shpb VERSION 0.2.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(SHPB_BUILD_TESTS "Build the GoogleTest suites" ON)
option(SHPB_BUILD_BENCHMARKS "Build the Google Benchmark cases" ON)
# On: the binary is built where it runs, and the bond kernel runs one bond per SIMD lane (AVX2 or
# AVX-512 where the CPU has them; 1.7x faster here). Off: a binary for any x86-64 (SSE2). Both give
# bit-identical results (see -ffp-contract=off below).
option(SHPB_NATIVE "Compile for the build machine's CPU (-march=native)" ON)
# Threads inside one run (`shpb run --threads T`, a task pool on std::thread); runs and workers use
# one thread unless asked, and the results do not depend on the count.
option(SHPB_THREADS "Build the threads inside one run" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(SQLite3 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(Threads REQUIRED)

if(SHPB_NATIVE)
  add_compile_options(-march=native)
endif()
# No contracted multiply-adds: every build, native or not, rounds the same operations the same
# way, so a result does not depend on the CPU the solver was built for.
add_compile_options(-ffp-contract=off)
add_compile_options(-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)

# The version that identifies results: part of every run hash and every output file.
set(SHPB_SOLVER_VERSION "${PROJECT_VERSION}")

add_subdirectory(solver)
add_subdirectory(runner)
add_subdirectory(api)

if(SHPB_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
