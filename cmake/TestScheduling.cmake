# Scheduling of the tests on this machine's cores (included by the top-level CMakeLists.txt).
#
# A test holds one core while it runs: ctest's resource "cpus", described by
# <build tree>/ctest-resources.json (one slot per logical core of the machine that configured the
# tree), which the test presets pass to ctest. The exceptions are the tests that wait on Aravis'
# fake GigE camera (heartbeat loss, GVCP retries and grab timeouts: 12-28 s each in Release, with
# under 5 s of CPU); they share one lock (the camera's port, tests/CMakeLists.txt) and hold no
# core. So `ctest -j <cores + 1>` (tools/run-tests.sh, tools/run-tsan.sh) runs one of them beside
# a test on every core, where `-j <cores>` let them idle a core for ~80 s. Run without the
# resource file, ctest ignores "cpus" and -j alone counts.
set(TRIBORS_WAITING_TESTS gige_test cell_gige_test cell_packet_loss_test)

cmake_host_system_information(RESULT tribors_cores QUERY NUMBER_OF_LOGICAL_CORES)
file(WRITE ${CMAKE_BINARY_DIR}/ctest-resources.json
     "{\"version\": {\"major\": 1, \"minor\": 0},\n"
     " \"local\": [{\"cpus\": [{\"id\": \"0\", \"slots\": ${tribors_cores}}]}]}\n")

# Call at the end of every CMakeLists.txt that adds tests: gives its tests the "cpus" resource.
function(tribors_schedule_tests)
  get_property(tests DIRECTORY PROPERTY TESTS)
  foreach(name IN LISTS tests)
    if(name IN_LIST TRIBORS_WAITING_TESTS)
      set_property(GLOBAL APPEND PROPERTY TRIBORS_WAITING_TESTS_FOUND ${name})
    else()
      set_tests_properties(${name} PROPERTIES RESOURCE_GROUPS "cpus:1")
    endif()
  endforeach()
endfunction()

# Call once at the end of the top-level CMakeLists.txt.
function(tribors_check_waiting_tests)
  if(NOT TRIBORS_BUILD_TESTS)
    return()
  endif()
  get_property(found GLOBAL PROPERTY TRIBORS_WAITING_TESTS_FOUND)
  foreach(name IN LISTS TRIBORS_WAITING_TESTS)
    if(NOT name IN_LIST found)
      message(FATAL_ERROR "TRIBORS_WAITING_TESTS (cmake/TestScheduling.cmake) names ${name}, "
                          "which is not a test")
    endif()
  endforeach()
endfunction()
