# Offline work (CAD import, rendering, evaluation, file formats), free to allocate and to use
# OpenCV. One library per folder; the `tribors` executable links them all.
tribors_library(tribors_common DIR ${CMAKE_CURRENT_SOURCE_DIR}/common
                DEPS tribors_geometry tribors_lines tribors_wireframe ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
target_include_directories(tribors_common SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(tribors_common PUBLIC TRIBORS_VERSION="${PROJECT_VERSION}")
tribors_library(tribors_cad DIR ${CMAKE_CURRENT_SOURCE_DIR}/cad DEPS tribors_wireframe tribors_common CLI11::CLI11)
tribors_library(tribors_render DIR ${CMAKE_CURRENT_SOURCE_DIR}/render
                DEPS tribors_wireframe tribors_cad tribors_common CLI11::CLI11 Threads::Threads)
tribors_library(tribors_eval DIR ${CMAKE_CURRENT_SOURCE_DIR}/eval
                DEPS tribors_lines tribors_wireframe tribors_cad tribors_render tribors_common CLI11::CLI11)
tribors_library(tribors_train DIR ${CMAKE_CURRENT_SOURCE_DIR}/train
                DEPS tribors_triplet tribors_model tribors_wireframe tribors_lines tribors_match tribors_render
                     tribors_cad tribors_common)
tribors_library(tribors_refine DIR ${CMAKE_CURRENT_SOURCE_DIR}/refine
                DEPS tribors_train tribors_eval tribors_model tribors_util tribors_common)
tribors_library(tribors_capture DIR ${CMAKE_CURRENT_SOURCE_DIR}/capture DEPS tribors_camera tribors_common CLI11::CLI11)
tribors_library(tribors_calibrate DIR ${CMAKE_CURRENT_SOURCE_DIR}/calibrate
                DEPS tribors_geometry tribors_common ${OpenCV_LIBS})
tribors_library(tribors_cli DIR ${CMAKE_CURRENT_SOURCE_DIR}/cli
                DEPS tribors_core tribors_common tribors_cad tribors_render tribors_eval tribors_train
                     tribors_capture tribors_refine tribors_calibrate CLI11::CLI11)
add_library(tribors_tools INTERFACE)
target_link_libraries(tribors_tools INTERFACE tribors_common tribors_cad tribors_render tribors_eval
                      tribors_train tribors_capture tribors_refine tribors_calibrate tribors_cli)

add_executable(tribors cli/main.cpp)
target_link_libraries(tribors PRIVATE tribors_cli)
install(TARGETS tribors RUNTIME DESTINATION bin)
