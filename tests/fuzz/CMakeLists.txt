# Fuzz targets: one <name>_fuzz.cpp per parser of outside input, each defining
# LLVMFuzzerTestOneInput. In every build each target becomes `fuzz_<name>_replay`, a plain
# executable (replay_main.cpp) that ctest runs as `fuzz_<name>` (label fuzz) on every file of
# corpus/<name>/ and regressions/<name>/. With TRIBORS_FUZZ (clang) each also becomes a libFuzzer
# binary `fuzz_<name>` (-fsanitize=fuzzer,address,undefined); tools/run-fuzz.sh runs them.
# `cmake --build ... --target fuzzers` builds all of them.

# target name -> the libraries its parser lives in
set(TRIBORS_FUZZ_TARGETS
    "model:tribors_core"
    "recording:tribors_camera"
    "pgm:tribors_camera"
    "cell_config:tribors_firmware"
    "cad_cao:tribors_cad"
    "cad_stl:tribors_cad"
    "cad_obj:tribors_cad"
    "cad_ply:tribors_cad"
    "calibration:tribors_common"
    "feature_log:tribors_refine"
    "poses:tribors_render"
    "modbus:tribors_io")

add_custom_target(fuzzers)
set(fuzz_dir ${CMAKE_CURRENT_SOURCE_DIR})
foreach(entry IN LISTS TRIBORS_FUZZ_TARGETS)
  string(REPLACE ":" ";" parts ${entry})
  list(GET parts 0 name)
  list(GET parts 1 libs)
  string(REPLACE "," ";" libs ${libs})

  # The target's code, compiled once; linking the object library adds its objects and libraries.
  add_library(fuzz_${name}_obj OBJECT ${name}_fuzz.cpp)
  target_link_libraries(fuzz_${name}_obj PUBLIC ${libs} tribors_util)
  if(TRIBORS_FUZZ)
    target_compile_options(fuzz_${name}_obj PRIVATE -fsanitize=fuzzer-no-link)
    add_executable(fuzz_${name})
    target_link_libraries(fuzz_${name} PRIVATE fuzz_${name}_obj)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    add_dependencies(fuzzers fuzz_${name})
  endif()
  add_executable(fuzz_${name}_replay replay_main.cpp)
  target_link_libraries(fuzz_${name}_replay PRIVATE fuzz_${name}_obj)
  add_dependencies(fuzzers fuzz_${name}_replay)

  # Inputs: the seed corpus (required) and the regression inputs of fixed crashes. Globbed so that
  # a new file re-runs cmake and reaches the test's arguments.
  file(GLOB corpus CONFIGURE_DEPENDS ${fuzz_dir}/corpus/${name}/*)
  file(GLOB regressions CONFIGURE_DEPENDS ${fuzz_dir}/regressions/${name}/*)
  if(NOT corpus)
    message(FATAL_ERROR "tests/fuzz/corpus/${name}/ is empty: every fuzz target needs seeds")
  endif()
  set(inputs ${fuzz_dir}/corpus/${name})
  if(regressions)
    list(APPEND inputs ${fuzz_dir}/regressions/${name})
  endif()
  if(TRIBORS_BUILD_TESTS)
    add_test(NAME fuzz_${name} COMMAND fuzz_${name}_replay ${inputs})
    set_tests_properties(fuzz_${name} PROPERTIES LABELS fuzz TIMEOUT 600)
  endif()
endforeach()
tribors_schedule_tests()
