# One test executable per *_test.cpp file. The CTest label is the area: the first folder under
# tests/ (core, tools, integration, ...), the second one under tests/drivers (aravis, v4l2,
# replay, modbus, gpio, ...), and `cell` for tests/firmware.
# A test links the library of the folder it mirrors: tests/core/lines/x_test.cpp -> tribors_lines,
# tests/tools/cad/y_test.cpp -> tribors_cad; tests elsewhere (integration, tools/cli) link all of
# them, tests/integration the cell's library too, and tests/firmware the cell's library and
# tribors_train (their cube model); tests under tests/tools/cli and tests/firmware run the
# `tribors` binary (TRIBORS_CLI): this tree's, or the one TRIBORS_TEST_CLI names (the ThreadSanitizer
# tree runs the Release tree's `tribors` for the fixtures, tools/run-tsan.sh: the offline commands
# run no threads of the cell and need not be built again with -fsanitize=thread).
# Files named *_alloc_test.cpp replace the global allocator (tests/support/alloc_counter.cpp).
set(TRIBORS_VISP_DIR "/usr/share/visp-images-data/ViSP-images" CACHE PATH
    "Root of the visp-images-data package (Debian: /usr/share/visp-images-data/ViSP-images)")

set(TRIBORS_TEST_CLI "" CACHE FILEPATH
    "The tribors binary the firmware and CLI tests run (empty: the one this tree builds)")
if(TRIBORS_TEST_CLI AND NOT EXISTS "${TRIBORS_TEST_CLI}")
  message(FATAL_ERROR "TRIBORS_TEST_CLI=${TRIBORS_TEST_CLI}: no such file (expected a built "
                      "tribors binary, e.g. build/release/tools/tribors)")
endif()

add_library(tribors_test_support STATIC support/test_paths.cpp support/run_subcommand.cpp)
target_include_directories(tribors_test_support PUBLIC ${TRIBORS_ROOT})
target_compile_definitions(tribors_test_support PUBLIC
  TRIBORS_SOURCE_DIR="${TRIBORS_ROOT}" TRIBORS_VISP_DIR="${TRIBORS_VISP_DIR}"
  TRIBORS_BINARY_DIR="${CMAKE_BINARY_DIR}")
target_link_libraries(tribors_test_support PUBLIC tribors_common GTest::gtest GTest::gmock
                      PRIVATE CLI11::CLI11)
# The headers most tests include (support/test_pch.hpp) are compiled once, with the support
# library, and every test executable reuses them (REUSE_FROM: the tests' compile flags are the
# support library's; their extra definitions, TRIBORS_CLI and the like, are used by no header in
# it). On by default with clang only: the clang-asan tree builds 490 s -> 411 s (docs/build-and-ci.md), while
# with g++ 12 it saved 22 s and made GCC warn falsely (-Warray-bounds) on plain std::string
# concatenations. Off, every test parses them itself: the g++ trees of CI (Release, TSan) so
# still check that each test includes what it uses.
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  set(tribors_test_pch_default ON)
else()
  set(tribors_test_pch_default OFF)
endif()
option(TRIBORS_TEST_PCH "Precompile tests/support/test_pch.hpp once for all tests"
       ${tribors_test_pch_default})
if(TRIBORS_TEST_PCH)
  target_precompile_headers(tribors_test_support PRIVATE support/test_pch.hpp)
  # -pthread for every test, as glib's flags give those that link Aravis: the header must be
  # compiled with the same _REENTRANT as every test that uses it.
  target_compile_options(tribors_test_support PUBLIC -pthread)
endif()

add_library(tribors_alloc_counter OBJECT support/alloc_counter.cpp)
target_include_directories(tribors_alloc_counter PUBLIC ${TRIBORS_ROOT})

