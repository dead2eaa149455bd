#include "tools/common/calibration.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <opencv2/core.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "core/util/printable.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/common/opencv_storage.hpp"

namespace tribors::tools {
namespace {

using Kind = StorageNode::Kind;

[[noreturn]] void Fail(const std::string& path, const StorageNode* at, const std::string& what) {
  throw InputError(Where(path, at != nullptr ? at->line : 0, what));
}

/// What a value is, for messages: `a string 'wide'`, `a sequence`.
std::string Describe(const StorageNode& n) {
  switch (n.kind) {
    case Kind::kInt:
    case Kind::kReal:
      return n.text.empty() ? "a number" : n.text;
    case Kind::kString:
      return QuotedStart(n.text);
    case Kind::kSeq:
      return "a sequence";
    case Kind::kMap:
      return "a mapping";
  }
  return "?";
}

int ReadInt(const StorageNode& root, const std::string& path, const char* key) {
  const StorageNode* n = root.Find(key);
  if (n == nullptr) Fail(path, nullptr, std::string(key) + ": missing (expected an integer)");
  if (n->kind != Kind::kInt)
    Fail(path, n, std::string(key) + ": expected an integer, got " + Describe(*n));
  if (n->integer < std::numeric_limits<int>::min() || n->integer > std::numeric_limits<int>::max())
    Fail(path, n, std::string(key) + ": " + n->text + " is out of range");
  return static_cast<int>(n->integer);
}

/// Largest rows or cols of a calibration matrix (K is 3x3, distortion at most 1x14).
constexpr int kMaxMatrixSide = 16;

struct Matrix {
  int rows = 0, cols = 0;
  std::vector<double> v;  ///< row-major
  [[nodiscard]] double at(int r, int c) const { return v[static_cast<std::size_t>(r * cols + c)]; }
};

/// `value` stored as OpenCV stores it in a matrix of element type `dt` (u c w s i f d), read back
/// as a double: integer types round and saturate, f rounds to float.
double AsStored(char dt, double value) {
  switch (dt) {
    case 'u':
      return cv::saturate_cast<std::uint8_t>(value);
    case 'c':
      return cv::saturate_cast<std::int8_t>(value);
    case 'w':
      return cv::saturate_cast<std::uint16_t>(value);
    case 's':
      return cv::saturate_cast<std::int16_t>(value);
    case 'i':
      return cv::saturate_cast<int>(value);
    case 'f':
      return static_cast<double>(static_cast<float>(value));
    default:
      return value;
  }
}

Matrix ReadMatrix(const StorageNode& root, const std::string& path, const char* key) {
  const std::string k = key;
  const StorageNode* n = root.Find(key);
  if (n == nullptr) Fail(path, nullptr, k + ": missing (expected an opencv-matrix)");
  if (n->kind != Kind::kMap) Fail(path, n, k + ": expected an opencv-matrix, got " + Describe(*n));
  if (!n->tag.empty() && n->tag != "opencv-matrix")
    Fail(path, n, k + ": expected an opencv-matrix, got a " + EscapeControl(n->tag));
  // The sizes are checked before anything is sized from what the file says.
  const StorageNode* rows = n->Find("rows");
  const StorageNode* cols = n->Find("cols");
  auto side_ok = [](const StorageNode* s) {
    return s != nullptr && s->kind == Kind::kInt && s->integer >= 1 && s->integer <= kMaxMatrixSide;
  };
  if (!side_ok(rows) || !side_ok(cols))
    Fail(path, n,
         k + ": expected an opencv-matrix with rows and cols 1.." + std::to_string(kMaxMatrixSide));
  const StorageNode* dt = n->Find("dt");
  // ROS's camera_info YAML (camera_calibration's output) writes matrices as untagged mappings of
  // rows, cols and data, without dt: the values are doubles.
  const bool ros = dt == nullptr && n->tag.empty();
  if (!ros && (dt == nullptr || dt->kind != Kind::kString || dt->text.empty()))
    Fail(path, dt != nullptr ? dt : n, k + ": dt: missing (expected an element type such as d)");
  std::string_view type = ros ? std::string_view("d") : std::string_view(dt->text);
  int channels = 1;
  if (type.size() > 1 && type[0] >= '1' && type[0] <= '9') {
    channels = type[0] - '0';
    type.remove_prefix(1);
  }
  if (type.size() != 1 || std::string_view("ucwsifd").find(type[0]) == std::string_view::npos)
    Fail(path, dt,
         k + ": dt: " + Describe(*dt) + " is not an element type (expected u, c, w, s, i, f or d)");
  if (channels != 1) Fail(path, dt, k + ": expected a one-channel opencv-matrix");
  Matrix m;
  m.rows = static_cast<int>(rows->integer);
  m.cols = static_cast<int>(cols->integer);
  const StorageNode* data = n->Find("data");
  if (data == nullptr || data->kind != Kind::kSeq ||
      data->children.size() != static_cast<std::size_t>(m.rows * m.cols))
    Fail(path, data != nullptr ? data : n, k + ": expected rows x cols values in data");
  for (std::size_t i = 0; i < data->children.size(); ++i) {
    const StorageNode& item = data->children[i];
    if (!item.IsNumber())
      Fail(path, &item,
           k + ": data value " + std::to_string(i + 1) + " is " + Describe(item) +
               " (expected a number)");
    // OpenCV would round and saturate it into the element type: fx 547.7 as `dt: u` became
    // 255, silently (a far-off camera, every frame rejected).
    const double stored = AsStored(type[0], item.real);
    if (!(stored == item.real || (type[0] == 'f' && std::isfinite(stored) &&
                                  std::abs(stored - item.real) <= 1e-6 * std::abs(item.real))))
      Fail(path, &item,
           k + ": data value " + std::to_string(i + 1) + " is " + Describe(item) + ", which dt " +
               std::string(1, type[0]) + " cannot hold (expected dt d for a calibration)");
    m.v.push_back(stored);
  }
  return m;
}

/// Largest calibration file [bytes] (a real one is well under 1 KiB).
constexpr std::uintmax_t kMaxCalibrationBytes = 1 << 20;

/// The file's text. YAML, XML and JSON are text: no control characters but tab, LF and CR (a
/// NUL or other binary byte is refused here with its line, before any parser sees it).
std::string ReadText(const std::string& path) {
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
  return text;
}

Camera ReadCalibration(const std::string& path, const std::string& text) {
  const StorageNode root = ReadStorage(text, path);
  const char* format = StorageFormat(text);
  if (root.kind != Kind::kMap)
    Fail(path, &root,
         std::string("not an OpenCV ") + format +
             " calibration: the top level is not a mapping of keys (expected image_width, ...)");
  const int width = ReadInt(root, path, "image_width");
  const int height = ReadInt(root, path, "image_height");
  const Matrix K = ReadMatrix(root, path, "camera_matrix");
  const StorageNode* k_node = root.Find("camera_matrix");
  if (K.rows != 3 || K.cols != 3)
    Fail(path, k_node,
         "camera_matrix: expected 3x3, got " + std::to_string(K.rows) + "x" +
             std::to_string(K.cols));
  if (K.at(0, 1) != 0.0 || K.at(1, 0) != 0.0 || K.at(2, 0) != 0.0 || K.at(2, 1) != 0.0 ||
      K.at(2, 2) != 1.0)
    Fail(path, k_node, "camera_matrix: expected [fx 0 cx; 0 fy cy; 0 0 1] (no skew)");
  // ROS: plumb_bob is k1 k2 p1 p2 k3; rational_polynomial adds k4 k5 k6 (checked to be zero below).
  if (const StorageNode* model = root.Find("distortion_model");
      model != nullptr && !(model->kind == Kind::kString &&
                            (model->text == "plumb_bob" || model->text == "rational_polynomial")))
    Fail(path, model,
         "distortion_model: " + Describe(*model) +
             " is not supported (expected plumb_bob: k1 k2 p1 p2 k3, the OpenCV model)");
  Distortion d;
  if (const StorageNode* d_node = root.Find("distortion_coefficients"); d_node != nullptr) {
    const Matrix D = ReadMatrix(root, path, "distortion_coefficients");
    const int n = static_cast<int>(D.v.size());
    if (!(D.rows == 1 || D.cols == 1) || n < 4)
      Fail(path, d_node, "distortion_coefficients: expected a vector of 4, 5 or more values");
    d.k1 = D.v[0];
    d.k2 = D.v[1];
    d.p1 = D.v[2];
    d.p2 = D.v[3];
    if (n > 4) d.k3 = D.v[4];
    for (int i = 5; i < n; ++i)
      if (D.v[static_cast<std::size_t>(i)] != 0.0)
        Fail(path, d_node,
             "distortion_coefficients: value " + std::to_string(i + 1) +
                 " is not zero (only k1 k2 p1 p2 k3 are supported)");
  }
  // A misspelt key (`distortion_coeffs`, `dist_coeffs`, `Distortion_Coefficients`) left the lens
  // without distortion, silently. Other keys (calibration dates, reprojection errors, ROS's
  // rectification and projection matrices) are left alone.
  auto looks_like_ours = [](std::string key) {
    for (char& c : key)
      c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return key.rfind("dist", 0) == 0 || key.find("distort") != std::string::npos ||
           key.rfind("camera_mat", 0) == 0 || key.rfind("cameramat", 0) == 0;
  };
  for (const StorageNode& e : root.children)
    if (e.key != "distortion_coefficients" && e.key != "distortion_model" &&
        e.key != "camera_matrix" && looks_like_ours(e.key))
      Fail(path, &e,
           "unknown key '" + EscapeControl(e.key) +
               "' (expected distortion_coefficients, distortion_model or camera_matrix)");
  Camera cam(width, height, K.at(0, 0), K.at(1, 1), K.at(0, 2), K.at(1, 2), d);
  std::string why;
  if (!cam.IsValid(&why)) throw InputError(Where(path, 0, why));
  if (const std::string odd = CameraImplausibility(cam); !odd.empty())
    Fail(path, odd.rfind("distortion", 0) == 0 ? root.Find("distortion_coefficients") : k_node,
         odd);
  return cam;
}

}  // namespace

std::string CameraImplausibility(const Camera& cam) {
  // Finite but no camera's: a focal length below 1 px or over 100 x the image's side, pixels
  // more than 5:1 out of square, a principal point over 5 image sides from the centre (a region
  // of a larger sensor keeps its own), distortion coefficients over 1000.
  const double fx = cam.fx(), fy = cam.fy(), cx = cam.cx(), cy = cam.cy();
  const double w = cam.width(), h = cam.height(), side = std::max(w, h);
  char text[300];
  auto say = [&](const char* what, double value, const char* expected) {
    std::snprintf(text, sizeof text, "%s = %g: expected %s", what, value, expected);
    return std::string(text);
  };
  if (fx < 1 || fx > 100 * side)
    return say("camera_matrix: fx", fx, "1 .. 100 x the image's larger side [px]");
  if (fy < 1 || fy > 100 * side)
    return say("camera_matrix: fy", fy, "1 .. 100 x the image's larger side [px]");
  if (fx / fy > 5 || fy / fx > 5) return say("camera_matrix: fx / fy", fx / fy, "0.2 .. 5");
  if (std::abs(cx - 0.5 * w) > 5.0 * w)
    return say("camera_matrix: cx", cx, "within 5 image widths of the centre [px]");
  if (std::abs(cy - 0.5 * h) > 5.0 * h)
    return say("camera_matrix: cy", cy, "within 5 image heights of the centre [px]");
  const Distortion& d = cam.distortion();
  for (const double k : {d.k1, d.k2, d.p1, d.p2, d.k3})
    if (std::abs(k) > 1000)
      return say("distortion_coefficients: a coefficient", k, "at most 1000 in size");
  // The radial part must map each ray to one radius out to the frame's corners: r (1 + k1 r^2 +
  // k2 r^4 + k3 r^6) growing with r. k1 = -5 turned back 94 px from the centre, and the
  // undistortion sent corner pixels to the other side of the image: every frame a reject.
  double corner = 0;  // the largest distorted radius in the frame, normalized
  for (const double x : {0.0, w - 1})
    for (const double y : {0.0, h - 1})
      corner = std::max(corner, std::hypot((x - cx) / fx, (y - cy) / fy));
  for (double r = 0; r <= 10; r += 1e-3) {
    const double r2 = r * r;
    const double radius = r * (1 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3)));
    if (radius >= corner) break;
    if (1 + r2 * (3 * d.k1 + r2 * (5 * d.k2 + r2 * 7 * d.k3)) <= 0) {
      std::snprintf(text, sizeof text,
                    "distortion_coefficients: k1 = %g, k2 = %g, k3 = %g fold the image over %.0f "
                    "px from the principal point, inside the frame (its corners lie %.0f px "
                    "out): expected a lens that maps each ray once",
                    d.k1, d.k2, d.k3, radius * fx, corner * fx);
      return text;
    }
  }
  return {};
}

Camera LoadCalibration(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    const std::string why = NotARegularFile(path);
    throw InputError(Where(path, 0, why.empty() ? "no such calibration file" : why));
  }
  return ReadCalibration(path, ReadText(path));
}

void SaveCalibration(const std::string& path, const Camera& camera, const std::string& comment) {
  // Built in memory in the format the name asks for (.yaml, .yml, .xml, .json), then written
  // whole and checked: a full disk or a device path is an error, not a half-written file.
  const std::string ext = std::filesystem::path(path).extension().string();
  cv::FileStorage fs;
  try {
    fs.open(ext.empty() ? ".yaml" : ext, cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  } catch (const cv::Exception&) {
  }
  if (!fs.isOpened()) throw InputError(Where(path, 0, "cannot write calibration file"));
  if (!comment.empty()) fs.writeComment(comment);
  fs << "image_width" << camera.width() << "image_height" << camera.height();
  fs << "camera_matrix" << CameraMatrix(camera) << "distortion_coefficients"
     << DistortionVector(camera);
  const std::string text = fs.releaseAndGetString();
  WriteFileWhole(path, text.data(), text.size(), "calibration file");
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
