# The recognizer: C++20 + Eigen only; no I/O, no OS calls. One library per folder.
tribors_library(tribors_util DIR ${CMAKE_CURRENT_SOURCE_DIR}/util)
tribors_library(tribors_geometry DIR ${CMAKE_CURRENT_SOURCE_DIR}/geometry DEPS Eigen3::Eigen)
tribors_library(tribors_wireframe DIR ${CMAKE_CURRENT_SOURCE_DIR}/wireframe DEPS tribors_geometry)
tribors_library(tribors_lines DIR ${CMAKE_CURRENT_SOURCE_DIR}/lines DEPS Eigen3::Eigen)
tribors_library(tribors_triplet DIR ${CMAKE_CURRENT_SOURCE_DIR}/triplet)
tribors_library(tribors_model DIR ${CMAKE_CURRENT_SOURCE_DIR}/model
                DEPS tribors_util tribors_wireframe tribors_triplet tribors_geometry)
tribors_library(tribors_pose DIR ${CMAKE_CURRENT_SOURCE_DIR}/pose DEPS tribors_geometry)
tribors_library(tribors_match DIR ${CMAKE_CURRENT_SOURCE_DIR}/match
                DEPS tribors_model tribors_pose tribors_triplet tribors_wireframe tribors_lines)
add_library(tribors_core INTERFACE)
target_link_libraries(tribors_core INTERFACE tribors_util tribors_geometry tribors_wireframe tribors_lines
                      tribors_triplet tribors_model tribors_pose tribors_match)

# The triplet search's inner loops are branch-free float arithmetic; without trapping-math
# semantics (nothing here reads floating-point exception flags) the compiler may vectorize them.
target_compile_options(tribors_triplet PRIVATE -fno-trapping-math)
