#include "tools/common/calibration.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "tests/fuzz/calibration_document.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/common/error.hpp"
#include "tools/common/opencv_storage.hpp"

namespace tribors::tools {
namespace {

using test::DataPath;

std::string WriteFile(const std::string& name, const std::string& text) {
  const std::string path = test::TempDir() + "/" + name;
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

std::string ErrorOf(const std::string& path) {
  try {
    LoadCalibration(path);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Calibration, LoadsTheViSPCubeCalibration) {
  const Camera cam = LoadCalibration(DataPath("visp-cube/camera.yaml"));
  EXPECT_EQ(cam.width(), 640);
  EXPECT_EQ(cam.height(), 480);
  EXPECT_DOUBLE_EQ(cam.fx(), 547.7367575);
  EXPECT_DOUBLE_EQ(cam.fy(), 542.0744058);
  EXPECT_DOUBLE_EQ(cam.cx(), 338.7036994);
  EXPECT_DOUBLE_EQ(cam.cy(), 234.5083345);
  EXPECT_TRUE(cam.distortion().is_zero());
}

TEST(Calibration, LoadsDistortionAndRoundTrips) {
  const Camera cam = LoadCalibration(DataPath("calib/distorted.yaml"));
  EXPECT_DOUBLE_EQ(cam.distortion().k1, -0.21);
  EXPECT_DOUBLE_EQ(cam.distortion().k3, -0.015);
  EXPECT_DOUBLE_EQ(cam.distortion().p2, -0.0007);
  const std::string out = test::TempDir() + "/calib_roundtrip.yaml";
  SaveCalibration(out, cam);
  const Camera again = LoadCalibration(out);
  EXPECT_DOUBLE_EQ(again.fx(), cam.fx());
  EXPECT_DOUBLE_EQ(again.cy(), cam.cy());
  EXPECT_DOUBLE_EQ(again.distortion().p1, cam.distortion().p1);
  EXPECT_EQ(again.width(), cam.width());
}

TEST(Calibration, BadFilesGiveOneLineErrorsNamingFileAndField) {
  struct Case {
    const char* file;
    const char* field;
  };
  for (const Case& c :
       {Case{"calib/missing_matrix.yaml", "camera_matrix"},
        Case{"calib/bad_matrix.yaml", "camera_matrix"},
        Case{"calib/negative_focal.yaml", "camera_matrix"},
        Case{"calib/bad_width.yaml", "image_width"}, Case{"calib/not_yaml.yaml", "not an OpenCV"},
        Case{"calib/does_not_exist.yaml", "no such"}}) {
    const std::string msg = ErrorOf(DataPath(c.file));
    EXPECT_NE(msg.find(c.file), std::string::npos) << msg;
    EXPECT_NE(msg.find(c.field), std::string::npos) << c.file << ": " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
}

// Inputs found by fuzzing (tests/fuzz/README.md): each was a crash (an exception escaping
// LoadCalibration, OpenCV allocating rows x cols from a bad size, OpenCV 4.6 dereferencing NULL
// on binary garbage) and must be a one-line InputError naming the file.
TEST(Calibration, FuzzFoundFilesAreInputErrors) {
  struct Case {
    const char* file;
    const char* what;
  };
  for (const Case& c : {Case{"calib/fuzz_top_level_not_a_mapping.yaml", "not an OpenCV"},
                        Case{"calib/fuzz_opencv_length_error.yaml", "not an OpenCV"},
                        Case{"calib/fuzz_rows_not_a_number.xml", "camera_matrix"},
                        Case{"calib/fuzz_nul_bytes_opencv_segv.yaml", "control character"}}) {
    const std::string msg = ErrorOf(DataPath(c.file));
    EXPECT_NE(msg.find(c.file), std::string::npos) << msg;
    EXPECT_NE(msg.find(c.what), std::string::npos) << c.file << ": " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
}

// OpenCV 4.6's YAML parser never returns on these (found by fuzzing it with raw text, stop 36):
// 18 bytes with a non-ASCII byte, and 42 ASCII bytes. tribors reads calibrations itself, so they
// are refused at once, naming the line (ctest's timeout would catch a hang).
TEST(Calibration, FilesThatHangOpenCvAreRefusedNamingTheLine) {
  for (const char* file : {"calib/opencv_hang_utf8.yaml", "calib/opencv_hang_ascii.yaml"}) {
    const std::string msg = ErrorOf(DataPath(file));
    EXPECT_NE(msg.find(std::string(file) + ":"), std::string::npos) << msg;
    EXPECT_NE(msg.find("not an OpenCV YAML file"), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
}

/// A file's text, the line its refusal must name, and what the message must say.
struct BadText {
  std::string text;
  int line;
  const char* what;
};

constexpr const char* kMatrix =
    "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
    "   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]\n";

TEST(Calibration, SyntaxErrorsNameTheLineAndWhatWasExpected) {
  const std::string good =
      std::string("%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n") + kMatrix;
  const std::vector<BadText> cases = {
      {good + "extra:\tvalue\n", 10, "a tab"},
      {good + "list: [ 1, 2\n", 11, "'[' without its ']' (opened on line 10)"},
      {good + "list: [ 1, 2 }\n", 10, "'}' closes a '['"},
      {good + "name: \"open\n", 10, "without its closing quote"},
      {good + "alias: *a\n", 10, "anchors and aliases"},
      {good + "text: |\n  a\n", 10, "multi-line text"},
      {good + "blob: !!binary |\n  AAAA\n", 10, "base64"},
      {good + "---\nimage_width: 1\n", 10, "a second document"},
      {good + "image_width: 641\n", 10, "key 'image_width' given twice (first at line 3)"},
      {good + "deep: " + std::string(17, '[') + std::string(17, ']') + "\n", 10,
       "nested deeper than 16"},
      {good + "      odd: 1\n", 10, "unexpected indentation"},
      {good + "other: 640abc\n", 10, "'640abc' is not a number"},
      {good + "other: 010\n", 10, "'010' has a leading zero"},
      {good + "other: 99999999999999999999\n", 10, "out of range"},
      {good + "no colon here\n", 10, "expected 'key: value'"},
      {good + "- item\n", 10, "a sequence item"},
      {"%YAML:2.0\nimage_width: 640\n", 1, "unsupported version"},
      {"<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_height>\n", 3,
       "</image_height> closes <image_width>"},
      {"<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n", 2,
       "<opencv_storage> without its </opencv_storage>"},
      {"<?xml version=\"1.0\"?>\n<!DOCTYPE x>\n<opencv_storage/>\n", 2, "DTD"},
      {"<?xml version=\"1.0\"?>\n<storage></storage>\n", 2, "expected <opencv_storage>"},
      {"<opencv_storage><a>1 &nbsp; 2</a></opencv_storage>", 1, "an entity '&nbsp;'"},
      {"{\n  \"image_width\": 640,\n  \"image_height\": ,\n}\n", 3, "syntax error (expected JSON)"},
      {"{\"a\": " + std::string(17, '[') + std::string(17, ']') + "}", 1, "nested deeper than 16"},
  };
  for (const BadText& c : cases) {
    const std::string path = WriteFile("syntax.yaml", c.text);
    const std::string msg = ErrorOf(path);
    EXPECT_NE(msg.find(path + ":" + std::to_string(c.line) + ": not an OpenCV "), std::string::npos)
        << c.text << "\n-> " << msg;
    EXPECT_NE(msg.find(c.what), std::string::npos) << c.text << "\n-> " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
}

TEST(Calibration, FieldErrorsNameTheirLine) {
  const std::string head = "%YAML:1.0\nimage_width: 640\nimage_height: 480\n";
  const std::vector<BadText> cases = {
      {"%YAML:1.0\nimage_width: \"640\"\nimage_height: 480\n" + std::string(kMatrix), 2,
       "image_width: expected an integer, got '640'"},
      {"%YAML:1.0\nimage_width: 640.5\nimage_height: 480\n" + std::string(kMatrix), 2,
       "image_width: expected an integer, got 640.5"},
      {head + "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: x\n   data: []\n", 7,
       "camera_matrix: dt: 'x' is not an element type"},
      {head + "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
              "   data: [ 500., 0., 320., 0., 500., 240., 0., 0., one ]\n",
       8, "camera_matrix: data value 9 is 'one' (expected a number)"},
      {head + "camera_matrix: !!opencv-nd-matrix\n   sizes: [3, 3]\n", 4,
       "expected an opencv-matrix, got a opencv-nd-matrix"},
      {head + "camera_matrix: [ 500., 0., 320. ]\n", 4,
       "expected an opencv-matrix, got a sequence"},
  };
  for (const BadText& c : cases) {
    const std::string path = WriteFile("fields.yaml", c.text);
    const std::string msg = ErrorOf(path);
    EXPECT_NE(msg.find(path + ":" + std::to_string(c.line) + ": "), std::string::npos)
        << c.text << "\n-> " << msg;
    EXPECT_NE(msg.find(c.what), std::string::npos) << c.text << "\n-> " << msg;
  }
}

// Finite values that no camera has were accepted (fx = 1e-30, cx = 1e9, k1 = 1e300), and a
// misspelt distortion key left the lens undistorted without a word.
TEST(Calibration, ImplausibleValuesAndMisspeltKeysAreRefused) {
  const std::string head = "%YAML:1.0\nimage_width: 640\nimage_height: 480\n";
  auto matrix = [](const char* data) {
    return std::string("camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n") +
           "   data: [ " + data + " ]\n";
  };
  const char* dist_k1 =
      "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n"
      "   dt: d\n   data: [ 1e300, 0., 0., 0., 0. ]\n";
  const char* typo =
      "distortion_coeffs: !!opencv-matrix\n   rows: 1\n   cols: 5\n"
      "   dt: d\n   data: [ -0.4, 0., 0., 0., 0. ]\n";
  const std::vector<BadText> cases = {
      {head + matrix("1e-30, 0., 320., 0., 1e-30, 240., 0., 0., 1."), 4,
       "camera_matrix: fx = 1e-30: expected 1 .. 100 x the image's larger side [px]"},
      {head + matrix("1e300, 0., 320., 0., 1e300, 240., 0., 0., 1."), 4,
       "camera_matrix: fx = 1e+300"},
      {head + matrix("500., 0., 320., 0., 50., 240., 0., 0., 1."), 4,
       "camera_matrix: fx / fy = 10: expected 0.2 .. 5"},
      {head + matrix("500., 0., 1e9, 0., 500., 240., 0., 0., 1."), 4,
       "camera_matrix: cx = 1e+09: expected within 5 image widths of the centre [px]"},
      {head + matrix("500., 0., 320., 0., 500., -1e9, 0., 0., 1."), 4,
       "camera_matrix: cy = -1e+09"},
      {head + matrix("500., 0., 320., 0., 500., 240., 0., 0., 1.") + dist_k1, 9,
       "distortion_coefficients: a coefficient = 1e+300: expected at most 1000 in size"},
      // A lens model that turns back inside the frame (each frame was rejected without a word).
      {head + matrix("500., 0., 320., 0., 500., 240., 0., 0., 1.") +
           "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n"
           "   dt: d\n   data: [ -5., 0., 0., 0., 0. ]\n",
       9,
       "distortion_coefficients: k1 = -5, k2 = 0, k3 = 0 fold the image over 86 px from the "
       "principal point, inside the frame (its corners lie 400 px out)"},
      {head + matrix("500., 0., 320., 0., 500., 240., 0., 0., 1.") + typo, 9,
       "unknown key 'distortion_coeffs' (expected distortion_coefficients"},
      // Other spellings the prefix test let through (the lens then read as undistorted).
      {head + matrix("500., 0., 320., 0., 500., 240., 0., 0., 1.") + "dist_coeffs: 1\n", 9,
       "unknown key 'dist_coeffs'"},
      {head + matrix("500., 0., 320., 0., 500., 240., 0., 0., 1.") + "Distortion_Coefficients: 1\n",
       9, "unknown key 'Distortion_Coefficients'"},
      {head + matrix("500., 0., 320., 0., 500., 240., 0., 0., 1.") + "CameraMatrix: 1\n", 9,
       "unknown key 'CameraMatrix'"},
      // OpenCV rounds and saturates into the element type: fx 547.7 as u8 became 255.
      {head + "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: u\n"
              "   data: [ 547.7, 0., 320., 0., 547.7, 240., 0., 0., 1. ]\n",
       8, "camera_matrix: data value 1 is 547.7, which dt u cannot hold"},
      {head + "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: i\n"
              "   data: [ 500.5, 0., 320., 0., 500., 240., 0., 0., 1. ]\n",
       8, "data value 1 is 500.5, which dt i cannot hold"},
  };
  for (const BadText& c : cases) {
    const std::string path = WriteFile("implausible.yaml", c.text);
    const std::string msg = ErrorOf(path);
    EXPECT_NE(msg.find(path + ":" + std::to_string(c.line) + ": "), std::string::npos)
        << c.text << "\n-> " << msg;
    EXPECT_NE(msg.find(c.what), std::string::npos) << c.text << "\n-> " << msg;
  }
  // Strong barrel distortion that stays one-to-one out to the corners is kept (k1 = -0.3 with a
  // compensating k2, as a wide-angle lens's fit gives).
  const std::string barrel = WriteFile(
      "barrel.yaml", head + matrix("500., 0., 320., 0., 500., 240., 0., 0., 1.") +
                         "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n"
                         "   dt: d\n   data: [ -0.3, 0.1, 0., 0., 0. ]\n");
  EXPECT_EQ(ErrorOf(barrel), "");
  // A region of a larger sensor keeps the sensor's principal point, off its own centre.
  const std::string roi =
      WriteFile("roi.yaml", head + matrix("2400., 0., 1224., 0., 2400., 1024., 0., 0., 1."));
  EXPECT_EQ(ErrorOf(roi), "");
}

void ExpectSameCamera(const Camera& a, const Camera& b, const std::string& what) {
  EXPECT_EQ(a.width(), b.width()) << what;
  EXPECT_EQ(a.height(), b.height()) << what;
  EXPECT_EQ(a.fx(), b.fx()) << what;
  EXPECT_EQ(a.fy(), b.fy()) << what;
  EXPECT_EQ(a.cx(), b.cx()) << what;
  EXPECT_EQ(a.cy(), b.cy()) << what;
  EXPECT_EQ(a.distortion().k1, b.distortion().k1) << what;
  EXPECT_EQ(a.distortion().k2, b.distortion().k2) << what;
  EXPECT_EQ(a.distortion().p1, b.distortion().p1) << what;
  EXPECT_EQ(a.distortion().p2, b.distortion().p2) << what;
  EXPECT_EQ(a.distortion().k3, b.distortion().k3) << what;
}

// What OpenCV writes (YAML, XML, JSON: cv::FileStorage picks the format by the file's extension)
// and what people write by hand all read as the same camera.
TEST(Calibration, ReadsWhatOpenCvWritesInEachFormatAndHandEditedForms) {
  const Camera ref = LoadCalibration(DataPath("calib/distorted.yaml"));
  for (const char* file : {"calib/distorted.xml", "calib/distorted.json"})  // by OpenCV 4.6
    ExpectSameCamera(LoadCalibration(DataPath(file)), ref, file);
  for (const char* ext : {"yaml", "xml", "json"}) {
    const std::string path = test::TempDir() + "/written." + ext;
    SaveCalibration(path, ref, "written by calibration_test");
    ExpectSameCamera(LoadCalibration(path), ref, path);
    EXPECT_STREQ(StorageFormat(std::string(
                     std::istreambuf_iterator<char>(*std::make_unique<std::ifstream>(path)), {})),
                 std::string(ext) == "yaml"  ? "YAML"
                 : std::string(ext) == "xml" ? "XML"
                                             : "JSON");
  }
  const std::string dist =
      "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
      "   data: [ -0.21, 0.08, 0.0012, -0.0007, -0.015 ]\n";
  const std::string k_flow =
      "camera_matrix: !!opencv-matrix { rows: 3, cols: 3, dt: d,\n"
      "    data: [ 1100.5, 0., 640.25, 0., 1098.0, 481.75, 0., 0., 1., ] }  # a trailing comma\n";
  const std::string k_block =
      "camera_matrix: !<tag:yaml.org,2002:opencv-matrix>\n  rows: 3\n  cols: 3\n  dt: \"d\"\n"
      "  data:\n    - 1100.5\n    - 0\n    - 640.25\n    - 0\n    - 1098.0\n    - 481.75\n"
      "    - 0\n    - 0\n    - 1\n";
  const std::vector<std::string> forms = {
      "# no %YAML line, comments\nimage_width: 1280   # px\nimage_height: 960\n" + k_flow + dist,
      "\xEF\xBB\xBF%YAML 1.0\n---\nimage_width: 1280\nimage_height: 960\n" + k_block + dist +
          "...\n# done\n",
      "%YAML:1.0\r\n---\r\nimage_width: 1280\r\nimage_height: 960\r\n" + k_flow + dist +
          "calibration_time: \"Thu Dec 24 12:00:00 2026\"\r\nnote: 'it''s fine'\r\n"
          "per_view_errors: !!opencv-matrix\r\n   rows: 2\r\n   cols: 1\r\n   dt: f\r\n"
          "   data: [ 0.1, 0.2 ]\r\n",
      "<?xml version=\"1.0\"?>\n<!-- by hand -->\n<opencv_storage>\n<image_width>1280</image_width>"
      "<image_height>960</image_height>\n<camera_matrix type_id='opencv-matrix'><rows>3</rows>"
      "<cols>3</cols><dt>d</dt><data>1100.5 0. 640.25\n 0. 1098.0 481.75 0. 0. 1.</data>"
      "</camera_matrix>\n<distortion_coefficients type_id=\"opencv-matrix\"><rows>1</rows>"
      "<cols>5</cols><dt>d</dt><data>-0.21 0.08 0.0012 -0.0007 -0.015</data>"
      "</distortion_coefficients>\n<views><_>1</_><_>\"a &amp; b\"</_></views>\n"
      "</opencv_storage>\n",
  };
  for (std::size_t i = 0; i < forms.size(); ++i) {
    const std::string path = WriteFile("form" + std::to_string(i) + ".yaml", forms[i]);
    try {
      ExpectSameCamera(LoadCalibration(path), ref, forms[i]);
    } catch (const InputError& e) {
      ADD_FAILURE() << forms[i] << "\n-> " << e.what();
    }
  }
}

// ROS's camera_info YAML, as camera_calibration writes it: untagged matrices without dt, and a
// distortion_model; plumb_bob (and rational_polynomial with k4..k6 zero) is OpenCV's model.
TEST(Calibration, ReadsRosCameraInfoFiles) {
  const Camera ref = LoadCalibration(DataPath("calib/distorted.yaml"));
  const std::string ros =
      "image_width: 1280\nimage_height: 960\ncamera_name: line1\ncamera_matrix:\n  rows: 3\n"
      "  cols: 3\n  data: [1100.5, 0, 640.25, 0, 1098.0, 481.75, 0, 0, 1]\n"
      "distortion_model: MODEL\ndistortion_coefficients:\n  rows: 1\n  cols: COLS\n"
      "  data: [-0.21, 0.08, 0.0012, -0.0007, -0.015EXTRA]\n"
      "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
      "projection_matrix:\n  rows: 3\n  cols: 4\n"
      "  data: [1100.5, 0, 640.25, 0, 0, 1098.0, 481.75, 0, 0, 0, 1, 0]\n";
  auto file = [&](const std::string& model, const std::string& cols, const std::string& extra) {
    std::string t = ros;
    t.replace(t.find("MODEL"), 5, model);
    t.replace(t.find("COLS"), 4, cols);
    t.replace(t.find("EXTRA"), 5, extra);
    return WriteFile("ros_" + model + ".yaml", t);
  };
  ExpectSameCamera(LoadCalibration(file("plumb_bob", "5", "")), ref, "plumb_bob");
  ExpectSameCamera(LoadCalibration(file("rational_polynomial", "8", ", 0, 0, 0")), ref,
                   "rational_polynomial");
  EXPECT_THAT(ErrorOf(file("rational_polynomial", "8", ", 0.1, 0, 0")),
              ::testing::HasSubstr("value 6 is not zero"));
  const std::string path = file("equidistant", "5", "");
  EXPECT_EQ(ErrorOf(path),
            path +
                ":8: distortion_model: 'equidistant' is not supported (expected plumb_bob: k1 "
                "k2 p1 p2 k3, the OpenCV model)");
}

// The same calibration read by OpenCV's FileStorage, as LoadCalibration did before stop 36: the
// reference for what a well-formed file means. nullopt when OpenCV or the checks refuse it.
std::optional<Camera> ReadWithOpenCv(const std::string& path) {
  try {
    cv::FileStorage fs(path, cv::FileStorage::READ);
    if (!fs.isOpened()) return std::nullopt;
    const cv::FileNode w = fs["image_width"], h = fs["image_height"];
    if (!w.isInt() || !h.isInt()) return std::nullopt;
    auto matrix = [&](const char* key) -> std::optional<cv::Mat> {
      const cv::FileNode n = fs[key];
      if (!n.isMap()) return std::nullopt;
      const cv::FileNode rows = n["rows"], cols = n["cols"], data = n["data"];
      if (!rows.isInt() || !cols.isInt() || static_cast<int>(rows) < 1 ||
          static_cast<int>(rows) > 16 || static_cast<int>(cols) < 1 ||
          static_cast<int>(cols) > 16 || !data.isSeq() ||
          data.size() != static_cast<std::size_t>(static_cast<int>(rows) * static_cast<int>(cols)))
        return std::nullopt;
      cv::Mat m;
      n >> m;
      if (m.empty() || m.channels() != 1) return std::nullopt;
      m.convertTo(m, CV_64F);
      return m;
    };
    const std::optional<cv::Mat> K = matrix("camera_matrix");
    if (!K || K->rows != 3 || K->cols != 3) return std::nullopt;
    const cv::Mat& k = *K;
    if (k.at<double>(0, 1) != 0 || k.at<double>(1, 0) != 0 || k.at<double>(2, 0) != 0 ||
        k.at<double>(2, 1) != 0 || k.at<double>(2, 2) != 1)
      return std::nullopt;
    Distortion d;
    if (!fs["distortion_coefficients"].empty()) {
      const std::optional<cv::Mat> D = matrix("distortion_coefficients");
      if (!D || !(D->rows == 1 || D->cols == 1) || D->total() < 4) return std::nullopt;
      const double* v = D->ptr<double>();
      d.k1 = v[0];
      d.k2 = v[1];
      d.p1 = v[2];
      d.p2 = v[3];
      if (D->total() > 4) d.k3 = v[4];
      for (std::size_t i = 5; i < D->total(); ++i)
        if (v[i] != 0) return std::nullopt;
    }
    Camera cam(static_cast<int>(w), static_cast<int>(h), k.at<double>(0, 0), k.at<double>(1, 1),
               k.at<double>(0, 2), k.at<double>(1, 2), d);
    if (!cam.IsValid(nullptr) || !CameraImplausibility(cam).empty()) return std::nullopt;
    return cam;
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

/// Bytes for fuzz::calibration::Generate: mostly plausible entries, some of each wrong kind.
std::vector<std::uint8_t> RandomDocumentBytes(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<std::uint8_t> b;
  auto i32 = [&](std::int32_t v) {
    for (int i = 0; i < 4; ++i)
      b.push_back(static_cast<std::uint8_t>(static_cast<std::uint32_t>(v) >> (8 * i)));
  };
  auto f64 = [&](double v) {
    std::uint64_t x;
    std::memcpy(&x, &v, 8);
    for (int i = 0; i < 8; ++i)
      b.push_back(static_cast<std::uint8_t>(x >> (8 * i)));
  };
  const double specials[] = {0.0, -0.0,  1.0,       1e-320,       1e308,   -1e-300,
                             0.1, 640.0, 1.0 / 3.0, std::nan(""), INFINITY};
  auto value = [&](double typical) {
    const double r = u(rng);
    if (r < 0.1) return specials[rng() % 11];
    if (r < 0.5) return std::round(typical);
    return typical * (0.5 + u(rng));
  };
  // YAML or XML; one in 16 with a top-level sequence
  b.push_back(static_cast<std::uint8_t>(rng() % 16 == 0 ? 6 + rng() % 2 : rng() % 2));
  std::vector<int> keys = {0, 1, 2, 3};
  if (u(rng) < 0.3) keys.push_back(4);
  if (u(rng) < 0.1) keys.push_back(static_cast<int>(rng() % 4));  // a key twice
  if (u(rng) < 0.1) keys.erase(keys.begin() + static_cast<long>(rng() % keys.size()));
  std::shuffle(keys.begin(), keys.end(), rng);
  for (const int key : keys) {
    b.push_back(static_cast<std::uint8_t>(key));
    const bool wrong = u(rng) < 0.07;
    if (key <= 1) {  // a size
      const int kind = wrong ? static_cast<int>(rng() % 7) : 0;
      b.push_back(static_cast<std::uint8_t>(kind));
      if (kind == 0)
        i32(u(rng) < 0.1 ? static_cast<std::int32_t>(rng()) : 200 + static_cast<int>(rng() % 2000));
      if (kind == 1) f64(value(640));
      if (kind == 3) {
        b.push_back(2);
        f64(1);
        f64(2);
      }
      if (kind == 5 || kind == 6) b.push_back(static_cast<std::uint8_t>(rng()));
      continue;
    }
    b.push_back(wrong ? static_cast<std::uint8_t>(rng() % 7) : 5);
    if (b.back() != 5) {
      if (b.back() == 0) i32(3);
      if (b.back() == 1) f64(3);
      if (b.back() == 3) b.push_back(0);
      if (b.back() == 6) b.push_back(3);
      continue;
    }
    const bool k = key == 2;
    const int rows = k ? (u(rng) < 0.9 ? 3 : static_cast<int>(rng() % 5)) : 1;
    const int cols = k ? (u(rng) < 0.9 ? 3 : static_cast<int>(rng() % 5))
                       : (u(rng) < 0.8 ? 5 : static_cast<int>(rng() % 10));
    const int dt = u(rng) < 0.7 ? 0 : static_cast<int>(rng() % 9);
    const int delta = u(rng) < 0.9 ? 2 : static_cast<int>(rng() % 5);
    b.insert(b.end(), {static_cast<std::uint8_t>(rows), static_cast<std::uint8_t>(cols),
                       static_cast<std::uint8_t>(dt), static_cast<std::uint8_t>(delta)});
    const int channels = dt == 4 ? 3 : dt == 5 ? 2 : 1;
    for (int i = 0; i < rows * cols * channels + delta - 2; ++i) {
      if (k) {
        const double typical[9] = {547.7, 0, 320.5, 0, 542.1, 240.25, 0, 0, 1};
        f64(i < 9 && u(rng) < 0.99 ? typical[i] : value(100));
      } else {
        f64(i >= 5 && u(rng) < 0.8 ? 0.0 : value(0.05));
      }
    }
  }
  b.push_back(5);
  return b;
}

// The reader agrees with OpenCV's on every well-formed document: 4,000 generated YAML and XML
// files (right and wrong keys, kinds, sizes, element types, NaN, infinities, subnormals), each
// accepted by both with the same camera or refused by both. Only a key given twice differs on
// purpose: OpenCV reads one of them, tribors refuses the file.
TEST(Calibration, AgreesWithOpenCvsReaderOnGeneratedDocuments) {
  std::mt19937 rng(36);
  int accepted = 0, refused = 0, twice = 0, unstorable = 0;
  for (int i = 0; i < 4000; ++i) {
    const std::vector<std::uint8_t> bytes = RandomDocumentBytes(rng);
    const std::string text = fuzz::calibration::Generate(bytes.data(), bytes.size());
    const std::string path = WriteFile((bytes[0] & 1) != 0 ? "doc.xml" : "doc.yaml", text);
    const std::optional<Camera> opencv = ReadWithOpenCv(path);
    std::optional<Camera> ours;
    std::string why;
    try {
      ours = LoadCalibration(path);
    } catch (const InputError& e) {
      why = e.what();
    }
    if (why.find("given twice") != std::string::npos) {
      ++twice;
      continue;
    }
    // OpenCV rounds and saturates a value into an integer element type; tribors refuses it.
    if (why.find("cannot hold") != std::string::npos) {
      ++unstorable;
      continue;
    }
    ASSERT_EQ(ours.has_value(), opencv.has_value()) << text << "\n-> " << why;
    if (ours) {
      ExpectSameCamera(*ours, *opencv, text);
      ++accepted;
    } else {
      ++refused;
    }
  }
  std::printf(
      "generated documents: %d accepted, %d refused by both; %d with a key twice, %d with a value "
      "its dt cannot hold\n",
      accepted, refused, twice, unstorable);
  // Both kinds well represented (987 / 2,653 with seed 36 since implausible cameras, random
  // matrix values among them, are refused by both; 690 / 2,324 since stop 43, when a value that
  // an integer dt cannot hold, 626 of them, is refused).
  EXPECT_GT(accepted, 600);
  EXPECT_GT(refused, 1000);
}

}  // namespace
}  // namespace tribors::tools
