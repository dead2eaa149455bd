// Camera calibration from a planar target (`tribors calibrate`): synthetic chessboard and
// circle-grid images of a known distorted camera give that camera back; a view with moved points
// is suspect; the ViSP circle-grid images are calibrated (the command: calibrate_cli_test).
#include "tools/calibrate/calibrate.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "tests/support/target_render.hpp"
#include "tests/support/test_paths.hpp"
#include "tests/support/visp_grid.hpp"

namespace tribors::tools {
namespace {

using test::kTargetH;
using test::kTargetW;
using test::PixelRays;
using test::RenderPlane;
using test::TargetPattern;
using test::TrueCamera;
constexpr int kW = kTargetW, kH = kTargetH;

/// Ten views: the target's centre at (sx, sy, z) in the camera, tilted about its x and y axes
/// and turned about its normal.
std::vector<Pose> Views(const Target& t) {
  struct V {
    double ax, ay, rz, sx, sy, z;
  };
  const V views[] = {{0, 0, 0, 0, 0, 0.50},
                     {30, 0, 5, 0.02, 0, 0.52},
                     {-30, 0, -5, -0.02, 0.01, 0.52},
                     {0, 30, 10, 0, -0.02, 0.50},
                     {0, -30, -10, 0.01, 0.02, 0.50},
                     {25, 25, 20, 0.05, 0.04, 0.55},
                     {-25, 25, -15, -0.05, 0.04, 0.55},
                     {25, -25, 30, 0.05, -0.04, 0.55},
                     {-25, -25, -30, -0.05, -0.04, 0.55},
                     {10, -15, 45, 0, 0, 0.45}};
  std::vector<Pose> out;
  for (const V& v : views)
    out.push_back(test::TargetView(t, v.ax, v.ay, v.rz, {v.sx, v.sy, v.z}));
  return out;
}

struct SyntheticRun {
  int found = 0;
  CalibrationFit fit;
  std::vector<Pose> truth;
};

SyntheticRun CalibrateSynthetic(const Target& target) {
  static const std::vector<Eigen::Vector3d> rays = PixelRays(TrueCamera());
  SyntheticRun run;
  run.truth = Views(target);
  std::vector<std::vector<cv::Point2f>> views;
  int seed = 1;
  for (const Pose& p : run.truth) {
    const cv::Mat image = RenderPlane(rays, p, TargetPattern(target), seed++);
    std::vector<cv::Point2f> points;
    if (FindTarget(image, target, &points)) {
      ++run.found;
      views.push_back(points);
    }
  }
  if (views.size() == run.truth.size())
    run.fit = CalibrateIntrinsics(views, target, {kW, kH}, CalibrateOptions{});
  return run;
}

void ExpectTrueCamera(const SyntheticRun& run, const Target& target, double max_rms_px,
                      double max_ray_deg) {
  const Eigen::Vector3d centre((target.cols - 1) * target.spacing / 2,
                               (target.rows - 1) * target.spacing / 2, 0);
  const Camera want = TrueCamera();
  const Camera& got = run.fit.camera;
  std::printf(
      "fx %.2f fy %.2f cx %.2f cy %.2f (sigma %.2f %.2f %.2f %.2f) k1 %.4f k2 %.4f "
      "p1 %.5f p2 %.5f rms %.3f px\n",
      got.fx(), got.fy(), got.cx(), got.cy(), run.fit.sigma[0], run.fit.sigma[1], run.fit.sigma[2],
      run.fit.sigma[3], got.distortion().k1, got.distortion().k2, got.distortion().p1,
      got.distortion().p2, run.fit.rms_px);
  EXPECT_NEAR(got.fx(), want.fx(), 0.004 * want.fx());
  EXPECT_NEAR(got.fy(), want.fy(), 0.004 * want.fy());
  EXPECT_NEAR(got.cx(), want.cx(), 3.0);
  EXPECT_NEAR(got.cy(), want.cy(), 3.0);
  EXPECT_NEAR(got.distortion().k1, want.distortion().k1, 0.01);
  EXPECT_NEAR(got.distortion().k2, want.distortion().k2, 0.04);
  EXPECT_NEAR(got.distortion().p1, want.distortion().p1, 0.0006);
  EXPECT_NEAR(got.distortion().p2, want.distortion().p2, 0.0006);
  EXPECT_EQ(got.distortion().k3, 0.0);  // fixed unless --fit-k3
  EXPECT_LT(run.fit.rms_px, max_rms_px);
  EXPECT_GT(run.fit.sigma[0], 0.0);  // an uncertainty, and a small one
  EXPECT_LT(run.fit.sigma[0], 3.0);
  // The estimates lie within 4 of their own sigmas of the truth.
  const double err[4] = {got.fx() - want.fx(), got.fy() - want.fy(), got.cx() - want.cx(),
                         got.cy() - want.cy()};
  for (int i = 0; i < 4; ++i)
    EXPECT_LT(std::abs(err[i]), 4 * run.fit.sigma[i])
        << "parameter " << i << " sigma " << run.fit.sigma[i];
  // What a pose depends on: the ray through a pixel, here the corners and the centre, within
  // max_ray_deg of the true one.
  for (const auto& px : {Eigen::Vector2d(0, 0), Eigen::Vector2d(639, 0), Eigen::Vector2d(0, 479),
                         Eigen::Vector2d(639, 479), Eigen::Vector2d(320, 240)}) {
    const Eigen::Vector3d a = got.Unproject(px).normalized(), b = want.Unproject(px).normalized();
    const double deg = std::acos(std::min(1.0, a.dot(b))) * 180 / M_PI;
    std::printf("ray at (%.0f, %.0f): %.3f deg off\n", px.x(), px.y(), deg);
    EXPECT_LT(deg, max_ray_deg) << px.transpose();
  }
  // The target's centre in each view (the detectors may number a symmetric grid from either
  // end, which moves the target's origin but not its centre).
  ASSERT_EQ(run.fit.camera_from_target.size(), run.truth.size());
  for (std::size_t i = 0; i < run.truth.size(); ++i) {
    const Eigen::Vector3d want_c = run.truth[i].apply(centre);
    const Eigen::Vector3d got_c = run.fit.camera_from_target[i].apply(centre);
    EXPECT_LT((got_c - want_c).norm(), 0.005 * want_c.norm()) << "view " << i;
  }
}

TEST(Calibrate, SyntheticChessboardGivesTheCameraBack) {
  const Target target{TargetKind::kChessboard, 9, 6, 0.02};
  const SyntheticRun run = CalibrateSynthetic(target);
  ASSERT_EQ(run.found, 10) << "the chessboard was not found in every view";
  ExpectTrueCamera(run, target, 0.15, 0.35);  // measured: 0.080 px, rays 0.07-0.23 deg
}

TEST(Calibrate, SyntheticCircleGridGivesTheCameraBack) {
  const Target target{TargetKind::kCircles, 7, 5, 0.025};
  const SyntheticRun run = CalibrateSynthetic(target);
  ASSERT_EQ(run.found, 10) << "the circle grid was not found in every view";
  // Blob centroids are not the projected circle centres, but the offset is far below the noise
  // here: measured 0.025 px, rays 0.01-0.04 deg.
  ExpectTrueCamera(run, target, 0.1, 0.1);
}

TEST(Calibrate, AViewWithMisdetectedPointsIsSuspect) {
  const Target target{TargetKind::kCircles, 7, 5, 0.025};
  static const std::vector<Eigen::Vector3d> rays = PixelRays(TrueCamera());
  std::vector<std::vector<cv::Point2f>> views;
  int seed = 1;
  for (const Pose& p : Views(target)) {
    std::vector<cv::Point2f> points;
    ASSERT_TRUE(FindTarget(RenderPlane(rays, p, TargetPattern(target), seed++), target, &points));
    views.push_back(points);
  }
  EXPECT_TRUE(SuspectViews(CalibrateIntrinsics(views, target, {kW, kH}, {})).empty());
  // View 6 with two of its points 3 px off (a blob merged with a speck, say).
  views[6][3].x += 3;
  views[6][20].y -= 3;
  const CalibrationFit fit = CalibrateIntrinsics(views, target, {kW, kH}, {});
  std::printf("view errors with view 6 damaged:");
  for (const double e : fit.view_rms_px)
    std::printf(" %.3f", e);
  std::printf(" px\n");
  EXPECT_EQ(SuspectViews(fit), std::vector<std::size_t>{6});
}

TEST(Calibrate, TargetPointsAreRowByRowInTheTargetPlane) {
  const std::vector<cv::Point3f> p = TargetPoints({TargetKind::kCircles, 4, 3, 0.05});
  ASSERT_EQ(p.size(), 12u);
  EXPECT_FLOAT_EQ(p[1].x, 0.05f);
  EXPECT_FLOAT_EQ(p[4].y, 0.05f);
  EXPECT_FLOAT_EQ(p[11].x, 0.15f);
  EXPECT_FLOAT_EQ(p[11].y, 0.10f);
  for (const auto& q : p)
    EXPECT_EQ(q.z, 0.0f);
}

TEST(Calibrate, TheVispCircleGridImagesCalibrateTheirCamera) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  const CalibrationFit fit = test::VispGridFit();
  ASSERT_EQ(fit.view_rms_px.size(), 4u);
  std::printf("ViSP grid36: fx %.2f fy %.2f cx %.2f cy %.2f k1 %.4f rms %.3f px\n", fit.camera.fx(),
              fit.camera.fy(), fit.camera.cx(), fit.camera.cy(), fit.camera.distortion().k1,
              fit.rms_px);
  EXPECT_LT(fit.rms_px, 0.5);
  for (const double e : fit.view_rms_px)
    EXPECT_LT(e, 0.6);
  // A 640x480 camera of about 65 degrees' field of view, principal point near the centre.
  EXPECT_GT(fit.camera.fx(), 450);
  EXPECT_LT(fit.camera.fx(), 650);
  EXPECT_NEAR(fit.camera.fy() / fit.camera.fx(), 1.0, 0.03);
  EXPECT_NEAR(fit.camera.cx(), 320, 40);
  EXPECT_NEAR(fit.camera.cy(), 240, 40);
  // The 30 mm grid about 0.3-0.6 m away.
  for (const Pose& p : fit.camera_from_target) {
    EXPECT_GT(p.t.z(), 0.2);
    EXPECT_LT(p.t.z(), 0.8);
  }
}

// The spacing is a unit, not part of the problem: the same images give the same camera and
// poses scaled by the spacing, from 30 mm down to 10 nm and up to 30 m. With a spacing of
// 1e-5 the fit pinned cx, cy at the image centre and took fx 1.4% off (OpenCV's tolerances
// are absolute); LocateTarget left 1.99 px RMS at 1e-9.
TEST(Calibrate, TheSpacingsUnitDoesNotChangeTheFit) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  std::vector<std::vector<cv::Point2f>> views;
  for (int i = 1; i <= 4; ++i) {
    std::vector<cv::Point2f> points;
    ASSERT_TRUE(FindTarget(cv::imread(test::VispGrid(i), cv::IMREAD_GRAYSCALE),
                           test::VispGridTarget(), &points));
    views.push_back(points);
  }
  Target target = test::VispGridTarget();
  const CalibrationFit ref = CalibrateIntrinsics(views, target, {640, 480}, {});
  const TargetFit ref_pose = LocateTarget(views, target, ref.camera);
  for (const double scale : {1e-6, 1e-3, 1e3}) {
    SCOPED_TRACE(scale);
    target.spacing = test::VispGridTarget().spacing * scale;
    const CalibrationFit fit = CalibrateIntrinsics(views, target, {640, 480}, {});
    EXPECT_NEAR(fit.camera.fx(), ref.camera.fx(), 1e-6 * ref.camera.fx());
    EXPECT_NEAR(fit.camera.cx(), ref.camera.cx(), 1e-6 * ref.camera.fx());
    EXPECT_NEAR(fit.camera.cy(), ref.camera.cy(), 1e-6 * ref.camera.fx());
    EXPECT_NEAR(fit.rms_px, ref.rms_px, 1e-6);
    EXPECT_NEAR(fit.camera_from_target[0].t.z(), scale * ref.camera_from_target[0].t.z(),
                1e-6 * scale * ref.camera_from_target[0].t.z());
    const TargetFit pose = LocateTarget(views, target, ref.camera);
    EXPECT_NEAR(pose.rms_px, ref_pose.rms_px, 1e-6);
    EXPECT_NEAR(pose.camera_from_target.t.norm(), scale * ref_pose.camera_from_target.t.norm(),
                1e-6 * scale * ref_pose.camera_from_target.t.norm());
    EXPECT_NEAR(std::sqrt(pose.camera_position_covariance(2, 2)),
                scale * std::sqrt(ref_pose.camera_position_covariance(2, 2)),
                1e-3 * scale * std::sqrt(ref_pose.camera_position_covariance(2, 2)));
  }
}

