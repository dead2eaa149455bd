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

/// `match` selects the label colour; `visible` is drawn only for a match. A search region (not
/// the whole frame) is outlined in yellow.
cv::Mat DrawRecognitionOverlay(const cv::Mat& grey, std::span<const Segment> segments,
                               std::span<const VisiblePiece> visible, bool match,
                               const std::string& label, const SearchRegion& region = {});

}  // namespace tribors::tools
