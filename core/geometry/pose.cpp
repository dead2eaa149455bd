#include "core/geometry/pose.hpp"

#include <algorithm>
#include <cmath>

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

double RotationAngle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const double c = ((a.transpose() * b).trace() - 1.0) * 0.5;
  return std::acos(std::clamp(c, -1.0, 1.0));
}

}  // namespace tribors
