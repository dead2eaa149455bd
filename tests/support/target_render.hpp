#pragma once
/// Synthetic images of planar calibration targets (chessboards, circle grids) seen by a known
/// distorted 640x480 camera, for the tests of `tribors calibrate` and `tribors calibrate-cell`.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"
#include "tools/calibrate/calibrate.hpp"

namespace tribors::test {

constexpr int kTargetW = 640, kTargetH = 480;

/// The camera the synthetic images are taken with: barrel distortion, a little tangential.
inline Camera TrueCamera() {
  return Camera(kTargetW, kTargetH, 800.0, 790.0, 331.0, 236.0,
                {-0.12, 0.08, 0.0006, -0.0008, 0.0});
}

/// Rays (x, y, 1) through a 2 x 2 grid of sample points inside every pixel of `cam`.
inline std::vector<Eigen::Vector3d> PixelRays(const Camera& cam) {
  std::vector<Eigen::Vector3d> rays;
  rays.reserve(static_cast<std::size_t>(kTargetW * kTargetH * 4));
  for (int v = 0; v < kTargetH; ++v)
    for (int u = 0; u < kTargetW; ++u)
      for (const double dy : {-0.25, 0.25})
        for (const double dx : {-0.25, 0.25})
          rays.push_back(cam.Unproject({u + dx, v + dy}));
  return rays;
}

/// The target plane (z = 0 in its frame) seen at camera_from_target: each sample's ray meets the
/// plane at (a, b), `grey(a, b)` gives its grey level; the pixel is the mean of its samples,
/// blurred (sigma 0.7 px), plus Gaussian noise (sigma 1.5, fixed seed).
inline cv::Mat RenderPlane(const std::vector<Eigen::Vector3d>& rays, const Pose& camera_from_target,
                           const std::function<double(double, double)>& grey, int seed) {
  const Eigen::Vector3d n = camera_from_target.R.col(2), t = camera_from_target.t;
  const Pose target_from_camera = camera_from_target.inverse();
  cv::Mat sharp(kTargetH, kTargetW, CV_64F), noise(kTargetH, kTargetW, CV_64F);
  cv::RNG rng(static_cast<std::uint64_t>(seed));
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 1.5);
  std::size_t k = 0;
  for (int v = 0; v < kTargetH; ++v)
    for (int u = 0; u < kTargetW; ++u) {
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
inline std::function<double(double, double)> TargetPattern(const tools::Target& t) {
  const double s = t.spacing;
  const double x0 = -s, y0 = -s, x1 = t.cols * s, y1 = t.rows * s;  // the pattern's extent
  return [=](double a, double b) {
    if (a < x0 - s || a > x1 + s || b < y0 - s || b > y1 + s) return 120.0;
    if (a < x0 || a > x1 || b < y0 || b > y1) return 210.0;
    if (t.kind ==
        tools::TargetKind::kChessboard)  // edges about 2 px wide: no aliasing at 2 x 2 samples
      return 125.0 - 85.0 * std::clamp(8.0 * std::sin(std::numbers::pi * a / s) *
                                           std::sin(std::numbers::pi * b / s),
                                       -1.0, 1.0);
    const double ca = std::round(a / s) * s, cb = std::round(b / s) * s;
    const bool inside = ca >= 0 && ca <= (t.cols - 1) * s && cb >= 0 && cb <= (t.rows - 1) * s;
    return inside && std::hypot(a - ca, b - cb) <= 0.3 * s ? 40.0 : 210.0;
  };
}

/// camera_from_target for a target whose centre lies at `centre` in the camera, tilted by ax
/// then ay degrees about its x and y axes and turned by rz degrees about its normal (R = Rx Ry
/// Rz): face-on and upright at 0, 0, 0.
inline Pose TargetView(const tools::Target& t, double ax, double ay, double rz,
                       const Eigen::Vector3d& centre) {
  const double d = std::numbers::pi / 180;
  Pose p;
  p.R = (Eigen::AngleAxisd(ax * d, Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(ay * d, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(rz * d, Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
  p.t =
      centre - p.R * Eigen::Vector3d((t.cols - 1) * t.spacing / 2, (t.rows - 1) * t.spacing / 2, 0);
  return p;
}

}  // namespace tribors::test
