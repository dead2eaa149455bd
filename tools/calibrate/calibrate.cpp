#include "tools/calibrate/calibrate.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>

#include "tools/common/calibration.hpp"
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

std::vector<cv::Point2f> ProjectTarget(const Target& target, const Camera& camera,
                                       const Pose& camera_from_target) {
  const Eigen::Vector3d r = camera_from_target.rvec(), t = camera_from_target.t;
  std::vector<cv::Point2f> out;
  cv::projectPoints(TargetPoints(target), cv::Vec3d(r.x(), r.y(), r.z()),
                    cv::Vec3d(t.x(), t.y(), t.z()), CameraMatrix(camera), DistortionVector(camera),
                    out);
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
  // The fit runs in units of the spacing (points 1 apart) and the translations are scaled back:
  // OpenCV's tolerances are absolute, and a spacing of 1e-5 pinned cx, cy at the image centre
  // with fx 1.4% off (the same images with 0.03 or 30 gave the right camera).
  Target unit = target;
  unit.spacing = 1.0;
  const std::vector<cv::Point3f> object = TargetPoints(unit);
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
    fit.camera_from_target.push_back(Pose::FromRvecT(
        Eigen::Vector3d(r[0], r[1], r[2]),
        target.spacing * Eigen::Vector3d(t[0], t[1], t[2])));  // back to the target's units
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

namespace {

/// Mean grey level of the pixels within r px of p; false when that disc leaves the image.
bool MeanGrey(const cv::Mat& grey, cv::Point2f p, float r, double* mean) {
  const int x0 = static_cast<int>(std::floor(p.x - r)), x1 = static_cast<int>(std::ceil(p.x + r));
  const int y0 = static_cast<int>(std::floor(p.y - r)), y1 = static_cast<int>(std::ceil(p.y + r));
  if (!std::isfinite(p.x) || !std::isfinite(p.y) || x0 < 0 || y0 < 0 || x1 >= grey.cols ||
      y1 >= grey.rows)
    return false;
  double sum = 0;
  int n = 0;
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x)
      if ((x - p.x) * (x - p.x) + (y - p.y) * (y - p.y) <= r * r) {
        sum += grey.at<std::uint8_t>(y, x);
        ++n;
      }
  if (n == 0) return false;
  *mean = sum / n;
  return true;
}

/// A board whose two ends' corner squares differ by less than this share of the contrast
/// between neighbouring squares cannot be oriented.
constexpr double kOrientMinShare = 0.5;
/// Nor one whose neighbouring squares differ by less than this [grey levels].
constexpr double kOrientMinContrast = 10.0;

Pose ToPose(const cv::Mat& rvec, const cv::Mat& tvec) {
  return Pose::FromRvecT({rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2)},
                         {tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)});
}

/// The camera as OpenCV's functions take it.
struct Intrinsics {
  cv::Mat K, D;
};

/// RMS distance [px] between `image` and `object` projected at (rvec, tvec).
double RmsPx(const std::vector<cv::Point3f>& object, const std::vector<cv::Point2f>& image,
             const cv::Mat& rvec, const cv::Mat& tvec, const Intrinsics& in) {
  std::vector<cv::Point2f> projected;
  cv::projectPoints(object, rvec, tvec, in.K, in.D, projected);
  double sum = 0;
  for (std::size_t i = 0; i < image.size(); ++i) {
    const cv::Point2f d = projected[i] - image[i];
    sum += d.x * d.x + d.y * d.y;
  }
  return image.empty() ? 0.0 : std::sqrt(sum / static_cast<double>(image.size()));
}

}  // namespace

