#pragma once
/// Rigid transforms. A Pose maps points of frame B to frame A: x_A = R * x_B + t. The name of a
/// variable says which frames it connects: `camera_from_model` maps model points into the camera.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace tribors {

struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< rotation, orthonormal, det +1
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      ///< [model units, metres by convention]

  [[nodiscard]] Eigen::Vector3d apply(const Eigen::Vector3d& x) const { return R * x + t; }
  [[nodiscard]] Pose inverse() const { return {R.transpose(), -(R.transpose() * t)}; }
  /// (this * other)(x) = this(other(x)).
  [[nodiscard]] Pose operator*(const Pose& other) const { return {R * other.R, R * other.t + t}; }

  /// From an axis-angle vector (theta * u, an OpenCV rvec) and a translation.
  static Pose FromRvecT(const Eigen::Vector3d& rvec, const Eigen::Vector3d& t);
  /// The axis-angle vector of R (OpenCV rvec convention).
  [[nodiscard]] Eigen::Vector3d rvec() const;
  /// Camera at `eye` looking at `target`, with `up` projecting upwards in the image (-y).
  /// Returns camera_from_world in OpenCV's camera convention (x right, y down, z forward).
  static Pose LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                     const Eigen::Vector3d& up);
};

/// R = Rz(rz) * Ry(ry) * Rx(rx) from (rx, ry, rz) in degrees: the cell's convention (`[cell]
/// camera_to_cell.rpy_deg`, the Modbus pose registers).
Eigen::Matrix3d RotationFromRpyDeg(const Eigen::Vector3d& rpy_deg);
/// The inverse of RotationFromRpyDeg: rx, rz in (-180, 180], ry in [-90, 90]. At gimbal lock
/// (ry = +-90 deg) only rz - rx (or rz + rx) is defined, and rx = 0 is returned.
Eigen::Vector3d RpyDegFromRotation(const Eigen::Matrix3d& R);

/// Rotation angle [rad] between two rotations.
double RotationAngle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

}  // namespace tribors
