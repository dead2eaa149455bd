#pragma once
/// Backgrounds for synthetic images: a uniform grey (optionally with a linear gradient) or random
/// clutter (low-frequency shading, filled polygons, rectangles, ellipses, straight lines and
/// stripe patches) so that line detectors see distractor edges. Drawn with OpenCV's anti-aliased
/// primitives at sub-pixel precision into a preallocated 8-bit image; deterministic for a seed.

#include <opencv2/core.hpp>

#include "tools/render/random.hpp"

namespace tribors::tools {

struct BackgroundParams {
  bool clutter = true;
  int clutter_items = 30;  ///< mean number of shapes
  double level = 0.35;     ///< [0, 1] grey without clutter
  double gradient = 0.0;   ///< [0, 1] amplitude of a random linear gradient without clutter
};

/// Fills `out` (CV_8UC1, already of the wanted size) with a background drawn from `rng`.
void DrawBackground(const BackgroundParams& params, Rng& rng, cv::Mat& out);

}  // namespace tribors::tools