// --- calibrate-cell: the board's frame and the camera's pose ----------------------------------

/// Where `p` (in the target frame) appears in the synthetic camera's image.
cv::Point2f ImageOf(const Pose& camera_from_target, const Eigen::Vector3d& p) {
  const Eigen::Vector2d uv = TrueCamera().Project(camera_from_target.apply(p));
  return {static_cast<float>(uv.x()), static_cast<float>(uv.y())};
}

float Distance(cv::Point2f a, cv::Point2f b) {
  return std::hypot(a.x - b.x, a.y - b.y);
}

TEST(CalibrateCell, TheBoardIsNumberedFromItsDarkCornerWhicheverWayItLies) {
  static const std::vector<Eigen::Vector3d> rays = PixelRays(TrueCamera());
  const Target target{TargetKind::kChessboard, 9, 6, 0.025};
  const Eigen::Vector3d last((target.cols - 1) * target.spacing, (target.rows - 1) * target.spacing,
                             0);
  int raw_elsewhere = 0, seed = 40;
  // Turned a quarter at a time, tilted either way: the detector starts at various corners and
  // walks either way round.
  for (const double spin : {0.0, 90.0, 180.0, 270.0, 135.0, -60.0})
    for (const double tilt : {-25.0, 25.0}) {
      const Pose truth = test::TargetView(target, tilt, 0.4 * tilt, spin, {0.01, -0.01, 0.5});
      const cv::Mat image = RenderPlane(rays, truth, TargetPattern(target), seed++);
      std::vector<cv::Point2f> points;
      ASSERT_TRUE(FindTarget(image, target, &points)) << "spin " << spin << " tilt " << tilt;
      const cv::Point2f origin = ImageOf(truth, Eigen::Vector3d::Zero());
      if (Distance(points.front(), origin) > 1 ||
          Distance(points[1], ImageOf(truth, {target.spacing, 0, 0})) > 1)
        ++raw_elsewhere;
      std::string why;
      ASSERT_TRUE(OrientChessboard(image, target, &points, &why)) << why;
      EXPECT_LT(Distance(points.front(), origin), 0.5) << "spin " << spin << " tilt " << tilt;
      EXPECT_LT(Distance(points[1], ImageOf(truth, {target.spacing, 0, 0})), 0.5);
      EXPECT_LT(Distance(points[target.cols], ImageOf(truth, {0, target.spacing, 0})), 0.5);
      EXPECT_LT(Distance(points.back(), ImageOf(truth, last)), 0.5);
    }
  std::printf("the detector started elsewhere or walked the other way in %d of 12 views\n",
              raw_elsewhere);
  EXPECT_GE(raw_elsewhere, 3);  // so the numbering above is OrientChessboard's doing
}

