#include "tools/cli/target_options.hpp"

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "tools/render/view_options.hpp"

namespace tribors::tools {

Target ParseTargetOptions(const std::string& kind, const std::string& grid, double spacing) {
  Target t;
  if (!ParseTargetKind(kind, &t.kind)) BadOption("--target", kind, "chessboard or circles");
  const std::string expected = "COLSxROWS, points per row and rows, each 3..64 (e.g. 9x6)";
  const std::size_t x = grid.find('x');
  if (x == std::string::npos) BadOption("--grid", grid, expected);
  try {
    std::size_t used_c = 0, used_r = 0;
    t.cols = std::stoi(grid.substr(0, x), &used_c);
    t.rows = std::stoi(grid.substr(x + 1), &used_r);
    if (used_c != x || used_r != grid.size() - x - 1) BadOption("--grid", grid, expected);
  } catch (const std::logic_error&) {
    BadOption("--grid", grid, expected);
  }
  if (t.cols < 3 || t.cols > 64 || t.rows < 3 || t.rows > 64) BadOption("--grid", grid, expected);
  if (!(spacing > 0) || !std::isfinite(spacing))
    BadOption("--spacing", spacing, "the point spacing, > 0 (e.g. 0.025 for 25 mm)");
  t.spacing = spacing;
  return t;
}

double RoundTo(double v, double unit) {
  return std::round(v / unit) * unit;
}

cv::Point DrawPoint(const cv::Point2f& p) {
  return {static_cast<int>(std::lround(p.x * (1 << kDrawShift))),
          static_cast<int>(std::lround(p.y * (1 << kDrawShift)))};
}

cv::Mat DrawTargetOverlay(const cv::Mat& grey, const std::vector<cv::Point2f>& found,
                          const std::vector<cv::Point2f>& reprojected) {
  cv::Mat bgr;
  cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
  for (std::size_t i = 0; i + 1 < found.size(); ++i)
    cv::line(bgr, DrawPoint(found[i]), DrawPoint(found[i + 1]), cv::Scalar(0, 160, 0), 1,
             cv::LINE_AA, kDrawShift);
  for (const cv::Point2f& p : found)
    cv::circle(bgr, DrawPoint(p), 3 << kDrawShift, cv::Scalar(0, 220, 0), 1, cv::LINE_AA,
               kDrawShift);
  for (const cv::Point2f& p : reprojected)
    cv::drawMarker(
        bgr, cv::Point(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y))),
        cv::Scalar(40, 40, 255), cv::MARKER_CROSS, 7, 1);
  return bgr;
}

}  // namespace tribors::tools
