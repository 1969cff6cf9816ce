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
shpb_add_test(test_contact_law SOURCES test_contact_law.cpp LIBS shpb_solver)

# --- bars, waves, analysis ---
shpb_add_test(test_bar SOURCES test_bar.cpp LIBS shpb_solver)
shpb_add_test(test_wave SOURCES test_wave.cpp LIBS shpb_solver)
shpb_add_test(test_analysis SOURCES test_analysis.cpp LIBS shpb_solver)

# --- runner and api ---
