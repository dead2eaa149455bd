#include "core/geometry/pose.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace tribors {

Pose Pose::FromRvecT(const Eigen::Vector3d& rvec, const Eigen::Vector3d& t) {
  Pose p;
  const double angle = rvec.norm();
  if (angle > 0.0) p.R = Eigen::AngleAxisd(angle, rvec / angle).toRotationMatrix();
  p.t = t;
  return p;
}

Eigen::Vector3d Pose::rvec() const {
  const Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}

Pose Pose::LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                  const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(up);
  if (x.norm() < 1e-9) x = z.unitOrthogonal();  // looking along `up`: any right vector will do
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);  // points down in the image
  Pose world_from_camera;
  world_from_camera.R.col(0) = x;
  world_from_camera.R.col(1) = y;
  world_from_camera.R.col(2) = z;
  world_from_camera.t = eye;
  return world_from_camera.inverse();
}

Eigen::Matrix3d RotationFromRpyDeg(const Eigen::Vector3d& rpy_deg) {
  constexpr double kDeg = std::numbers::pi / 180.0;
  const double cx = std::cos(rpy_deg.x() * kDeg), sx = std::sin(rpy_deg.x() * kDeg);
  const double cy = std::cos(rpy_deg.y() * kDeg), sy = std::sin(rpy_deg.y() * kDeg);
  const double cz = std::cos(rpy_deg.z() * kDeg), sz = std::sin(rpy_deg.z() * kDeg);
  Eigen::Matrix3d R;
  R << cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx,  //
      sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx,   //
      -sy, cy * sx, cy * cx;
  return R;
}

Eigen::Vector3d RpyDegFromRotation(const Eigen::Matrix3d& R) {
  // R20 = -sin(ry), R21 = cos(ry) sin(rx), R22 = cos(ry) cos(rx), R10 = sin(rz) cos(ry),
  // R00 = cos(rz) cos(ry).
  const double s = std::clamp(-R(2, 0), -1.0, 1.0);
  const double ry = std::asin(s);
  double rx = 0, rz = 0;
  if (std::abs(s) < 1.0 - 1e-9) {
    rx = std::atan2(R(2, 1), R(2, 2));
    rz = std::atan2(R(1, 0), R(0, 0));
  } else {  // gimbal lock
    rz = std::atan2(-R(0, 1), R(1, 1));
  }
  return {rx * 180.0 / std::numbers::pi, ry * 180.0 / std::numbers::pi,
          rz * 180.0 / std::numbers::pi};
}

double RotationAngle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const double c = ((a.transpose() * b).trace() - 1.0) * 0.5;
  return std::acos(std::clamp(c, -1.0, 1.0));
}

}  // namespace tribors
