#pragma once
/// The recognition overlay (the paper's Fig. 7): the frame in grey, the extracted segments thin
/// in blue, the verified wireframe (visible, non-flat edges) thick in green, a label on top.
/// Used by `tribors detect --overlay` and by tribors-cell's optional overlay output.

#include <opencv2/core.hpp>
#include <span>
#include <string>

#include "core/lines/segment.hpp"
#include "core/recognizer.hpp"
#include "core/wireframe/visibility.hpp"

namespace tribors::tools {

/// A point of a recognizer binned by `binning` (Recognizer::binning(): its segments and visible
/// pieces are in binned pixels) in the frame's pixels.
inline cv::Point2d FramePoint(double x, double y, int binning) {
  return {binning * (x + 0.5) - 0.5, binning * (y + 0.5) - 0.5};
}

/// `match` selects the label colour; `visible` is drawn only for a match. A search region (not
/// the whole frame, in frame pixels) is outlined in yellow. `segments` and `visible` are the
/// recognizer's, binned by `binning`; `grey` is the frame.
cv::Mat DrawRecognitionOverlay(const cv::Mat& grey, std::span<const Segment> segments,
                               std::span<const VisiblePiece> visible, bool match,
                               const std::string& label, const SearchRegion& region = {},
                               int binning = 1);

}  // namespace tribors::tools
