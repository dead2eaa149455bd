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
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/lines/segment_detector.hpp"
#include "core/match/edge_matcher.hpp"
#include "core/wireframe/wireframe.hpp"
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
  double spacing_deg = 0;
};

/// Called after every finished class with (classes done, classes total); from worker threads,
/// serialized by the trainer.
using TrainProgress = std::function<void(int, int)>;

TrainResult Train(const Wireframe& model, const Camera& camera, const TrainOptions& options,
                  const TrainProgress& progress = {});

}  // namespace tribors::tools
