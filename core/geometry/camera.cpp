#include "core/geometry/camera.hpp"

#include <Eigen/LU>
#include <cmath>

namespace tribors {

Camera::Camera(int width, int height, double fx, double fy, double cx, double cy,
               Distortion distortion)
    : width_(width), height_(height), fx_(fx), fy_(fy), cx_(cx), cy_(cy), distortion_(distortion) {}

bool Camera::IsValid(std::string* error) const {
  auto fail = [error](const char* what) {
    if (error) *error = what;
    return false;
  };
  if (width_ <= 0 || height_ <= 0 || width_ > 65535 || height_ > 65535)
    return fail("image_width/image_height: expected 1..65535 pixels");
  if (!(std::isfinite(fx_) && std::isfinite(fy_) && fx_ > 0 && fy_ > 0))
    return fail("camera_matrix: focal lengths fx, fy must be finite and > 0");
  if (!(std::isfinite(cx_) && std::isfinite(cy_)))
    return fail("camera_matrix: principal point cx, cy must be finite");
  const Distortion& d = distortion_;
  for (double v : {d.k1, d.k2, d.p1, d.p2, d.k3})
    if (!std::isfinite(v)) return fail("distortion_coefficients: values must be finite");
  return true;
}

Eigen::Vector2d Camera::Distort(const Eigen::Vector2d& n) const {
  const Distortion& d = distortion_;
  const double x = n.x(), y = n.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
  return {x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x),
          y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y};
}

Eigen::Vector2d Camera::Undistort(const Eigen::Vector2d& dn) const {
  if (distortion_.is_zero()) return dn;
  // Fixed-point iteration (as OpenCV), followed by Newton steps for full precision.
  Eigen::Vector2d n = dn;
  for (int it = 0; it < 50; ++it) {
    const Eigen::Vector2d r = Distort(n) - dn;
    if (r.squaredNorm() < 1e-24) break;
    // Numerical Jacobian of Distort at n (2x2; cheap and robust for any coefficients).
    constexpr double h = 1e-7;
    Eigen::Matrix2d J;
    J.col(0) = (Distort(n + Eigen::Vector2d(h, 0)) - Distort(n - Eigen::Vector2d(h, 0))) / (2 * h);
    J.col(1) = (Distort(n + Eigen::Vector2d(0, h)) - Distort(n - Eigen::Vector2d(0, h))) / (2 * h);
    const double det = J.determinant();
    if (std::abs(det) < 1e-12) {
      n -= r;  // fall back to the plain fixed-point step
    } else {
      n -= J.inverse() * r;
    }
  }
  return n;
}

Eigen::Vector2d Camera::ProjectIdeal(const Eigen::Vector3d& p) const {
  const double iz = 1.0 / p.z();
  return {fx_ * p.x() * iz + cx_, fy_ * p.y() * iz + cy_};
}

Eigen::Vector2d Camera::Project(const Eigen::Vector3d& p) const {
  const double iz = 1.0 / p.z();
  const Eigen::Vector2d d = Distort({p.x() * iz, p.y() * iz});
  return {fx_ * d.x() + cx_, fy_ * d.y() + cy_};
}

Eigen::Vector3d Camera::Unproject(const Eigen::Vector2d& px) const {
  const Eigen::Vector2d n = Undistort({(px.x() - cx_) / fx_, (px.y() - cy_) / fy_});
  return {n.x(), n.y(), 1.0};
}

Eigen::Vector2d Camera::UndistortPixel(const Eigen::Vector2d& px) const {
  const Eigen::Vector3d r = Unproject(px);
  return {fx_ * r.x() + cx_, fy_ * r.y() + cy_};
}

Eigen::Vector2d Camera::DistortPixel(const Eigen::Vector2d& ideal) const {
  return Project({(ideal.x() - cx_) / fx_, (ideal.y() - cy_) / fy_, 1.0});
}

Camera Camera::Scaled(double f) const {
  // Pixel centres: u' + 0.5 = f (u + 0.5).
  return Camera(static_cast<int>(std::lround(width_ * f)),
                static_cast<int>(std::lround(height_ * f)), fx_ * f, fy_ * f, (cx_ + 0.5) * f - 0.5,
                (cy_ + 0.5) * f - 0.5, distortion_);
}

Camera Camera::Binned(int k) const {
  // Block u' holds pixels k u' .. k u' + k - 1, whose centre is u = k u' + (k - 1) / 2.
  const double f = 1.0 / k;
  return Camera(width_ / k, height_ / k, fx_ * f, fy_ * f, (cx_ + 0.5) * f - 0.5,
                (cy_ + 0.5) * f - 0.5, distortion_);
}

}  // namespace tribors
