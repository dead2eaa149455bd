#pragma once
/// `tribors train`: from a CAD wireframe and a camera, with no real image, the probability model
/// of every view class (METHOD.md section 2).
///
/// Per view class: N renders that cover the class (member directions jittered by half the view
/// spacing, random roll and distance within the ranges, the part placed anywhere in the image
/// where it fits) with domain randomization (lights, specular strength, albedo, texture, clutter,
/// blur, noise); segments from the runtime extractor; one-to-one correspondence with the
/// projected visible edges of the known pose (core EdgeMatcher); the observed segments feed the
/// shared statistics (statistics.hpp). Classes are independent and run on `threads` workers, each
/// with its own renderer and extractor; every random choice derives from (seed, class, render),
/// so the result does not depend on the thread count.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/lines/segment_detector.hpp"
#include "core/match/edge_matcher.hpp"
#include "core/wireframe/wireframe.hpp"
#include "tools/render/random.hpp"
#include "tools/render/renderer.hpp"
#include "tools/render/view_sampling.hpp"
#include "tools/train/statistics.hpp"
#include "tools/train/view_classes.hpp"

namespace tribors::tools {

struct TrainOptions {
  ViewRange range;  ///< viewing directions, roll and distance of the application
  ViewClassOptions classes;
  int renders_per_class = 24;
  std::uint64_t seed = 1;
  int threads = 0;  ///< 0 = all cores
  /// Segments per image kept for the statistics (the longest; the runtime matcher searches the
  /// same number).
  int max_image_segments = 120;
  StatisticsOptions statistics;
  EdgeMatchOptions correspondence;
  SegmentDetectorOptions lines;
};

struct TrainedClass {
  ViewClass view_class;
  ViewAngles centre;                ///< the medoid view (distance = middle of the range)
  std::vector<ViewAngles> members;  ///< the class's viewpoints
  ClassStatistics statistics;
  double mean_matched_edges = 0;  ///< per render
  double mean_explained = 0;      ///< share of visible edge length covered by matched segments
  double mean_match_distance_px = 0;
};

struct TrainResult {
  std::vector<TrainedClass> classes;
  int views = 0;
  int renders = 0;
  /// Renders with more segments than the detector's capacity (`lines.max_segments`): their
  /// segments were truncated, so the statistics may miss edges.
  int truncated_renders = 0;
  double spacing_deg = 0;
};

/// Called after every finished class with (classes done, classes total); from worker threads,
/// serialized by the trainer.
using TrainProgress = std::function<void(int, int)>;

TrainResult Train(const Wireframe& model, const Camera& camera, const TrainOptions& options,
                  const TrainProgress& progress = {});

/// One line per view class that kept no triplet (no hypothesis can come from it, so views of
/// that class are found only through the triplets of neighbouring classes), naming the class and
/// the pruning step that emptied it: its candidate triplets, those seen together in at least
/// min_p_t of its renders, those with sigmas within the limits, the distinctive ones. Empty when
/// every class has triplets.
std::vector<std::string> EmptyClassWarnings(const TrainResult& result,
                                            const StatisticsOptions& options);

/// What training sees of one image with a known pose (exposed so that `tribors refine`'s tests
/// and experiments observe renders exactly as training does): the runtime extractor's segments,
/// the longest `options.max_image_segments` of them, matched one-to-one to the visible edges at
/// the pose (core EdgeMatcher, `options.correspondence`). One per thread; buffers are reused.
class RenderObserver {
 public:
  RenderObserver(const Wireframe& model, const Camera& camera, const TrainOptions& options);

  /// How well the render was explained (the per-class means of TrainedClass).
  struct Quality {
    int matched = 0;        ///< matched edges
    double visible_px = 0;  ///< visible non-flat edge length (pieces >= min_piece_px)
    double covered_px = 0;  ///< of which covered by matched segments
  };

  /// Renders `camera_from_model` under `scene` and observes the image.
  ImageObservations Observe(const Pose& camera_from_model, const SceneParams& scene,
                            Quality* quality = nullptr);
  /// Observes a given grey image (CV_8UC1, the camera's size) taken at `camera_from_model`.
  ImageObservations ObserveImage(const cv::Mat& image, const Pose& camera_from_model,
                                 Quality* quality = nullptr);

  /// Observations whose segments filled the detector's capacity (their segments were truncated).
  [[nodiscard]] int truncated() const { return truncated_; }

  /// The matches of the last observation (with overlaps and distances); valid until the next.
  [[nodiscard]] std::span<const EdgeMatch> last_matches() const {
    return {matches_.data(), static_cast<std::size_t>(num_matches_)};
  }
  [[nodiscard]] Renderer& renderer() { return renderer_; }

 private:
  TrainOptions options_;
  Renderer renderer_;
  SegmentDetector detector_;
  FixedVector<Segment> segments_;
  EdgeMatcher matcher_;
  std::vector<EdgeMatch> matches_;
  int num_matches_ = 0;
  int width_ = 0, height_ = 0;  ///< the camera's frame
  int truncated_ = 0;
};

/// The domain randomization of one training render.
SceneParams RandomTrainingScene(Rng& rng);

/// A training pose inside class `c`: a member direction jittered by up to half the view spacing,
/// random roll and distance within `range`, and a small pan/tilt that moves the part (bounding
/// radius `radius` [m]) off the image centre where it still fits.
Pose RandomPoseInClass(const ViewClasses& classes, const ViewClass& c, const ViewRange& range,
                       const Camera& camera, double radius, Rng& rng);

}  // namespace tribors::tools
