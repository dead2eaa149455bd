// The grey-level step across a part's visible edges at a known pose (`tribors eval
// --verify-truth`'s split by faint edges): measured values on drawn images with known steps.
#include "tools/eval/edge_contrast.hpp"

#include <gtest/gtest.h>

#include <numbers>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace tribors::tools {
namespace {

/// 640x480, grey `left` for x < 320 and `right` from there, plus Gaussian noise of `sigma`.
cv::Mat VerticalStep(int left, int right, double sigma) {
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(left));
  img.colRange(320, 640).setTo(right);
  if (sigma > 0) {
    cv::Mat noise(img.size(), CV_16SC1);
    cv::RNG rng(7);
    rng.fill(noise, cv::RNG::NORMAL, 0, sigma);
    cv::Mat wide;
    img.convertTo(wide, CV_16SC1);
    cv::add(wide, noise, wide);
    wide.convertTo(img, CV_8UC1);  // saturating
  }
  return img;
}

TEST(StepContrast, MeasuresTheStepAcrossAnEdgeThroughNoise) {
  const Eigen::Vector2d a(320, 100), b(320, 300);
  EXPECT_NEAR(StepContrast(VerticalStep(100, 108, 0), a, b), 8.0, 0.01);
  EXPECT_NEAR(StepContrast(VerticalStep(100, 108, 2.8), a, b), 8.0, 1.0);
  EXPECT_NEAR(StepContrast(VerticalStep(108, 100, 2.8), b, a), 8.0, 1.0);  // either polarity
  // No step: what the noise alone leaves (median |difference of two 2-sample means|), far
  // below the default faint threshold of 5 grey.
  const double none = StepContrast(VerticalStep(100, 100, 2.8), a, b);
  EXPECT_GT(none, 0.5);
  EXPECT_LT(none, 3.0);
  // Beside the edge (10 px off) there is no step either.
  EXPECT_LT(StepContrast(VerticalStep(100, 140, 0), {330, 100}, {330, 300}), 0.01);
}

TEST(StepContrast, NothingToMeasureIsNegative) {
  const cv::Mat img = VerticalStep(100, 140, 0);
  EXPECT_LT(StepContrast(img, {320, 100}, {320, 105}), 0);        // shorter than 7 px
  EXPECT_LT(StepContrast(img, {-50, -50}, {-50, -200}), 0);       // outside the image
  EXPECT_LT(StepContrast(cv::Mat(), {320, 100}, {320, 300}), 0);  // no image
  cv::Mat f32;
  img.convertTo(f32, CV_32FC1);
  EXPECT_LT(StepContrast(f32, {320, 100}, {320, 300}), 0);  // not 8-bit grey
}

/// The unit cube [0, 0.1]^3 m with its six faces.
Wireframe Cube() {
  Wireframe w;
  for (int i = 0; i < 8; ++i)
    w.vertices.emplace_back(i & 1 ? 0.1 : 0.0, i & 2 ? 0.1 : 0.0, i & 4 ? 0.1 : 0.0);
  for (const std::vector<std::uint32_t>& f : {std::vector<std::uint32_t>{0, 2, 3, 1},
                                              {4, 5, 7, 6},
                                              {0, 1, 5, 4},
                                              {2, 6, 7, 3},
                                              {0, 4, 6, 2},
                                              {1, 3, 7, 5}})
    w.faces.push_back({f, "", {}});
  std::string error;
  EXPECT_TRUE(w.Finalize(&error)) << error;
  return w;
}

TEST(VisibleEdgeContrasts, TheFrontFaceOfACubeSeenFaceOn) {
  const Wireframe cube = Cube();
  const Camera camera(640, 480, 500, 500, 320, 240);
  Pose pose;  // the z = 0 face towards the camera, 0.5 m away, centred
  pose.R.setIdentity();
  pose.t = Eigen::Vector3d(-0.05, -0.05, 0.5);
  // The front face projects to the square [270, 370] x [190, 290] px (100 px sides).
  for (const int face : {140, 103}) {
    cv::Mat img(480, 640, CV_8UC1, cv::Scalar(100));
    cv::rectangle(img, cv::Rect(270, 190, 100, 100), cv::Scalar(face), cv::FILLED);
    const std::vector<double> steps = VisibleEdgeContrasts(img, cube, pose, camera);
    ASSERT_EQ(steps.size(), 4u) << "face grey " << face;  // the side faces are seen edge-on
    for (const double s : steps)
      EXPECT_NEAR(s, face - 100, 1.0) << "face grey " << face;
  }
  // Turned 7 degrees about y (through the front face's corner), the x = 0.1 side face shows as a
  // sliver of about 1.8 px: its outer edge lies on the front face's edge (coincident) and is not
  // counted, as the verifier does not count it; its two short edges are below 10 px. At 10
  // degrees the sliver is about 6 px wide: its outer edge counts, and so do its two end edges,
  // which perspective makes 10 px or longer.
  const auto turned = [&](double deg) {
    Pose p = pose;
    p.R = Eigen::AngleAxisd(deg * std::numbers::pi / 180, Eigen::Vector3d::UnitY())
              .toRotationMatrix();
    return p;
  };
  const cv::Mat flat(480, 640, CV_8UC1, cv::Scalar(100));
  EXPECT_EQ(VisibleEdgeContrasts(flat, cube, turned(7), camera).size(), 4u);
  EdgeCountOptions every;
  every.coincident_px = 0;  // nothing coincident: the sliver's long outer edge counts too
  EXPECT_EQ(VisibleEdgeContrasts(flat, cube, turned(7), camera, every).size(), 5u);
  EXPECT_EQ(VisibleEdgeContrasts(flat, cube, turned(10), camera).size(), 7u);
}

TEST(EdgeContrasts, OneMeterServesManyPosesAsSingleCallsDo) {
  // eval measures every frame with one EdgeContrasts: each Measure() must be what a fresh one
  // gives, whatever poses came before (more pieces, then fewer).
  const Wireframe cube = Cube();
  const Camera camera(640, 480, 500, 500, 320, 240);
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(90));
  cv::rectangle(img, cv::Rect(260, 180, 120, 110), cv::Scalar(150), cv::FILLED);
  EdgeContrasts meter(cube);
  for (const double deg : {10.0, 35.0, 0.0, 60.0, 7.0}) {
    Pose p;
    p.R = (Eigen::AngleAxisd(deg * std::numbers::pi / 180, Eigen::Vector3d::UnitY()) *
           Eigen::AngleAxisd(0.5 * deg * std::numbers::pi / 180, Eigen::Vector3d::UnitX()))
              .toRotationMatrix();
    p.t = Eigen::Vector3d(-0.05, -0.05, 0.5);
    const std::vector<double> once = VisibleEdgeContrasts(img, cube, p, camera);
    EXPECT_EQ(meter.Measure(img, p, camera), once) << deg << " deg";
    EXPECT_GE(once.size(), 4u) << deg << " deg";
  }
}

}  // namespace
}  // namespace tribors::tools
