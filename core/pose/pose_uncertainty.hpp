#pragma once
/// How well a pose is determined, in image terms: the 1-sigma uncertainty of projected model points
/// under a pose covariance (RefineLinePose()'s, of the left perturbation exp([omega]) R, t + dt).

#include <Eigen/Core>
#include <span>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"
#include "core/pose/line_pose.hpp"

namespace tribors {

/// The largest, over `points` (model frame) in front of the camera, of the 1-sigma image
/// displacement [px] along its worst direction: sqrt of the largest eigenvalue of
/// J C J^T, J the 2x6 Jacobian of the ideal (undistorted) pinhole projection. 0 when no point is in
/// front of the camera. Allocation-free.
double MaxPointSigmaPx(const Pose& camera_from_model, const Mat6& covariance,
                       std::span<const Eigen::Vector3d> points, const Camera& camera);

}  // namespace tribors
