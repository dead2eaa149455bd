#pragma once
/// The four ViSP circle-grid images (`calibration/grid36-0[1-4].pgm`: 6 x 6 dark circles 30 mm
/// apart, 640x480) and their calibration, for the tests of `tribors calibrate` and its library.
/// Reads visp-images-data (GPL-2, not copied into the repository).

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "tests/support/test_paths.hpp"
#include "tools/calibrate/calibrate.hpp"

namespace tribors::test {

/// Image i of 1..4.
inline std::string VispGrid(int i) {
  return VispPath("calibration/grid36-0" + std::to_string(i) + ".pgm");
}

inline tools::Target VispGridTarget() {
  return {tools::TargetKind::kCircles, 6, 6, 0.03};
}

/// The grid found in all four images (a test failure for each image where it is not), then
/// calibrated with the default options.
inline tools::CalibrationFit VispGridFit() {
  std::vector<std::vector<cv::Point2f>> views;
  for (int i = 1; i <= 4; ++i) {
    std::vector<cv::Point2f> points;
    const bool found =
        tools::FindTarget(cv::imread(VispGrid(i), cv::IMREAD_GRAYSCALE), VispGridTarget(), &points);
    EXPECT_TRUE(found) << VispGrid(i);
    if (found) views.push_back(points);
  }
  return tools::CalibrateIntrinsics(views, VispGridTarget(), {640, 480}, {});
}

}  // namespace tribors::test
