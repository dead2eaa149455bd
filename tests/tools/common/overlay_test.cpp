#include "tools/common/overlay.hpp"

#include <gtest/gtest.h>

namespace tribors::tools {
namespace {

// A search region is outlined in yellow on the overlay; without one nothing is drawn there.
TEST(Overlay, OutlinesTheSearchRegion) {
  const cv::Mat grey(120, 160, CV_8UC1, cv::Scalar(0));
  const cv::Mat plain = DrawRecognitionOverlay(grey, {}, {}, false, "");
  const cv::Mat outlined = DrawRecognitionOverlay(grey, {}, {}, false, "", {40, 30, 80, 60});
  const cv::Vec3b yellow(0, 210, 255), black(0, 0, 0);
  for (const cv::Point p :
       {cv::Point(40, 50), cv::Point(119, 50), cv::Point(60, 30), cv::Point(60, 89)}) {
    EXPECT_EQ(outlined.at<cv::Vec3b>(p), yellow) << p;
    EXPECT_EQ(plain.at<cv::Vec3b>(p), black) << p;
  }
  EXPECT_EQ(outlined.at<cv::Vec3b>(60, 80), black);   // inside (row 60, column 80)
  EXPECT_EQ(outlined.at<cv::Vec3b>(50, 120), black);  // one past the right edge
}

}  // namespace
}  // namespace tribors::tools
