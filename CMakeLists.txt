cmake_minimum_required(VERSION 3.25)
project(tribors VERSION 0.1.0 LANGUAGES CXX)

# Release by default: the hot path is only meaningful optimized.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(TRIBORS_WERROR "Treat warnings as errors" ON)
option(TRIBORS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TRIBORS_SANITIZE_THREAD "Build with ThreadSanitizer (preset tsan, tools/run-tsan.sh)" OFF)
option(TRIBORS_BUILD_TESTS "Build unit tests" ON)
option(TRIBORS_BUILD_BENCHMARKS "Build the benchmarks (tests/bench)" ON)
option(TRIBORS_FUZZ "Build the libFuzzer targets of tests/fuzz (clang only; implies TRIBORS_SANITIZE)"
       OFF)

if(TRIBORS_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TRIBORS_FUZZ needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}: "
                        "configure with -DCMAKE_CXX_COMPILER=clang++-14 (presets fuzz, clang-asan)")
  endif()
  # Fuzzing without ASan + UBSan finds only the crashes that happen to segfault. Our libraries
  # get the coverage instrumentation (-fsanitize=fuzzer-no-link, cmake/TriborsLibrary.cmake).
  set(TRIBORS_SANITIZE ON)
endif()

add_compile_options(-Wall -Wextra)
if(TRIBORS_WERROR)
  add_compile_options(-Werror)
endif()
if(TRIBORS_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # clang's UBSan checks are inserted before inlining, so Eigen's small fixed-size kernels grow
  # past the inliner's threshold and stay calls: in the clang-asan tree a refine_test case that
  # verifies every triplet took 55 s, 36 s with recognizer.cpp alone built with Eigen's inlines
  # forced (docs/build-and-ci.md, "Build time"). EIGEN_STRONG_INLINE is Eigen's own hook for that (MSVC gets
  # __forceinline by default).
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    add_compile_definitions("EIGEN_STRONG_INLINE=__attribute__((always_inline)) inline")
  endif()
endif()
if(TRIBORS_SANITIZE_THREAD)
  if(TRIBORS_SANITIZE)
    message(FATAL_ERROR "TRIBORS_SANITIZE_THREAD cannot be combined with TRIBORS_SANITIZE (ASan)")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

# Eigen in the hot path: fixed-size types only, no alignment surprises across TUs.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs ximgproc calib3d features2d)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

# Includes name the path from the repository root: #include "core/lines/segment_detector.hpp".
set(TRIBORS_ROOT ${CMAKE_CURRENT_SOURCE_DIR})
include(cmake/TriborsLibrary.cmake)
include(cmake/TestScheduling.cmake)

add_subdirectory(core)
add_subdirectory(drivers)
add_subdirectory(firmware)
add_subdirectory(systemd)
add_subdirectory(tools)
include(cmake/Packaging.cmake)

if(TRIBORS_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  find_package(benchmark REQUIRED)
  add_subdirectory(tests)
endif()
# Fuzz targets: their replay tests (label fuzz) in every build with tests, the libFuzzer binaries
# with TRIBORS_FUZZ (tools/run-fuzz.sh).
if(TRIBORS_BUILD_TESTS OR TRIBORS_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