bool OrientChessboard(const cv::Mat& grey, const Target& target, std::vector<cv::Point2f>* points,
                      std::string* why) {
  const int cols = target.cols, rows = target.rows;
  if (target.kind != TargetKind::kChessboard) {
    *why =
        "a symmetric circle grid looks the same from either end, so its origin cannot be told; "
        "use a chessboard with cols + rows odd (e.g. 9x6)";
    return false;
  }
  if ((cols + rows) % 2 == 0) {
    *why = "a " + std::to_string(cols) + "x" + std::to_string(rows) +
           " chessboard (cols + rows even) looks the same after a half turn, so its origin cannot "
           "be told; use one with cols + rows odd (e.g. 9x6)";
    return false;
  }
  std::vector<cv::Point2f>& q = *points;
  if (cols < 3 || rows < 3 || q.size() != static_cast<std::size_t>(cols * rows)) {
    *why = "expected " + std::to_string(cols * rows) + " corners, got " + std::to_string(q.size());
    return false;
  }
  const auto at = [&](int c, int r) { return q[static_cast<std::size_t>(r * cols + c)]; };
  // The printed side faces the camera, so x * y must point away from it: in the image (y down),
  // x turns clockwise into y. A grid walked the other way round is mirrored row by row.
  cv::Point2f dx = at(1, 0) - at(0, 0), dy = at(0, 1) - at(0, 0);
  if (dx.x * dy.y - dx.y * dy.x < 0) {
    for (int r = 0; r < rows; ++r)
      std::reverse(q.begin() + r * cols, q.begin() + (r + 1) * cols);
    dx = at(1, 0) - at(0, 0);
    dy = at(0, 1) - at(0, 0);
  }
  // The two ends the grid can be walked from: the corner squares beyond (0, 0) and beyond
  // (cols - 1, rows - 1), and for the contrast two neighbouring squares inside the grid.
  const cv::Point2f end = at(cols - 1, rows - 1);
  const cv::Point2f end_dx = end - at(cols - 2, rows - 1), end_dy = end - at(cols - 1, rows - 2);
  const cv::Point2f start_square = at(0, 0) - 0.5f * (dx + dy);
  const cv::Point2f end_square = end + 0.5f * (end_dx + end_dy);
  const cv::Point2f inner_a = 0.25f * (at(0, 0) + at(1, 0) + at(0, 1) + at(1, 1));
  const cv::Point2f inner_b = 0.25f * (at(1, 0) + at(2, 0) + at(1, 1) + at(2, 1));
  const float side = std::min({std::hypot(dx.x, dx.y), std::hypot(dy.x, dy.y),
                               std::hypot(end_dx.x, end_dx.y), std::hypot(end_dy.x, end_dy.y)});
  const float r = std::max(0.5f, 0.25f * side);
  double g_start = 0, g_end = 0, g_a = 0, g_b = 0;
  if (!MeanGrey(grey, start_square, r, &g_start) || !MeanGrey(grey, end_square, r, &g_end)) {
    *why = "the board's corner squares are not both in the image";
    return false;
  }
  if (!MeanGrey(grey, inner_a, r, &g_a) || !MeanGrey(grey, inner_b, r, &g_b) ||
      std::abs(g_a - g_b) < kOrientMinContrast) {
    *why = "the board's squares differ by less than " +
           std::to_string(static_cast<int>(kOrientMinContrast)) + " grey levels";
    return false;
  }
  if (std::abs(g_start - g_end) < kOrientMinShare * std::abs(g_a - g_b)) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "the board's two corner squares look alike (grey %.0f and %.0f; its squares "
                  "%.0f and %.0f): covered, glaring or not a %dx%d board",
                  g_start, g_end, g_a, g_b, cols, rows);
    *why = buf;
    return false;
  }
  if (g_start > g_end) std::reverse(q.begin(), q.end());  // a half turn: start at the dark end
  return true;
}

