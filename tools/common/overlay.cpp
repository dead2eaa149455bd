#include "tools/common/overlay.hpp"

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace tribors::tools {

cv::Mat DrawRecognitionOverlay(const cv::Mat& grey, std::span<const Segment> segments,
                               std::span<const VisiblePiece> visible, bool match,
                               const std::string& label, const SearchRegion& region, int binning) {
  cv::Mat bgr;
  cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
  if (!region.whole_frame())
    cv::rectangle(bgr, cv::Rect(region.x, region.y, region.width, region.height), {0, 210, 255}, 1);
  for (const Segment& s : segments)
    cv::line(bgr, FramePoint(s.x1, s.y1, binning), FramePoint(s.x2, s.y2, binning), {160, 110, 0},
             1, cv::LINE_AA);
  // The found wireframe in green; a rejected pose's (only `detect --verify-from` keeps one) in
  // red.
  for (const VisiblePiece& p : visible) {
    if (p.kind == EdgeKind::kFlat) continue;
    cv::line(bgr, FramePoint(p.p0.x(), p.p0.y(), binning), FramePoint(p.p1.x(), p.p1.y(), binning),
             match ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 0, 230), match ? 2 : 1, cv::LINE_AA);
  }
  cv::putText(bgr, label, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.6,
              match ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 0, 230), 2);
  return bgr;
}

}  // namespace tribors::tools
