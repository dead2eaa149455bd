#include "core/geometry/camera.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/geometry/pose.hpp"

namespace tribors {
namespace {

constexpr double kPixelTol = 1e-9;      // [px] exact arithmetic paths
constexpr double kRoundTripTol = 1e-8;  // [px] iterative undistortion

Camera DistortedCamera() {
  return Camera(1280, 960, 1100.5, 1098.0, 640.25, 481.75,
                Distortion{-0.21, 0.08, 0.0012, -0.0007, -0.015});
}

TEST(Camera, ProjectsKnownPointsWithoutDistortion) {
  const Camera cam(640, 480, 547.7367575, 542.0744058, 338.7036994, 234.5083345);
  const Eigen::Vector2d c = cam.Project({0, 0, 1});
  EXPECT_NEAR(c.x(), 338.7036994, kPixelTol);
  EXPECT_NEAR(c.y(), 234.5083345, kPixelTol);
  const Eigen::Vector2d p = cam.Project({0.1, -0.05, 0.5});
  EXPECT_NEAR(p.x(), 338.7036994 + 547.7367575 * 0.2, kPixelTol);
  EXPECT_NEAR(p.y(), 234.5083345 - 542.0744058 * 0.1, kPixelTol);
}

TEST(Camera, DistortionMatchesOpenCvFormula) {
  const Camera cam = DistortedCamera();
  // Hand evaluation of OpenCV's model at x = 0.3, y = -0.2.
  const double x = 0.3, y = -0.2, r2 = x * x + y * y;
  const double radial = 1 - 0.21 * r2 + 0.08 * r2 * r2 - 0.015 * r2 * r2 * r2;
  const double xd = x * radial + 2 * 0.0012 * x * y + (-0.0007) * (r2 + 2 * x * x);
  const double yd = y * radial + 0.0012 * (r2 + 2 * y * y) + 2 * (-0.0007) * x * y;
  const Eigen::Vector2d p = cam.Project({x * 2, y * 2, 2});
  EXPECT_NEAR(p.x(), 1100.5 * xd + 640.25, kPixelTol);
  EXPECT_NEAR(p.y(), 1098.0 * yd + 481.75, kPixelTol);
}

TEST(Camera, UnprojectInvertsProjectOverTheImage) {
  const Camera cam = DistortedCamera();
  double worst = 0;
  for (int v = 0; v < cam.height(); v += 40) {
    for (int u = 0; u < cam.width(); u += 40) {
      const Eigen::Vector2d px(u, v);
      const Eigen::Vector3d ray = cam.Unproject(px);
      EXPECT_DOUBLE_EQ(ray.z(), 1.0);
      worst = std::max(worst, (cam.Project(ray * 3.0) - px).norm());
    }
  }
  EXPECT_LT(worst, kRoundTripTol);
}

TEST(Camera, UndistortPixelAndDistortPixelRoundTrip) {
  const Camera cam = DistortedCamera();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 1279), v(0, 959);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector2d px(u(rng), v(rng));
    const Eigen::Vector2d ideal = cam.UndistortPixel(px);
    EXPECT_LT((cam.DistortPixel(ideal) - px).norm(), kRoundTripTol);
  }
  // Barrel distortion (k1 < 0) moves corner pixels outwards when undistorted.
  const Eigen::Vector2d corner(0, 0);
  const Eigen::Vector2d ideal = cam.UndistortPixel(corner);
  EXPECT_LT(ideal.x(), corner.x());
  EXPECT_LT(ideal.y(), corner.y());
}

TEST(Camera, ProjectIdealIgnoresDistortion) {
  const Camera cam = DistortedCamera();
  const Eigen::Vector3d p(0.2, 0.1, 1.0);
  const Eigen::Vector2d ideal = cam.ProjectIdeal(p);
  EXPECT_NEAR(ideal.x(), 1100.5 * 0.2 + 640.25, kPixelTol);
  EXPECT_NEAR((cam.UndistortPixel(cam.Project(p)) - ideal).norm(), 0.0, kRoundTripTol);
}

TEST(Camera, ScaledKeepsPixelCentreConvention) {
  const Camera cam(640, 480, 500, 500, 319.5, 239.5);
  const Camera half = cam.Scaled(0.5);
  EXPECT_EQ(half.width(), 320);
  EXPECT_EQ(half.height(), 240);
  // The optical axis hits the image centre in both: (319.5 + 0.5) * 0.5 - 0.5 = 159.5.
  EXPECT_DOUBLE_EQ(half.cx(), 159.5);
  const Eigen::Vector3d p(0.1, 0.05, 1);
  EXPECT_NEAR((half.Project(p).array() + 0.5).matrix().x(), (cam.Project(p).x() + 0.5) * 0.5,
              1e-12);
}

