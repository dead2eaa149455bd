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

// Segments and pieces of a recognizer that bins by k are drawn where they lie in the frame:
// binned pixel u is the centre of frame pixels k u .. k u + k - 1.
TEST(Overlay, BinnedCoordinatesAreDrawnAtTheirFramePixels) {
  EXPECT_EQ(FramePoint(10, 4, 1), cv::Point2d(10, 4));
  EXPECT_EQ(FramePoint(10, 4, 2), cv::Point2d(20.5, 8.5));
  EXPECT_EQ(FramePoint(0, 0, 3), cv::Point2d(1, 1));
  const cv::Mat grey(120, 160, CV_8UC1, cv::Scalar(0));
  const Segment s{.x1 = 10, .y1 = 20, .x2 = 60, .y2 = 20};  // binned by 2: frame row 40.5
  const cv::Mat o = DrawRecognitionOverlay(grey, std::span(&s, 1), {}, false, "", {}, 2);
  const cv::Vec3b black(0, 0, 0);
  EXPECT_NE(o.at<cv::Vec3b>(40, 80), black);  // row 40, column 80: on the drawn segment
  EXPECT_NE(o.at<cv::Vec3b>(41, 80), black);
  EXPECT_EQ(o.at<cv::Vec3b>(20, 40), black);   // where the binned coordinates would put it
  EXPECT_EQ(o.at<cv::Vec3b>(40, 130), black);  // beyond its frame end (column 120.5)
}

}  // namespace
}  // namespace tribors::tools
