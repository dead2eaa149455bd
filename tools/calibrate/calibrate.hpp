#pragma once
/// Camera intrinsics from images of a planar calibration target (`tribors calibrate`): the
/// target's points found in each image (OpenCV's chessboard and circle-grid detectors, the
/// chessboard corners refined to sub-pixel), then cv::calibrateCamera with the distortion model
/// of the calibration files (k1 k2 p1 p2 k3; k3 fixed at 0 unless asked for: few views of a
/// plane cannot pin it down and it spoils the image corners when free).
///
/// And the camera's pose in the cell (`tribors calibrate-cell`): a chessboard lying at a known
/// place, its corners numbered from a fixed corner of the board (OrientChessboard), located by a
/// pose fit over all its images at once (LocateTarget).

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"

namespace tribors::tools {

enum class TargetKind {
  kChessboard,  ///< cols x rows inner corners, `spacing` the square size
  kCircles,     ///< symmetric grid of cols x rows circles, `spacing` the centre distance
};

struct Target {
  TargetKind kind = TargetKind::kChessboard;
  int cols = 0, rows = 0;  ///< points per row, rows
  double spacing = 0;      ///< [m] (or any length unit: the poses come out in it)
};

/// "chessboard" / "circles" -> kind; false for anything else.
bool ParseTargetKind(const std::string& name, TargetKind* kind);
const char* TargetKindName(TargetKind kind);

/// The target's points in its own plane (z = 0), row by row, in the order FindTarget() returns
/// their images.
std::vector<cv::Point3f> TargetPoints(const Target& target);

/// Where TargetPoints(target) appear in `camera`'s image with the target at camera_from_target.
std::vector<cv::Point2f> ProjectTarget(const Target& target, const Camera& camera,
                                       const Pose& camera_from_target);

/// The target's points in an 8-bit grey image, in TargetPoints() order; false when the whole
/// grid is not found.
bool FindTarget(const cv::Mat& grey, const Target& target, std::vector<cv::Point2f>* points);

struct CalibrateOptions {
  bool fit_k3 = false;           ///< free the third radial coefficient
  bool fix_aspect = false;       ///< fx = fy (square pixels)
  bool zero_tangential = false;  ///< p1 = p2 = 0
};

struct CalibrationFit {
  Camera camera;
  double rms_px = 0;  ///< over all points of all views
  std::vector<double> view_rms_px;
  std::vector<Pose> camera_from_target;  ///< per view
  /// One standard deviation of fx, fy, cx, cy [px] and k1, k2, p1, p2, k3 (OpenCV's estimate
  /// from the final Jacobian; 0 for a fixed parameter).
  double sigma[9] = {};
};

/// Needs at least 3 views of the same target, all from images of `size`.
CalibrationFit CalibrateIntrinsics(const std::vector<std::vector<cv::Point2f>>& views,
                                   const Target& target, cv::Size size,
                                   const CalibrateOptions& options);

/// A view whose RMS error is over this many times the median view's (and over
/// kSuspectViewMinPx) is suspect: the target moved or blurred, or its points were mis-detected.
constexpr double kSuspectViewFactor = 3.0;
constexpr double kSuspectViewMinPx = 0.3;
/// Indices of the suspect views of `fit`, ascending.
std::vector<std::size_t> SuspectViews(const CalibrationFit& fit);

/// Numbers a found chessboard's corners from a fixed corner of the physical board, so that its
/// frame does not depend on how the detector walked the grid: the origin is the inner corner
/// next to the board's dark corner square, x runs along its row of `cols` corners, y along its
/// column of `rows` corners, z = x * y points into the board (away from the camera, which sees
/// the printed side). A board with cols + rows odd has a dark corner square at one of the two
/// ends the detector can start from and a light one at the other; with cols + rows even (and for
/// circle grids) both ends look alike, and false is returned with the reason in *why. False too
/// when the two corner squares are not both in the image or do not differ clearly in grey.
bool OrientChessboard(const cv::Mat& grey, const Target& target, std::vector<cv::Point2f>* points,
                      std::string* why);

/// The target's pose from views of it taken with one fixed camera that did not move, nor did the
/// target (several images average the noise out).
struct TargetFit {
  Pose camera_from_target;              ///< fitted to the points of all views at once
  double rms_px = 0;                    ///< over all points of all views, at camera_from_target
  std::vector<double> view_rms_px;      ///< per view, at camera_from_target
  std::vector<double> view_own_rms_px;  ///< per view, at the view's own best pose
  std::vector<Pose> view_camera_from_target;  ///< per view, its own best pose
  /// Views that disagree with the others (kMovedViewFactor), ascending. With two views that
  /// disagree, both.
  std::vector<std::size_t> moved_views;
  /// From the image noise alone (the points' residuals and the final Jacobian; not the
  /// calibration's own error): the covariance of the camera's position in the target frame
  /// [target units^2], and one standard deviation of the rotation [deg], its largest over all
  /// axes.
  Eigen::Matrix3d camera_position_covariance = Eigen::Matrix3d::Zero();
  double sigma_rotation_deg = 0;
};

/// Needs at least one view; each view has TargetPoints(target).size() points of an image of
/// `camera`'s size.
TargetFit LocateTarget(const std::vector<std::vector<cv::Point2f>>& views, const Target& target,
                       const Camera& camera);

/// A view fits the other views' own poses (their median) worse than this many times its own
/// error plus kMovedViewMinPx: the target or the camera moved between the images.
constexpr double kMovedViewFactor = 2.0;
constexpr double kMovedViewMinPx = 0.3;

}  // namespace tribors::tools
