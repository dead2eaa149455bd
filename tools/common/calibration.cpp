#include "tools/common/calibration.hpp"

#include <filesystem>
#include <opencv2/core.hpp>

#include "tools/common/error.hpp"

namespace tribors::tools {
namespace {

int ReadInt(const cv::FileStorage& fs, const std::string& path, const char* key) {
  const cv::FileNode n = fs[key];
  if (n.empty())
    throw InputError(Where(path, 0, std::string(key) + ": missing (expected an integer)"));
  if (!n.isInt()) throw InputError(Where(path, 0, std::string(key) + ": expected an integer"));
  return static_cast<int>(n);
}

cv::Mat ReadMatrix(const cv::FileStorage& fs, const std::string& path, const char* key) {
  const cv::FileNode n = fs[key];
  if (n.empty())
    throw InputError(Where(path, 0, std::string(key) + ": missing (expected an opencv-matrix)"));
  cv::Mat m;
  try {
    n >> m;
  } catch (const cv::Exception&) {
    throw InputError(Where(path, 0, std::string(key) + ": expected an opencv-matrix"));
  }
  if (m.empty()) throw InputError(Where(path, 0, std::string(key) + ": expected an opencv-matrix"));
  m.convertTo(m, CV_64F);
  return m;
}

}  // namespace

Camera LoadCalibration(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw InputError(Where(path, 0, "no such calibration file"));
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_AUTO))
      throw InputError(Where(path, 0, "cannot open (expected OpenCV YAML/XML calibration)"));
  } catch (const cv::Exception& e) {
    std::string msg = e.err;
    throw InputError(Where(path, 0, "not an OpenCV YAML/XML file: " + msg));
  }
  const int width = ReadInt(fs, path, "image_width");
  const int height = ReadInt(fs, path, "image_height");
  const cv::Mat K = ReadMatrix(fs, path, "camera_matrix");
  if (K.rows != 3 || K.cols != 3)
    throw InputError(Where(path, 0,
                           "camera_matrix: expected 3x3, got " + std::to_string(K.rows) + "x" +
                               std::to_string(K.cols)));
  if (K.at<double>(0, 1) != 0.0 || K.at<double>(1, 0) != 0.0 || K.at<double>(2, 0) != 0.0 ||
      K.at<double>(2, 1) != 0.0 || K.at<double>(2, 2) != 1.0)
    throw InputError(Where(path, 0, "camera_matrix: expected [fx 0 cx; 0 fy cy; 0 0 1] (no skew)"));
  Distortion d;
  if (!fs["distortion_coefficients"].empty()) {
    const cv::Mat D = ReadMatrix(fs, path, "distortion_coefficients");
    const int n = static_cast<int>(D.total());
    if (!(D.rows == 1 || D.cols == 1) || n < 4)
      throw InputError(
          Where(path, 0, "distortion_coefficients: expected a vector of 4, 5 or more values"));
    const double* v = D.ptr<double>();
    d.k1 = v[0];
    d.k2 = v[1];
    d.p1 = v[2];
    d.p2 = v[3];
    if (n > 4) d.k3 = v[4];
    for (int i = 5; i < n; ++i)
      if (v[i] != 0.0)
        throw InputError(Where(path, 0,
                               "distortion_coefficients: value " + std::to_string(i + 1) +
                                   " is not zero (only k1 k2 p1 p2 k3 are supported)"));
  }
  Camera cam(width, height, K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2),
             K.at<double>(1, 2), d);
  std::string why;
  if (!cam.IsValid(&why)) throw InputError(Where(path, 0, why));
  return cam;
}

void SaveCalibration(const std::string& path, const Camera& camera) {
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::WRITE);
  } catch (const cv::Exception&) {
  }
  if (!fs.isOpened()) throw InputError(Where(path, 0, "cannot write calibration file"));
  fs << "image_width" << camera.width() << "image_height" << camera.height();
  cv::Mat K =
      (cv::Mat_<double>(3, 3) << camera.fx(), 0, camera.cx(), 0, camera.fy(), camera.cy(), 0, 0, 1);
  const Distortion& d = camera.distortion();
  cv::Mat D = (cv::Mat_<double>(1, 5) << d.k1, d.k2, d.p1, d.p2, d.k3);
  fs << "camera_matrix" << K << "distortion_coefficients" << D;
}

}  // namespace tribors::tools
