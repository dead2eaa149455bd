# firmware: tribors-cell, the fixed-memory recognition loop. Wires drivers/ (camera, Modbus, GPIO)
# to core/ (the recognizer); configuration in TOML (toml++), systemd notification (libsystemd).
find_package(PkgConfig REQUIRED)
find_package(tomlplusplus REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
tribors_library(tribors_firmware DIR ${CMAKE_CURRENT_SOURCE_DIR}
                DEPS tribors_core tribors_camera tribors_io tribors_common tribors_refine tomlplusplus::tomlplusplus CLI11::CLI11
                     PkgConfig::SYSTEMD Threads::Threads)

add_executable(tribors-cell main.cpp)
target_link_libraries(tribors-cell PRIVATE tribors_firmware)
install(TARGETS tribors-cell RUNTIME DESTINATION bin)
