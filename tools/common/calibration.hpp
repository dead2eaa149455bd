#pragma once
/// Camera calibration files in OpenCV's YAML/XML format, as cv::calibrateCamera users write them:
/// `image_width`, `image_height`, `camera_matrix` (3x3), `distortion_coefficients` (4, 5 or more
/// values: k1 k2 p1 p2 [k3]; higher-order terms must be zero).

#include <string>

#include "core/geometry/camera.hpp"

namespace tribors::tools {

/// Throws InputError `file: field: what was expected` on any problem.
Camera LoadCalibration(const std::string& path);
/// Writes the same format, with `comment` (one line, if any) at the top.
void SaveCalibration(const std::string& path, const Camera& camera,
                     const std::string& comment = "");

}  // namespace tribors::tools
