#pragma once
/// Line segment detection quality against ground-truth edges, and the ViSP Castle-simu ground
/// truth.
///
/// Recall: the share of the ground-truth edge length (edges of at least `min_gt_length_px`,
/// sampled every `sample_step_px`) lying within `max_distance_px` (point-to-segment distance) and
/// `max_angle_deg` (undirected line angle) of some detected segment.
/// Precision: the share of the detected segment length (sampled the same way) lying within the
/// same distance and angle of some ground-truth edge (of any length).
/// Image audit (when the image is passed): a ground-truth sample is "stepless" when the image
/// shows no grey-level step across the edge's line anywhere within `max_distance_px` of it (the
/// mean grey 1..3 px on one side differs from the other side's by less than `min_step_grey` at
/// every offset): no detector can find an edge there, so the ground truth and the image disagree
/// (a model edge that is not in the rendered scene). recall_where_image_steps() leaves those
/// samples out; recall() counts everything, as the metric is defined.

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"
#include "core/image.hpp"
#include "core/lines/segment.hpp"

namespace tribors::tools {

/// A ground-truth edge in the image [px], OpenCV convention ((0,0) = centre of the top-left
/// pixel).
struct GtEdge {
  Eigen::Vector2d a = Eigen::Vector2d::Zero();
  Eigen::Vector2d b = Eigen::Vector2d::Zero();
};

struct LineMatchParams {
  double max_distance_px = 2.0;    ///< [px] point-to-segment distance
  double max_angle_deg = 3.0;      ///< [deg] between the (undirected) lines
  double sample_step_px = 2.0;     ///< [px] spacing of the length samples
  double min_gt_length_px = 10.0;  ///< [px] shorter ground-truth edges do not count for recall
  double min_step_grey = 2.0;      ///< [grey levels] image audit: smaller steps are "stepless"
};

struct LineScore {
  double gt_length_px = 0;            ///< [px] ground-truth length that counts for recall
  double gt_matched_px = 0;           ///< [px] of it near a detection
  double detected_length_px = 0;      ///< [px] total detected length
  double detected_matched_px = 0;     ///< [px] of it near a ground-truth edge
  double gt_stepless_px = 0;          ///< [px] of gt_length_px without an image step (audit)
  double gt_stepless_matched_px = 0;  ///< [px] of that near a detection

  /// 1 when there is nothing to find.
  [[nodiscard]] double recall() const {
    return gt_length_px > 0 ? gt_matched_px / gt_length_px : 1.0;
  }
  /// Recall over the ground-truth length where the image shows a step (equals recall() without
  /// an image audit).
  [[nodiscard]] double recall_where_image_steps() const {
    const double len = gt_length_px - gt_stepless_px;
    return len > 0 ? (gt_matched_px - gt_stepless_matched_px) / len : 1.0;
  }
  /// Share of the ground-truth length without an image step.
  [[nodiscard]] double stepless_share() const {
    return gt_length_px > 0 ? gt_stepless_px / gt_length_px : 0.0;
  }
  /// 1 when nothing was detected.
  [[nodiscard]] double precision() const {
    return detected_length_px > 0 ? detected_matched_px / detected_length_px : 1.0;
  }
  LineScore& operator+=(const LineScore& o) {
    gt_length_px += o.gt_length_px;
    gt_matched_px += o.gt_matched_px;
    detected_length_px += o.detected_length_px;
    detected_matched_px += o.detected_matched_px;
    gt_stepless_px += o.gt_stepless_px;
    gt_stepless_matched_px += o.gt_stepless_matched_px;
    return *this;
  }
};

/// Scores one image; with `image` (the frame the segments came from) also the image audit.
LineScore ScoreLines(std::span<const GtEdge> gt, std::span<const Segment> detected,
                     const LineMatchParams& params = {}, const ImageView* image = nullptr);

/// Point-to-segment distance [px].
double PointSegmentDistance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                            const Eigen::Vector2d& b);

/// One image of a dataset with its ground-truth edges.
struct GtImage {
  std::string image_path;
  std::vector<GtEdge> edges;
  Pose camera_from_model;  ///< the pose the image was rendered at
};

/// The 40 images of ViSP's mbt-depth/Castle-simu under `visp_root` (the ViSP-images directory),
/// with the visible edges of Models/chateau.cao (crease, silhouette and wire edges; coplanar
/// `flat` edges excluded; hidden parts removed by core/wireframe/visibility) for the poses of
/// CameraPose/Camera_%03d.txt (4x4 camera-from-model matrices, metres) and the camera
/// fx = fy = 700, cx = 320, cy = 240, 640 x 480, no distortion. Throws InputError when a file is
/// missing or malformed.
std::vector<GtImage> CastleSimuGroundTruth(const std::string& visp_root);

/// The camera of the Castle-simu images (above).
Camera CastleSimuCamera();

}  // namespace tribors::tools
