# Scheduling of the tests on this machine's cores (included by the top-level CMakeLists.txt).
#
# A test holds one core while it runs: ctest's resource "cpus", described by
# <build tree>/ctest-resources.json (one slot per logical core of the machine that configured the
# tree), which the test presets pass to ctest. The exceptions are the tests that wait on Aravis'
# fake GigE camera (heartbeat loss, GVCP retries and grab timeouts: 12-28 s each in Release, with
# under 5 s of CPU): those that hold its lock, RESOURCE_LOCK gige_fake_camera (given in
# tests/CMakeLists.txt to every test that includes tests/support/fake_gige.hpp, as the camera's
# port allows one at a time); they hold no core. So `ctest -j <cores + 1>` (tools/run-tests.sh,
# tools/run-tsan.sh) runs one of them beside a test on every core, where `-j <cores>` let them
# idle a core for ~80 s. Run without the resource file, ctest ignores "cpus" and -j alone counts.

cmake_host_system_information(RESULT tribors_cores QUERY NUMBER_OF_LOGICAL_CORES)
file(WRITE ${CMAKE_BINARY_DIR}/ctest-resources.json
     "{\"version\": {\"major\": 1, \"minor\": 0},\n"
     " \"local\": [{\"cpus\": [{\"id\": \"0\", \"slots\": ${tribors_cores}}]}]}\n")

# Call at the end of every CMakeLists.txt that adds tests: gives its tests the "cpus" resource,
# except those that wait on the fake camera.
function(tribors_schedule_tests)
  get_property(tests DIRECTORY PROPERTY TESTS)
  foreach(name IN LISTS tests)
    get_test_property(${name} RESOURCE_LOCK locks)
    if(NOT "gige_fake_camera" IN_LIST locks)
      set_tests_properties(${name} PROPERTIES RESOURCE_GROUPS "cpus:1")
    endif()
  endforeach()
endfunction()
