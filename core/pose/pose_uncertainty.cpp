#include "core/pose/pose_uncertainty.hpp"

#include <algorithm>
#include <cmath>

namespace tribors {

double MaxPointSigmaPx(const Pose& camera_from_model, const Mat6& covariance,
                       std::span<const Eigen::Vector3d> points, const Camera& camera) {
  double worst = 0;
  for (const Eigen::Vector3d& X : points) {
    const Eigen::Vector3d RX = camera_from_model.R * X;
    const Eigen::Vector3d p = RX + camera_from_model.t;
    if (!(p.z() > 0)) continue;
    const double iz = 1.0 / p.z();
    Eigen::Matrix<double, 2, 3> dproj;
    dproj << camera.fx() * iz, 0, -camera.fx() * p.x() * iz * iz,  //
        0, camera.fy() * iz, -camera.fy() * p.y() * iz * iz;
    Eigen::Matrix<double, 2, 6> J;
    J.leftCols<3>() = -dproj * Skew(RX);  // d p / d omega = -[R X]x
    J.rightCols<3>() = dproj;             // d p / d t = I
    const Eigen::Matrix2d C = J * covariance * J.transpose();
    const double half_trace = 0.5 * C.trace();
    const double largest =
        half_trace + std::sqrt(std::max(0.0, half_trace * half_trace - C.determinant()));
    worst = std::max(worst, std::sqrt(std::max(0.0, largest)));
  }
  return worst;
}

}  // namespace tribors
