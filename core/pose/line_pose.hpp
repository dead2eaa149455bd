#pragma once
/// Pose from 3D model lines matched to 2D image lines: Levenberg-Marquardt on point-to-line
/// residuals with a robust loss, and the pose covariance from the final Jacobian.
///
/// Each correspondence is a 3D segment of the model (the visible part of an edge, model frame)
/// and an image segment. The residuals are the distances [px] of the projected 3D end points to
/// the image segment's infinite line (in undistorted pixel coordinates), so broken and shortened
/// segments constrain the pose as well as whole ones: a segment only has to lie on the edge's
/// line. Fixed-size Eigen types only; nothing allocates.

#include <Eigen/Core>
#include <span>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"

namespace tribors {

struct LineCorrespondence {
  Eigen::Vector3d model_a, model_b;  ///< [m] 3D segment end points, model frame
  Eigen::Vector2d image_a, image_b;  ///< [px] image segment end points (distorted pixels)
  double weight = 1.0;               ///< prior weight (e.g. 1 for silhouettes, less for others)
};

struct LinePoseOptions {
  int max_iterations = 20;
  double huber_px = 1.5;         ///< [px] residuals beyond this are down-weighted (Huber)
  double stop_step = 1e-7;       ///< stop when the update is this small (rad, m relative)
  double initial_lambda = 1e-3;  ///< LM damping, relative to the Hessian diagonal
  double min_depth_m = 1e-3;     ///< poses putting a point closer than this are rejected
  /// [px] The covariance scales the inverse Hessian by the residual variance, taken as at least
  /// this squared: the line extractor places clean edges to about 0.3 px, and four segments on a
  /// drawn square fit exactly without the pose being exact.
  double min_sigma_px = 0.3;
};

using Mat6 = Eigen::Matrix<double, 6, 6>;

/// [w]x, the matrix of the cross product w x (.): under the left perturbation exp([omega]) R of
/// a pose, a point R X moves by -[R X]x omega.
inline Eigen::Matrix3d Skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d s;
  s << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return s;
}

struct LinePoseResult {
  Pose camera_from_model;
  /// Of (rotation vector [rad], translation [m]), left perturbation exp([omega]) R, t + dt:
  /// the inverse Gauss-Newton Hessian x max(residual variance, min_sigma_px^2).
  Mat6 covariance = Mat6::Zero();
  double rms_px = 0;  ///< RMS point-to-line residual at the end [px]
  int iterations = 0;
  int used = 0;  ///< correspondences with a valid image line
  bool converged = false;
};

/// Refines `initial` (camera_from_model). Needs at least 3 correspondences with non-degenerate
/// image lines (6 residuals for 6 unknowns); returns converged = false (and the initial pose)
/// otherwise.
LinePoseResult RefineLinePose(const Pose& initial, std::span<const LineCorrespondence> lines,
                              const Camera& camera, const LinePoseOptions& options = {});

/// The RMS point-to-line residual [px] of a pose, without refinement.
double LineResidualRms(const Pose& camera_from_model, std::span<const LineCorrespondence> lines,
                       const Camera& camera);

}  // namespace tribors
