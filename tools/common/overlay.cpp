#include "tools/common/overlay.hpp"

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace tribors::tools {

cv::Mat DrawRecognitionOverlay(const cv::Mat& grey, std::span<const Segment> segments,
                               std::span<const VisiblePiece> visible, bool match,
                               const std::string& label, const SearchRegion& region) {
  cv::Mat bgr;
  cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
  if (!region.whole_frame())
    cv::rectangle(bgr, cv::Rect(region.x, region.y, region.width, region.height), {0, 210, 255}, 1);
  for (const Segment& s : segments)
    cv::line(bgr, {static_cast<int>(std::lround(s.x1)), static_cast<int>(std::lround(s.y1))},
             {static_cast<int>(std::lround(s.x2)), static_cast<int>(std::lround(s.y2))},
             {160, 110, 0}, 1, cv::LINE_AA);
  // The found wireframe in green; a rejected pose's (only `detect --verify-from` keeps one) in
  // red.
  for (const VisiblePiece& p : visible) {
    if (p.kind == EdgeKind::kFlat) continue;
    cv::line(bgr, cv::Point2d(p.p0.x(), p.p0.y()), cv::Point2d(p.p1.x(), p.p1.y()),
             match ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 0, 230), match ? 2 : 1, cv::LINE_AA);
  }
  cv::putText(bgr, label, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.6,
              match ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 0, 230), 2);
  return bgr;
}

}  // namespace tribors::tools
