# systemd/: the unit, sysusers/tmpfiles entries and the udev rule of tribors-cell, installed under
# the package prefix (/usr: cmake/Packaging.cmake), plus the example configs and this folder's
# README. Offline checks of these files run as ctests (label `cell`, script check.sh).
set(TRIBORS_SYSTEMD_DIR ${CMAKE_CURRENT_SOURCE_DIR})

install(FILES tribors-cell@.service DESTINATION lib/systemd/system)
install(FILES tribors.sysusers.conf DESTINATION lib/sysusers.d RENAME tribors.conf)
install(FILES tribors.tmpfiles.conf DESTINATION lib/tmpfiles.d RENAME tribors.conf)
install(FILES 90-tribors-gpio.rules DESTINATION lib/udev/rules.d)
install(FILES README.md DESTINATION share/doc/tribors RENAME systemd-README.md)

# Example cell configs: templates for /etc/tribors/<instance>.toml (not conffiles: every site
# writes its own).
file(GLOB TRIBORS_EXAMPLE_CONFIGS CONFIGURE_DEPENDS ${TRIBORS_ROOT}/config/*.toml)
install(FILES ${TRIBORS_EXAMPLE_CONFIGS} DESTINATION share/tribors/examples)
foreach(doc README.md modbus-registers.md)
  if(EXISTS ${TRIBORS_ROOT}/config/${doc})
    install(FILES ${TRIBORS_ROOT}/config/${doc} DESTINATION share/tribors/examples)
  endif()
endforeach()

if(NOT TRIBORS_BUILD_TESTS)
  return()
endif()
# The top level enables testing after its add_subdirectory() calls; this folder comes earlier.
enable_testing()
set(TRIBORS_UNIT_MAX_EXPOSURE 2.5 CACHE STRING
    "Highest `systemd-analyze security` exposure score tribors-cell@.service may have")
set(check ${CMAKE_CURRENT_SOURCE_DIR}/check.sh)
add_test(NAME systemd_unit_security
         COMMAND sh ${check} security ${TRIBORS_SYSTEMD_DIR}/tribors-cell@.service
                 ${TRIBORS_UNIT_MAX_EXPOSURE})
add_test(NAME systemd_unit_verify
         COMMAND sh ${check} verify ${TRIBORS_SYSTEMD_DIR}/tribors-cell@.service)
add_test(NAME systemd_sysusers_tmpfiles
         COMMAND sh ${check} sysusers ${TRIBORS_SYSTEMD_DIR}/tribors.sysusers.conf
                 ${TRIBORS_SYSTEMD_DIR}/tribors.tmpfiles.conf)
add_test(NAME package_deb
         COMMAND sh ${check} package ${CMAKE_BINARY_DIR} $<TARGET_FILE:tribors-cell>
                 $<TARGET_FILE:tribors>)
set_tests_properties(systemd_unit_security systemd_unit_verify systemd_sysusers_tmpfiles
                     PROPERTIES LABELS cell TIMEOUT 60 SKIP_RETURN_CODE 77)
# cpack installs into its own staging directory; RUN_SERIAL keeps two packagings apart.
set_tests_properties(package_deb PROPERTIES LABELS cell TIMEOUT 300 SKIP_RETURN_CODE 77
                     RUN_SERIAL ON)
tribors_schedule_tests()
