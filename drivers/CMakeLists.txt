# drivers: camera frame sources (drivers/camera) and cell I/O (drivers/io).
# The frame-source and Modbus/GPIO issues add their targets here.

# Camera frame sources: replay (.trrec recordings), image sequences (PGM), V4L2 and GigE Vision
# through Aravis. No OpenCV here: the recording format and the PGM reader are our own code.
find_package(PkgConfig REQUIRED)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
tribors_library(tribors_camera DIR ${CMAKE_CURRENT_SOURCE_DIR}/camera
                DEPS tribors_util PkgConfig::ARAVIS Threads::Threads)

# Cell I/O: Modbus TCP server (libmodbus) and GPIO (libgpiod 1.6). Knows protocols, not
# recognition: it serves the register image of drivers/io/cell_state.hpp.
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
tribors_library(tribors_io DIR ${CMAKE_CURRENT_SOURCE_DIR}/io
                DEPS tribors_util PkgConfig::MODBUS PkgConfig::GPIOD Threads::Threads)