TEST(CalibrateCell, BoardsThatLookAlikeFromBothEndsAreRefused) {
  static const std::vector<Eigen::Vector3d> rays = PixelRays(TrueCamera());
  for (const Target& target :
       {Target{TargetKind::kChessboard, 8, 6, 0.025}, Target{TargetKind::kCircles, 7, 5, 0.025}}) {
    const cv::Mat image = RenderPlane(rays, test::TargetView(target, 20, 10, 5, {0, 0, 0.5}),
                                      TargetPattern(target), 7);
    std::vector<cv::Point2f> points;
    ASSERT_TRUE(FindTarget(image, target, &points));
    std::string why;
    EXPECT_FALSE(OrientChessboard(image, target, &points, &why));
    EXPECT_NE(why.find(target.kind == TargetKind::kChessboard ? "cols + rows even" : "circle grid"),
              std::string::npos)
        << why;
  }
  // The 9x6 board with its corner squares off the image.
  const Target target{TargetKind::kChessboard, 9, 6, 0.025};
  const cv::Mat image =
      RenderPlane(rays, test::TargetView(target, 0, 0, 0, {0, 0, 0.5}), TargetPattern(target), 8);
  std::vector<cv::Point2f> points;
  ASSERT_TRUE(FindTarget(image, target, &points));
  const float shift = points.front().x - 3;  // as if the board were found at the left edge
  for (cv::Point2f& p : points)
    p.x -= shift;
  std::string why;
  EXPECT_FALSE(OrientChessboard(image, target, &points, &why));
  EXPECT_NE(why.find("not both in the image"), std::string::npos) << why;
}

