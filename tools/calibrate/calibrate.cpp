#include "tools/calibrate/calibrate.hpp"

#include <algorithm>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>

#include "tools/common/error.hpp"

namespace tribors::tools {

bool ParseTargetKind(const std::string& name, TargetKind* kind) {
  if (name == "chessboard") {
    *kind = TargetKind::kChessboard;
    return true;
  }
  if (name == "circles") {
    *kind = TargetKind::kCircles;
    return true;
  }
  return false;
}

const char* TargetKindName(TargetKind kind) {
  return kind == TargetKind::kChessboard ? "chessboard" : "circles";
}

std::vector<cv::Point3f> TargetPoints(const Target& target) {
  std::vector<cv::Point3f> out;
  out.reserve(static_cast<std::size_t>(target.cols * target.rows));
  for (int r = 0; r < target.rows; ++r)
    for (int c = 0; c < target.cols; ++c)
      out.emplace_back(static_cast<float>(c * target.spacing),
                       static_cast<float>(r * target.spacing), 0.0f);
  return out;
}

bool FindTarget(const cv::Mat& grey, const Target& target, std::vector<cv::Point2f>* points) {
  points->clear();
  const cv::Size grid(target.cols, target.rows);
  if (target.kind == TargetKind::kChessboard) {
    // The sector-based detector: sub-pixel corners of its own, robust to blur and uneven light.
    return cv::findChessboardCornersSB(
               grey, grid, *points,
               cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY) &&
           points->size() == static_cast<std::size_t>(target.cols * target.rows);
  }
  // Dark circles on a light ground; blobs up to a twentieth of the image (a close target).
  cv::SimpleBlobDetector::Params p;
  p.filterByColor = true;
  p.blobColor = 0;
  p.minArea = 12;
  p.maxArea = static_cast<float>(grey.total()) / 20.0f;
  p.filterByInertia = true;
  p.minInertiaRatio = 0.1f;
  p.filterByConvexity = true;
  p.minConvexity = 0.8f;
  const cv::Ptr<cv::FeatureDetector> blobs = cv::SimpleBlobDetector::create(p);
  return cv::findCirclesGrid(grey, grid, *points, cv::CALIB_CB_SYMMETRIC_GRID, blobs) &&
         points->size() == static_cast<std::size_t>(target.cols * target.rows);
}

CalibrationFit CalibrateIntrinsics(const std::vector<std::vector<cv::Point2f>>& views,
                                   const Target& target, cv::Size size,
                                   const CalibrateOptions& options) {
  if (views.size() < 3)
    throw InputError("calibration needs the target in at least 3 images, got " +
                     std::to_string(views.size()));
  const std::vector<cv::Point3f> object = TargetPoints(target);
  const std::vector<std::vector<cv::Point3f>> objects(views.size(), object);
  int flags = 0;
  if (!options.fit_k3) flags |= cv::CALIB_FIX_K3;
  if (options.fix_aspect) flags |= cv::CALIB_FIX_ASPECT_RATIO;  // fx / fy of K below: 1
  if (options.zero_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  cv::Mat K = cv::Mat::eye(3, 3, CV_64F), D = cv::Mat::zeros(1, 5, CV_64F);
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat sigma_intrinsics, sigma_extrinsics, view_errors;
  CalibrationFit fit;
  fit.rms_px = cv::calibrateCamera(
      objects, views, size, K, D, rvecs, tvecs, sigma_intrinsics, sigma_extrinsics, view_errors,
      flags, cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12));
  const auto d = [&](int i) { return i < D.cols * D.rows ? D.at<double>(i) : 0.0; };
  fit.camera = Camera(size.width, size.height, K.at<double>(0, 0), K.at<double>(1, 1),
                      K.at<double>(0, 2), K.at<double>(1, 2), {d(0), d(1), d(2), d(3), d(4)});
  std::string why;
  if (!fit.camera.IsValid(&why))
    throw InputError("calibration gave no usable camera (" + why +
                     "): the views may be too few or too much alike");
  for (int i = 0; i < 9 && i < sigma_intrinsics.rows; ++i)
    fit.sigma[i] = sigma_intrinsics.at<double>(i);
  for (std::size_t v = 0; v < views.size(); ++v) {
    fit.view_rms_px.push_back(view_errors.at<double>(static_cast<int>(v)));
    const cv::Vec3d r = rvecs[v], t = tvecs[v];
    fit.camera_from_target.push_back(
        Pose::FromRvecT(Eigen::Vector3d(r[0], r[1], r[2]), Eigen::Vector3d(t[0], t[1], t[2])));
  }
  return fit;
}

std::vector<std::size_t> SuspectViews(const CalibrationFit& fit) {
  std::vector<std::size_t> out;
  if (fit.view_rms_px.empty()) return out;
  std::vector<double> sorted = fit.view_rms_px;
  std::sort(sorted.begin(), sorted.end());
  const double median = sorted[sorted.size() / 2];
  for (std::size_t v = 0; v < fit.view_rms_px.size(); ++v) {
    const double e = fit.view_rms_px[v];
    if (e > kSuspectViewFactor * median && e > kSuspectViewMinPx) out.push_back(v);
  }
  return out;
}

}  // namespace tribors::tools