// Binning by k: whole blocks only, and the block centre is the binned pixel centre, so a point
// projects where the mean of its block's pixel centres is.
TEST(Camera, BinnedKeepsWholeBlocksAndBlockCentres) {
  const Camera cam(2449, 2050, 2000, 2010, 1224.3, 1025.1, {0.1, -0.05, 0.001, 0.002, 0.01});
  for (int k = 1; k <= 4; ++k) {
    const Camera b = cam.Binned(k);
    EXPECT_EQ(b.width(), 2449 / k);
    EXPECT_EQ(b.height(), 2050 / k);
    EXPECT_DOUBLE_EQ(b.fx(), 2000.0 / k);
    EXPECT_DOUBLE_EQ(b.fy(), 2010.0 / k);
    EXPECT_EQ(b.distortion().k1, cam.distortion().k1);
    for (const Eigen::Vector3d& p :
         {Eigen::Vector3d(0.1, 0.05, 1), Eigen::Vector3d(-0.3, 0.2, 0.9)}) {
      const Eigen::Vector2d full = cam.Project(p), binned = b.Project(p);
      // Pixel u of the frame lies in block u / k, whose centre is at k u' + (k - 1) / 2.
      EXPECT_NEAR(k * binned.x() + 0.5 * (k - 1), full.x(), 1e-9);
      EXPECT_NEAR(k * binned.y() + 0.5 * (k - 1), full.y(), 1e-9);
    }
  }
  std::string error;
  EXPECT_TRUE(cam.Binned(2).IsValid(&error)) << error;
}

TEST(Camera, ValidationNamesTheField) {
  std::string why;
  EXPECT_TRUE(DistortedCamera().IsValid(&why));
  EXPECT_FALSE(Camera(0, 480, 500, 500, 320, 240).IsValid(&why));
  EXPECT_NE(why.find("image_width"), std::string::npos);
  EXPECT_FALSE(Camera(640, 480, -1, 500, 320, 240).IsValid(&why));
  EXPECT_NE(why.find("camera_matrix"), std::string::npos);
  EXPECT_FALSE(Camera(640, 480, 500, 500, 320, 240, Distortion{NAN, 0, 0, 0, 0}).IsValid(&why));
  EXPECT_NE(why.find("distortion_coefficients"), std::string::npos);
}

TEST(Pose, RvecRoundTripAndComposition) {
  const Eigen::Vector3d rvec(2.085531, 1.134392, -0.466252);
  const Pose p = Pose::FromRvecT(rvec, {0.02, 0.1, 0.5});
  EXPECT_NEAR((p.rvec() - rvec).norm(), 0.0, 1e-9);
  EXPECT_NEAR((p.R * p.R.transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  const Pose id = p * p.inverse();
  EXPECT_NEAR((id.R - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(id.t.norm(), 0.0, 1e-12);
  const Eigen::Vector3d x(0.3, -0.2, 0.1);
  EXPECT_NEAR((p.inverse().apply(p.apply(x)) - x).norm(), 0.0, 1e-12);
  EXPECT_NEAR(RotationAngle(p.R, p.R), 0.0, 1e-7);
  EXPECT_NEAR(RotationAngle(Eigen::Matrix3d::Identity(),
                            Eigen::AngleAxisd(0.25, Eigen::Vector3d::UnitY()).toRotationMatrix()),
              0.25, 1e-12);
}

TEST(Pose, LookAtPutsTargetOnTheOpticalAxisWithUpUpwards) {
  const Eigen::Vector3d eye(0.3, -0.4, 0.5), target(0.01, 0.02, 0.03), up(0, 0, 1);
  const Pose camera_from_world = Pose::LookAt(eye, target, up);
  const Eigen::Vector3d t = camera_from_world.apply(target);
  EXPECT_NEAR(t.x(), 0.0, 1e-12);
  EXPECT_NEAR(t.y(), 0.0, 1e-12);
  EXPECT_NEAR(t.z(), (target - eye).norm(), 1e-12);
  EXPECT_NEAR(camera_from_world.apply(eye).norm(), 0.0, 1e-12);
  // A point above the target appears above the image centre (negative y).
  EXPECT_LT(camera_from_world.apply(target + up * 0.1).y(), 0.0);
}

TEST(Pose, RpyDegIsRzRyRxAndRoundTrips) {
  constexpr double kDeg = M_PI / 180;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> angle(-179.9, 179.9), tilt(-89.9, 89.9);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d rpy(angle(rng), tilt(rng), angle(rng));
    const Eigen::Matrix3d want = (Eigen::AngleAxisd(rpy.z() * kDeg, Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(rpy.y() * kDeg, Eigen::Vector3d::UnitY()) *
                                  Eigen::AngleAxisd(rpy.x() * kDeg, Eigen::Vector3d::UnitX()))
                                     .toRotationMatrix();
    const Eigen::Matrix3d R = RotationFromRpyDeg(rpy);
    EXPECT_LT((R - want).cwiseAbs().maxCoeff(), 1e-12) << rpy.transpose();
    EXPECT_LT((RpyDegFromRotation(R) - rpy).cwiseAbs().maxCoeff(), 1e-7) << rpy.transpose();
  }
  // rx and rz come back in (-180, 180]: 270 deg is -90.
  EXPECT_NEAR(RpyDegFromRotation(RotationFromRpyDeg({270, 10, 0})).x(), -90, 1e-9);
  // Gimbal lock (ry = 90): rx = 0 and rz carries rz - rx; the rotation is the same.
  const Eigen::Matrix3d locked = RotationFromRpyDeg({30, 90, 50});
  const Eigen::Vector3d back = RpyDegFromRotation(locked);
  EXPECT_EQ(back.x(), 0.0);
  EXPECT_NEAR(back.y(), 90, 1e-6);
  EXPECT_NEAR(back.z(), 20, 1e-6);
  EXPECT_LT(RotationAngle(RotationFromRpyDeg(back), locked), 1e-9);
}

}  // namespace
}  // namespace tribors
