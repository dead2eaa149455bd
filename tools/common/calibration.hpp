#pragma once
/// Camera calibration files in OpenCV's YAML/XML format, as cv::calibrateCamera users write them:
/// `image_width`, `image_height`, `camera_matrix` (3x3), `distortion_coefficients` (4, 5 or more
/// values: k1 k2 p1 p2 [k3]; higher-order terms must be zero). OpenCV's XML and JSON are read too,
/// by tribors' own reader (opencv_storage.hpp), not by OpenCV's, which hangs on some garbage.

#include <opencv2/core.hpp>
#include <string>

#include "core/geometry/camera.hpp"

namespace tribors::tools {

/// Throws InputError `file:line: field: what was expected` on any problem, values that no camera
/// has included (CameraImplausibility) and keys that look like misspelt ones
/// (`distortion_coeffs`).
Camera LoadCalibration(const std::string& path);
/// Empty, or `field = value: expected ...` for a finite value that no camera has: a focal length
/// below 1 px or over 100 x the image's larger side, fx / fy beyond 5:1, a principal point more
/// than 5 image sides from the centre, a distortion coefficient over 1000 in size.
std::string CameraImplausibility(const Camera& camera);
/// Writes the same format, with `comment` (one line, if any) at the top.
void SaveCalibration(const std::string& path, const Camera& camera,
                     const std::string& comment = "");

/// The camera as OpenCV's functions take it: the 3x3 camera matrix [fx 0 cx; 0 fy cy; 0 0 1] and
/// the 1x5 distortion coefficients k1 k2 p1 p2 k3 (CV_64F).
cv::Mat CameraMatrix(const Camera& camera);
cv::Mat DistortionVector(const Camera& camera);

/// Empty when `image` has the calibration's size, else the message for it, to be put after the
/// image's path: "image is 320x240, the calibration expects 640x480".
std::string ImageSizeMismatch(const cv::Mat& image, const Camera& camera);

}  // namespace tribors::tools