/// The board's corners in `image`, numbered by OrientChessboard(); none (and a test failure)
/// when it is not found or cannot be oriented.
std::vector<cv::Point2f> OrientedCorners(const cv::Mat& image, const Target& target) {
  std::vector<cv::Point2f> points;
  std::string why = "not found";
  if (FindTarget(image, target, &points) && OrientChessboard(image, target, &points, &why))
    return points;
  ADD_FAILURE() << why;
  return {};
}

TEST(CalibrateCell, ThreeImagesOfTheBoardGiveItsPoseWithinItsUncertainty) {
  static const std::vector<Eigen::Vector3d> rays = PixelRays(TrueCamera());
  const Target target{TargetKind::kChessboard, 9, 6, 0.025};
  // Tilted 35 degrees, 0.6 m away, off the image centre, turned: a camera looking down at a
  // table from the side.
  const Pose truth = test::TargetView(target, 35, -10, 160, {0.03, 0.02, 0.6});
  std::vector<std::vector<cv::Point2f>> views;
  for (int seed = 1; seed <= 3; ++seed)
    views.push_back(
        OrientedCorners(RenderPlane(rays, truth, TargetPattern(target), 100 + seed), target));
  const TargetFit fit = LocateTarget(views, target, TrueCamera());
  const Eigen::Vector3d want_c = truth.inverse().t, got_c = fit.camera_from_target.inverse().t;
  const Eigen::Vector3d sigma = fit.camera_position_covariance.diagonal().cwiseSqrt();
  const double rot_deg = RotationAngle(fit.camera_from_target.R, truth.R) * 180 / M_PI;
  std::printf(
      "rms %.3f px; camera position off by %.3f %.3f %.3f mm (sigma %.3f %.3f %.3f), rotation "
      "%.4f deg (sigma %.4f)\n",
      fit.rms_px, 1000 * (got_c - want_c).x(), 1000 * (got_c - want_c).y(),
      1000 * (got_c - want_c).z(), 1000 * sigma.x(), 1000 * sigma.y(), 1000 * sigma.z(), rot_deg,
      fit.sigma_rotation_deg);
  // Measured: 0.064 px; off by 0.09 / 0.24 / 0.13 mm and 0.029 deg, about 3 sigmas: the sigmas
  // are the image noise's alone, and the corner detector's small bias under perspective and
  // blur is the same in all three images.
  EXPECT_LT(fit.rms_px, 0.15);
  EXPECT_LT((got_c - want_c).norm(), 0.0005);  // 0.5 mm at 0.6 m
  EXPECT_LT(rot_deg, 0.05);
  for (int i = 0; i < 3; ++i) {
    EXPECT_GT(sigma(i), 0.00001) << "axis " << i;  // 0.01-0.3 mm: the noise's share
    EXPECT_LT(sigma(i), 0.0003) << "axis " << i;
    EXPECT_LT(std::abs((got_c - want_c)(i)), 6 * sigma(i)) << "axis " << i;
  }
  EXPECT_GT(fit.sigma_rotation_deg, 0.001);
  EXPECT_LT(fit.sigma_rotation_deg, 0.05);
  EXPECT_TRUE(fit.moved_views.empty());
  ASSERT_EQ(fit.view_rms_px.size(), 3u);

  // A fourth image after the board was pushed 2 mm along its x axis.
  Pose pushed = truth;
  pushed.t += truth.R * Eigen::Vector3d(0.002, 0, 0);
  views.push_back(OrientedCorners(RenderPlane(rays, pushed, TargetPattern(target), 104), target));
  for (const auto& v : views)
    ASSERT_EQ(v.size(), 54u);
  const TargetFit moved = LocateTarget(views, target, TrueCamera());
  std::printf("with the pushed board: view errors %.3f %.3f %.3f %.3f px at the common pose\n",
              moved.view_rms_px[0], moved.view_rms_px[1], moved.view_rms_px[2],
              moved.view_rms_px[3]);
  EXPECT_EQ(moved.moved_views, std::vector<std::size_t>{3});
  // Two images that disagree: which one moved cannot be told, both are named.
  const TargetFit two = LocateTarget({views[0], views[3]}, target, TrueCamera());
  EXPECT_EQ(two.moved_views, (std::vector<std::size_t>{0, 1}));
}

}  // namespace
}  // namespace tribors::tools
