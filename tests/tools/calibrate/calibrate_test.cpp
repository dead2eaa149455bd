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

#include "tests/support/test_paths.hpp"
#include "tests/support/visp_grid.hpp"

namespace tribors::tools {
namespace {

constexpr int kW = 640, kH = 480;

/// The camera the synthetic images are taken with: barrel distortion, a little tangential.
Camera TrueCamera() {
  return Camera(kW, kH, 800.0, 790.0, 331.0, 236.0, {-0.12, 0.08, 0.0006, -0.0008, 0.0});
}

/// Rays (x, y, 1) through a 2 x 2 grid of sample points inside every pixel of `cam`.
std::vector<Eigen::Vector3d> PixelRays(const Camera& cam) {
  std::vector<Eigen::Vector3d> rays;
  rays.reserve(static_cast<std::size_t>(kW * kH * 4));
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u)
      for (const double dy : {-0.25, 0.25})
        for (const double dx : {-0.25, 0.25})
          rays.push_back(cam.Unproject({u + dx, v + dy}));
  return rays;
}

/// The target plane (z = 0 in its frame) seen at camera_from_target: each sample's ray meets the
/// plane at (a, b), `grey(a, b)` gives its grey level; the pixel is the mean of its samples,
/// blurred (sigma 0.7 px), plus Gaussian noise (sigma 1.5, fixed seed).
cv::Mat RenderPlane(const std::vector<Eigen::Vector3d>& rays, const Pose& camera_from_target,
                    const std::function<double(double, double)>& grey, int seed) {
  const Eigen::Vector3d n = camera_from_target.R.col(2), t = camera_from_target.t;
  const Pose target_from_camera = camera_from_target.inverse();
  cv::Mat sharp(kH, kW, CV_64F), noise(kH, kW, CV_64F);
  cv::RNG rng(static_cast<std::uint64_t>(seed));
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 1.5);
  std::size_t k = 0;
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u) {
      double sum = 0;
      for (int s = 0; s < 4; ++s, ++k) {
        const Eigen::Vector3d& d = rays[k];
        const double denom = n.dot(d);
        if (std::abs(denom) < 1e-9) {
          sum += 120;
          continue;
        }
        const Eigen::Vector3d p = target_from_camera.apply((n.dot(t) / denom) * d);
        sum += grey(p.x(), p.y());
      }
      sharp.at<double>(v, u) = sum / 4;
    }
  cv::Mat blurred, out;
  cv::GaussianBlur(sharp, blurred, cv::Size(0, 0), 0.7);  // the lens
  cv::Mat(blurred + noise).convertTo(out, CV_8UC1);
  return out;
}

/// Dark 40, light card 210 (with a quiet zone of one spacing round the pattern), grey 120
/// beyond. The chessboard's squares have smooth edges, about 2 px wide.
std::function<double(double, double)> TargetPattern(const Target& t) {
  const double s = t.spacing;
  const double x0 = -s, y0 = -s, x1 = t.cols * s, y1 = t.rows * s;  // the pattern's extent
  return [=](double a, double b) {
    if (a < x0 - s || a > x1 + s || b < y0 - s || b > y1 + s) return 120.0;
    if (a < x0 || a > x1 || b < y0 || b > y1) return 210.0;
    if (t.kind == TargetKind::kChessboard)  // edges about 2 px wide: no aliasing at 2 x 2 samples
      return 125.0 -
             85.0 * std::clamp(8.0 * std::sin(M_PI * a / s) * std::sin(M_PI * b / s), -1.0, 1.0);
    const double ca = std::round(a / s) * s, cb = std::round(b / s) * s;
    const bool inside = ca >= 0 && ca <= (t.cols - 1) * s && cb >= 0 && cb <= (t.rows - 1) * s;
    return inside && std::hypot(a - ca, b - cb) <= 0.3 * s ? 40.0 : 210.0;
  };
}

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
  const Eigen::Vector3d centre((t.cols - 1) * t.spacing / 2, (t.rows - 1) * t.spacing / 2, 0);
  std::vector<Pose> out;
  for (const V& v : views) {
    const double d = M_PI / 180;
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(v.ax * d, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(v.ay * d, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(v.rz * d, Eigen::Vector3d::UnitZ()))
                                  .toRotationMatrix();
    Pose p;
    p.R = R;
    p.t = Eigen::Vector3d(v.sx, v.sy, v.z) - R * centre;
    out.push_back(p);
  }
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

}  // namespace
}  // namespace tribors::tools