file(GLOB_RECURSE TRIBORS_TEST_FILES CONFIGURE_DEPENDS
     RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(test_file IN LISTS TRIBORS_TEST_FILES)
  get_filename_component(test_name ${test_file} NAME_WE)
  string(REPLACE "/" ";" parts ${test_file})
  list(GET parts 0 area)
  if(area STREQUAL "drivers")
    list(LENGTH parts n)
    if(n GREATER 2)
      list(GET parts 1 area)
    endif()
  elseif(area STREQUAL "firmware")
    set(area cell)
  endif()
  set(sources ${test_file})
  if(test_name MATCHES "_alloc_test$")
    list(APPEND sources $<TARGET_OBJECTS:tribors_alloc_counter>)
  endif()
  list(LENGTH parts nparts)
  set(lib tribors_tools)
  if(nparts GREATER 2)
    list(GET parts 0 top)
    list(GET parts 1 sub)
    if((top STREQUAL "core" OR top STREQUAL "tools") AND TARGET tribors_${sub} AND NOT sub STREQUAL "cli")
      set(lib tribors_${sub})
    elseif(top STREQUAL "drivers" AND sub MATCHES "^(camera|replay|images|aravis|v4l2)$")
      set(lib tribors_camera)
    elseif(top STREQUAL "drivers" AND sub MATCHES "^(io|modbus|gpio)$")
      set(lib tribors_io)
    endif()
  endif()
  if(test_file MATCHES "^integration/")
    set(lib tribors_firmware tribors_tools)
  elseif(test_file MATCHES "^firmware/")
    set(lib tribors_firmware tribors_train)
  endif()
  add_executable(${test_name} ${sources})
  target_link_libraries(${test_name} PRIVATE ${lib} tribors_test_support GTest::gtest_main)
  if(TRIBORS_TEST_PCH)
    target_precompile_headers(${test_name} REUSE_FROM tribors_test_support)
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")  # g++ would fall back to the header unannounced
      target_compile_options(${test_name} PRIVATE -Winvalid-pch)
    endif()
  endif()
  if(test_file MATCHES "^(tools/cli|firmware)/")
    if(TRIBORS_TEST_CLI)
      target_compile_definitions(${test_name} PRIVATE TRIBORS_CLI="${TRIBORS_TEST_CLI}")
    else()
      add_dependencies(${test_name} tribors)
      target_compile_definitions(${test_name} PRIVATE TRIBORS_CLI="$<TARGET_FILE:tribors>")
    endif()
  endif()
  if(test_file MATCHES "^firmware/")
    add_dependencies(${test_name} tribors-cell)
    target_compile_definitions(${test_name} PRIVATE TRIBORS_CELL="$<TARGET_FILE:tribors-cell>")
  endif()
  add_test(NAME ${test_name} COMMAND ${test_name})
  # GTEST_SKIP (a stand-in device is absent) shows as "skipped" in ctest, not as a pass.
  set_tests_properties(${test_name} PROPERTIES LABELS ${area} TIMEOUT 600
                       SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
  # Aravis' fake GigE camera binds 127.0.0.1:3956: tests using it must not run concurrently.
  file(READ ${CMAKE_CURRENT_SOURCE_DIR}/${test_file} test_source)
  if(test_source MATCHES "tests/support/fake_gige.hpp")
    set_tests_properties(${test_name} PROPERTIES RESOURCE_LOCK gige_fake_camera)
  endif()
endforeach()

# A fresh tree has no timing record yet (Testing/Temporary/CTestCostData.txt), so ctest -j starts
# the tests in file order, and a long one that comes late runs alone at the end. The long tests'
# seconds in the slowest tree (CI at stop 34: clang ASan or g++ TSan) let ctest start them first;
# a tree's own record, once it has one, takes over.
set(TRIBORS_TEST_COSTS
    recognize_cube_test=97 refine_test=77 cell_faults_test=60 cell_soak_alloc_test=55
    recognize_chateau_test=50
    calibrate_test=32 gige_test=28 cell_gige_test=26 cell_alloc_test=24 renderer_test=23
    cli_test=21 cell_plc_test=21 calibrate_cell_test=15 triplet_trials_test=10
    eval_wrong_starts_test=10)
foreach(entry IN LISTS TRIBORS_TEST_COSTS)
  string(REPLACE "=" ";" name_cost ${entry})
  list(GET name_cost 0 name)
  list(GET name_cost 1 cost)
  if(NOT TEST ${name})
    message(FATAL_ERROR "TRIBORS_TEST_COSTS names ${name}, which is not a test")
  endif()
  set_tests_properties(${name} PROPERTIES COST ${cost})
endforeach()

tribors_schedule_tests()

# Benchmarks: built, not run by ctest (they print ratios; see README).
if(NOT TRIBORS_BUILD_BENCHMARKS)
  return()
endif()
file(GLOB TRIBORS_BENCH_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*_bench.cpp)
foreach(bench_file IN LISTS TRIBORS_BENCH_FILES)
  get_filename_component(bench_name ${bench_file} NAME_WE)
  add_executable(${bench_name} ${bench_file})
  target_link_libraries(${bench_name} PRIVATE tribors_tools tribors_firmware tribors_test_support
                        benchmark::benchmark)
  # The soak counts heap allocations process-wide (as the *_alloc_test files do).
  if(bench_name STREQUAL "cell_soak_bench")
    target_sources(${bench_name} PRIVATE $<TARGET_OBJECTS:tribors_alloc_counter>)
  endif()
endforeach()
