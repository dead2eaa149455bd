#include "tools/common/calibration.hpp"

#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/core.hpp>
#include <string>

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

/// Largest rows or cols of a calibration matrix (K is 3x3, distortion at most 1x14).
constexpr int kMaxMatrixSide = 16;

cv::Mat ReadMatrix(const cv::FileStorage& fs, const std::string& path, const char* key) {
  const cv::FileNode n = fs[key];
  if (n.empty())
    throw InputError(Where(path, 0, std::string(key) + ": missing (expected an opencv-matrix)"));
  // The sizes are checked here, before OpenCV allocates rows x cols from whatever the file says.
  if (!n.isMap())
    throw InputError(Where(path, 0, std::string(key) + ": expected an opencv-matrix"));
  const cv::FileNode rows = n["rows"], cols = n["cols"], data = n["data"];
  if (!rows.isInt() || !cols.isInt() || static_cast<int>(rows) < 1 ||
      static_cast<int>(rows) > kMaxMatrixSide || static_cast<int>(cols) < 1 ||
      static_cast<int>(cols) > kMaxMatrixSide)
    throw InputError(Where(path, 0,
                           std::string(key) + ": expected an opencv-matrix with rows and cols 1.." +
                               std::to_string(kMaxMatrixSide)));
  if (!data.isSeq() ||
      data.size() != static_cast<std::size_t>(static_cast<int>(rows) * static_cast<int>(cols)))
    throw InputError(Where(path, 0, std::string(key) + ": expected rows x cols values in data"));
  cv::Mat m;
  try {
    n >> m;
  } catch (const cv::Exception&) {
    throw InputError(Where(path, 0, std::string(key) + ": expected an opencv-matrix"));
  }
  if (m.empty()) throw InputError(Where(path, 0, std::string(key) + ": expected an opencv-matrix"));
  if (m.channels() != 1)
    throw InputError(Where(path, 0, std::string(key) + ": expected a one-channel opencv-matrix"));
  m.convertTo(m, CV_64F);
  return m;
}

/// Largest calibration file [bytes] (a real one is well under 1 KiB).
constexpr std::uintmax_t kMaxCalibrationBytes = 1 << 20;

/// YAML and XML are text: no control characters but tab, LF and CR. Checked before OpenCV sees
/// the file, because OpenCV 4.6's parsers crash on some binary garbage (a NULL dereference in
/// FileStorage::open on a file starting "<?xml" followed by NUL bytes, found by
/// tests/fuzz/calibration_fuzz.cpp; the same text without the control bytes is refused cleanly).
void CheckText(const std::string& path) {
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) throw InputError(Where(path, 0, "cannot read: " + ec.message()));
  if (size > kMaxCalibrationBytes)
    throw InputError(Where(path, 0,
                           "file of " + std::to_string(size) + " bytes, larger than " +
                               std::to_string(kMaxCalibrationBytes) +
                               " (expected an OpenCV YAML/XML calibration)"));
  std::ifstream in(path, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.good() && !in.eof()) throw InputError(Where(path, 0, "cannot read"));
  int line = 1;
  for (const char c : text) {
    const auto u = static_cast<unsigned char>(c);
    if (u == '\n') ++line;
    if (u < 0x20 && u != '\t' && u != '\n' && u != '\r') {
      char hex[8];
      std::snprintf(hex, sizeof hex, "0x%02x", u);
      throw InputError(
          Where(path, line,
                std::string("control character ") + hex + " (expected OpenCV YAML/XML text)"));
    }
  }
}

Camera ReadCalibration(const std::string& path) {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_AUTO))
      throw InputError(Where(path, 0, "cannot open (expected OpenCV YAML/XML calibration)"));
  } catch (const InputError&) {
    throw;
  } catch (const cv::Exception& e) {
    std::string msg = e.err;
    throw InputError(Where(path, 0, "not an OpenCV YAML/XML file: " + msg));
  } catch (const std::exception& e) {
    // OpenCV 4.6's YAML parser also throws standard exceptions on some garbage (std::length_error
    // from a string of negative length, found by tests/fuzz/calibration_fuzz.cpp).
    throw InputError(Where(path, 0, std::string("not an OpenCV YAML/XML file: ") + e.what()));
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

}  // namespace

Camera LoadCalibration(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw InputError(Where(path, 0, "no such calibration file"));
  CheckText(path);
  // OpenCV reports files it can parse but not navigate (a top level that is not a mapping, a
  // node of the wrong kind) with cv::Exception from FileStorage/FileNode; those are bad input too.
  try {
    return ReadCalibration(path);
  } catch (const cv::Exception& e) {
    throw InputError(Where(path, 0, "not an OpenCV YAML/XML calibration: " + e.err));
  }
}

void SaveCalibration(const std::string& path, const Camera& camera, const std::string& comment) {
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::WRITE);
  } catch (const cv::Exception&) {
  }
  if (!fs.isOpened()) throw InputError(Where(path, 0, "cannot write calibration file"));
  if (!comment.empty()) fs.writeComment(comment);
  fs << "image_width" << camera.width() << "image_height" << camera.height();
  fs << "camera_matrix" << CameraMatrix(camera) << "distortion_coefficients"
     << DistortionVector(camera);
}

cv::Mat CameraMatrix(const Camera& camera) {
  return (cv::Mat_<double>(3, 3) << camera.fx(), 0, camera.cx(), 0, camera.fy(), camera.cy(), 0, 0,
          1);
}

cv::Mat DistortionVector(const Camera& camera) {
  const Distortion& d = camera.distortion();
  return (cv::Mat_<double>(1, 5) << d.k1, d.k2, d.p1, d.p2, d.k3);
}

std::string ImageSizeMismatch(const cv::Mat& image, const Camera& camera) {
  if (image.cols == camera.width() && image.rows == camera.height()) return {};
  return "image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
         ", the calibration expects " + std::to_string(camera.width()) + "x" +
         std::to_string(camera.height());
}

}  // namespace tribors::tools
