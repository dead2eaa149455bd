#pragma once
/// What `tribors calibrate` and `tribors calibrate-cell` share: the target options
/// (--target, --grid COLSxROWS, --spacing L) checked with one-line errors naming the option, and
/// the overlay of the points found on a view of the target.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "tools/calibrate/calibrate.hpp"

namespace tribors::tools {

/// `kind` "chessboard" or "circles"; `grid` COLSxROWS, each 3..64; `spacing` > 0. BadOption()
/// (CLI::ValidationError) otherwise.
Target ParseTargetOptions(const std::string& kind, const std::string& grid, double spacing);

/// The image with the found points (green, joined in their order) and their reprojection at the
/// fitted pose (red crosses).
cv::Mat DrawTargetOverlay(const cv::Mat& grey, const std::vector<cv::Point2f>& found,
                          const std::vector<cv::Point2f>& reprojected);

/// An overall RMS reprojection error above this [px] is warned about.
constexpr double kHighRmsPx = 1.0;

/// v rounded to a multiple of `unit` (for the JSON reports).
double RoundTo(double v, double unit);

/// Fixed-point drawing of OpenCV (4 fractional bits).
constexpr int kDrawShift = 4;
cv::Point DrawPoint(const cv::Point2f& p);

}  // namespace tribors::tools
