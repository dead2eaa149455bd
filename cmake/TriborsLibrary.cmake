# tribors_library(<target> DIR <folder> [DEPS <targets...>])
# One static library per source folder (core/lines -> tribors_lines, tools/cad -> tribors_cad),
# from the folder's *.cpp files. A folder without sources yet becomes an INTERFACE library, so
# dependents can name it before it has code. Includes name the path from the repository root.
# With TRIBORS_FUZZ the libraries carry libFuzzer's coverage instrumentation, but for the
# per-frame kernels of cmake/fuzz-coverage-ignorelist.txt.
function(tribors_library target)
  cmake_parse_arguments(ARG "" "DIR" "DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${ARG_DIR}/*.cpp)
  list(FILTER sources EXCLUDE REGEX ".*/main\\.cpp$")
  if(sources)
    add_library(${target} STATIC ${sources})
    target_include_directories(${target} PUBLIC ${TRIBORS_ROOT})
    target_link_libraries(${target} PUBLIC ${ARG_DEPS})
    set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
    if(TRIBORS_FUZZ)  # coverage instrumentation for libFuzzer, without its main()
      target_compile_options(
        ${target} PRIVATE -fsanitize=fuzzer-no-link
        -fsanitize-coverage-ignorelist=${TRIBORS_ROOT}/cmake/fuzz-coverage-ignorelist.txt)
      set_source_files_properties(${sources} PROPERTIES OBJECT_DEPENDS
                                  ${TRIBORS_ROOT}/cmake/fuzz-coverage-ignorelist.txt)
    endif()
  else()
    add_library(${target} INTERFACE)
    target_include_directories(${target} INTERFACE ${TRIBORS_ROOT})
    target_link_libraries(${target} INTERFACE ${ARG_DEPS})
  endif()
endfunction()
