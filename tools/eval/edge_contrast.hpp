#pragma once
/// How visible a part's edges are in an image at a known pose (`tribors eval --verify-truth`):
/// the grey-level step across each visible edge, measured on the raw image at the reference pose.
/// An edge whose step is below the image noise cannot be found by any line or gradient test, so
/// the misses of a suite can be split by how many such faint edges their true pose shows.

#include <opencv2/core/mat.hpp>
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"
#include "core/match/edge_matcher.hpp"
#include "core/recognizer.hpp"
#include "core/wireframe/visibility.hpp"
#include "core/wireframe/wireframe.hpp"
#include "tools/common/step_contrast.hpp"

namespace tribors::tools {

/// Which visible pieces count as edges: pieces shorter than min_piece_px are left out, and so
/// are pieces within coincident_px / coincident_deg of a longer one (MarkCoincident). The
/// defaults are the verifier's own (its final matching round).
struct EdgeCountOptions {
  double min_piece_px = EdgeMatchOptions{}.min_piece_px;
  double coincident_px = RecognizerOptions{}.coincident_px;
  double coincident_deg = RecognizerOptions{}.round_angle_deg[3];
};

/// StepContrast() of each edge of the model visible at a pose (hidden lines removed, flat edges
/// and the pieces `o` leaves out ignored; an edge in several pieces takes its longest), one
/// value per such edge. Built once per model (its hidden-line removal is set up once; the
/// model need not outlive it).
class EdgeContrasts {
 public:
  explicit EdgeContrasts(const Wireframe& model, const EdgeCountOptions& o = {});
  std::vector<double> Measure(const cv::Mat& grey, const Pose& camera_from_model,
                              const Camera& camera);

 private:
  EdgeCountOptions options_;
  Visibility visibility_;
  std::vector<VisiblePiece> pieces_;
};

/// EdgeContrasts(model, o).Measure(grey, camera_from_model, camera), for a single image.
std::vector<double> VisibleEdgeContrasts(const cv::Mat& grey, const Wireframe& model,
                                         const Pose& camera_from_model, const Camera& camera,
                                         const EdgeCountOptions& o = {});

}  // namespace tribors::tools