TargetFit LocateTarget(const std::vector<std::vector<cv::Point2f>>& views, const Target& target,
                       const Camera& camera) {
  // In units of the spacing, scaled back at the end, as in CalibrateIntrinsics: a spacing of
  // 1e-9 left 1.99 px RMS and the rotation 5 degrees off.
  Target unit = target;
  unit.spacing = 1.0;
  const std::vector<cv::Point3f> object = TargetPoints(unit);
  if (views.empty()) throw InputError("locating the target needs at least one view of it");
  const Intrinsics in{CameraMatrix(camera), DistortionVector(camera)};
  const cv::TermCriteria until(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12);
  TargetFit fit;
  std::vector<cv::Point3f> all_object;
  std::vector<cv::Point2f> all_image;
  std::vector<cv::Mat> own_r, own_t;  // each view's own pose
  cv::Mat best_r, best_t;
  double best_rms = 0;
  for (const std::vector<cv::Point2f>& view : views) {
    if (view.size() != object.size())
      throw InputError("a view has " + std::to_string(view.size()) + " points, the target " +
                       std::to_string(object.size()));
    cv::Mat rvec, tvec;
    // IPPE: the planar solution, then Levenberg-Marquardt on the reprojection error.
    cv::solvePnP(object, view, in.K, in.D, rvec, tvec, false, cv::SOLVEPNP_IPPE);
    cv::solvePnPRefineLM(object, view, in.K, in.D, rvec, tvec, until);
    const double rms = RmsPx(object, view, rvec, tvec, in);
    fit.view_own_rms_px.push_back(rms);
    fit.view_camera_from_target.push_back(ToPose(rvec, tvec));
    own_r.push_back(rvec);
    own_t.push_back(tvec);
    if (best_r.empty() || rms < best_rms) {
      best_r = rvec.clone();
      best_t = tvec.clone();
      best_rms = rms;
    }
    all_object.insert(all_object.end(), object.begin(), object.end());
    all_image.insert(all_image.end(), view.begin(), view.end());
  }
  cv::Mat rvec = best_r, tvec = best_t;
  cv::solvePnPRefineLM(all_object, all_image, in.K, in.D, rvec, tvec, until);
  fit.camera_from_target = ToPose(rvec, tvec);
  fit.rms_px = RmsPx(all_object, all_image, rvec, tvec, in);
  for (const std::vector<cv::Point2f>& view : views)
    fit.view_rms_px.push_back(RmsPx(object, view, rvec, tvec, in));
  // Each view at the other views' own poses: one that moved fits none of them, the others fit
  // each other (so the median over the others tells which one moved).
  for (std::size_t v = 0; v < views.size() && views.size() > 1; ++v) {
    std::vector<double> at_others;
    for (std::size_t w = 0; w < views.size(); ++w)
      if (w != v) at_others.push_back(RmsPx(object, views[v], own_r[w], own_t[w], in));
    std::sort(at_others.begin(), at_others.end());
    const std::size_t m = at_others.size();
    const double median =
        m % 2 ? at_others[m / 2] : 0.5 * (at_others[m / 2 - 1] + at_others[m / 2]);
    if (median > kMovedViewFactor * fit.view_own_rms_px[v] + kMovedViewMinPx)
      fit.moved_views.push_back(v);
  }

  // Covariance of (rvec, tvec): s^2 (J^T J)^-1, s^2 the residuals' variance.
  std::vector<cv::Point2f> projected;
  cv::Mat J;
  cv::projectPoints(all_object, rvec, tvec, in.K, in.D, projected, J);
  const int n = static_cast<int>(all_image.size());
  const double s2 = std::pow(fit.rms_px, 2) * 2 * n / std::max(1, 2 * n - 6);
  Eigen::Matrix<double, 6, 6> jtj = Eigen::Matrix<double, 6, 6>::Zero();
  for (int row = 0; row < 2 * n; ++row) {
    Eigen::Matrix<double, 6, 1> g;
    for (int k = 0; k < 6; ++k)
      g(k) = J.at<double>(row, k);  // columns 0-2 rvec, 3-5 tvec
    jtj += g * g.transpose();
  }
  const Eigen::Matrix<double, 6, 6> cov = s2 * jtj.inverse();
  // Through the camera's position in the target frame, -R^T t, and the rotation's increment,
  // by central differences.
  const Eigen::Matrix<double, 6, 1> x0(rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2),
                                       tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  const auto pose_of = [](const Eigen::Matrix<double, 6, 1>& x) {
    return Pose::FromRvecT(x.head<3>(), x.tail<3>());
  };
  const Pose p0 = pose_of(x0);
  Eigen::Matrix<double, 3, 6> d_position, d_rotation;
  constexpr double kStep = 1e-6;
  for (int k = 0; k < 6; ++k) {
    Eigen::Matrix<double, 6, 1> plus = x0, minus = x0;
    plus(k) += kStep;
    minus(k) -= kStep;
    const Pose a = pose_of(plus), b = pose_of(minus);
    d_position.col(k) = (a.inverse().t - b.inverse().t) / (2 * kStep);
    const Eigen::AngleAxisd da(a.R * p0.R.transpose()), db(b.R * p0.R.transpose());
    d_rotation.col(k) = (da.angle() * da.axis() - db.angle() * db.axis()) / (2 * kStep);
  }
  fit.camera_position_covariance = d_position * cov * d_position.transpose();
  const Eigen::Matrix3d cov_rotation = d_rotation * cov * d_rotation.transpose();
  const double largest =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov_rotation).eigenvalues().maxCoeff();
  fit.sigma_rotation_deg = std::sqrt(std::max(0.0, largest)) * 180.0 / std::numbers::pi;
  // Back to the target's units: the translations scale, the covariance with the square.
  const double s = target.spacing;
  fit.camera_from_target.t *= s;
  for (Pose& p : fit.view_camera_from_target)
    p.t *= s;
  fit.camera_position_covariance *= s * s;
  return fit;
}

}  // namespace tribors::tools
