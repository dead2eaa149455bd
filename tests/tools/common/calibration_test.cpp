#include "tools/common/calibration.hpp"

#include <gtest/gtest.h>

#include "tests/support/test_paths.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools {
namespace {

using test::DataPath;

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

}  // namespace
}  // namespace tribors::tools
