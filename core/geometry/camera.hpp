#pragma once
/// Pinhole camera with OpenCV's radial-tangential distortion (k1, k2, p1, p2, k3).
///
/// Conventions (identical to OpenCV): camera frame x right, y down, z forward; pixel (0, 0) is
/// the centre of the top-left pixel. For normalized coordinates (x, y) = (X/Z, Y/Z):
///   r2 = x^2 + y^2, radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3
///   xd = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
///   yd = y radial + p1 (r2 + 2 y^2) + 2 p2 x y
///   u = fx xd + cx, v = fy yd + cy
/// All functions are allocation-free and safe to call on the hot path.

#include <Eigen/Core>
#include <string>

namespace tribors {

struct Distortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  [[nodiscard]] bool is_zero() const { return k1 == 0 && k2 == 0 && p1 == 0 && p2 == 0 && k3 == 0; }
};

class Camera {
 public:
  Camera() = default;
  Camera(int width, int height, double fx, double fy, double cx, double cy,
         Distortion distortion = {});

  /// False (and a reason naming the field) when the parameters cannot describe a real camera.
  [[nodiscard]] bool IsValid(std::string* error) const;

  int width() const { return width_; }    ///< [px]
  int height() const { return height_; }  ///< [px]
  double fx() const { return fx_; }       ///< [px]
  double fy() const { return fy_; }
  double cx() const { return cx_; }
  double cy() const { return cy_; }
  const Distortion& distortion() const { return distortion_; }

  /// Point in the camera frame -> distorted pixel. Requires p.z() > 0.
  [[nodiscard]] Eigen::Vector2d Project(const Eigen::Vector3d& p_camera) const;
  /// Point in the camera frame -> ideal (undistorted) pixel, the pinhole projection alone.
  [[nodiscard]] Eigen::Vector2d ProjectIdeal(const Eigen::Vector3d& p_camera) const;
  /// Normalized image coordinates -> distorted normalized coordinates.
  [[nodiscard]] Eigen::Vector2d Distort(const Eigen::Vector2d& normalized) const;
  /// Distorted normalized coordinates -> undistorted ones (fixed-point iteration, as
  /// cv::undistortPoints, refined until the residual is below 1e-12 or 50 iterations).
  [[nodiscard]] Eigen::Vector2d Undistort(const Eigen::Vector2d& distorted_normalized) const;
  /// Distorted pixel -> unit-depth ray (x, y, 1) in the camera frame.
  [[nodiscard]] Eigen::Vector3d Unproject(const Eigen::Vector2d& pixel) const;
  /// Distorted pixel -> ideal pixel of the same camera without distortion.
  [[nodiscard]] Eigen::Vector2d UndistortPixel(const Eigen::Vector2d& pixel) const;
  /// Ideal pixel -> distorted pixel.
  [[nodiscard]] Eigen::Vector2d DistortPixel(const Eigen::Vector2d& ideal_pixel) const;

  /// The same camera for an image scaled by `factor` (e.g. 0.5 for half resolution).
  [[nodiscard]] Camera Scaled(double factor) const;
  /// The same camera for its frames binned by `k` >= 1 (k x k blocks, core/lines/binning.hpp):
  /// width / k x height / k (whole blocks), block centres as pixel centres.
  [[nodiscard]] Camera Binned(int k) const;

 private:
  int width_ = 0, height_ = 0;
  double fx_ = 1, fy_ = 1, cx_ = 0, cy_ = 0;
  Distortion distortion_{};
};

}  // namespace tribors
