#pragma once
/// Bilinear grey value of an 8-bit image at a sub-pixel point, for the offline evaluation's
/// measurements across edges (line recall, edge contrast, the renderer's ground truth).

#include <Eigen/Core>
#include <algorithm>

#include "core/image.hpp"

namespace tribors::tools {

/// Bilinear grey value, clamped to the image.
inline double GreyAt(const ImageView& img, const Eigen::Vector2d& p) {
  const double x = std::clamp(p.x(), 0.0, img.width - 1.0);
  const double y = std::clamp(p.y(), 0.0, img.height - 1.0);
  const int x0 = std::min(static_cast<int>(x), std::max(0, img.width - 2));
  const int y0 = std::min(static_cast<int>(y), std::max(0, img.height - 2));
  const int x1 = std::min(x0 + 1, img.width - 1), y1 = std::min(y0 + 1, img.height - 1);
  const double fx = x - x0, fy = y - y0;
  const double top = (1 - fx) * img.at(x0, y0) + fx * img.at(x1, y0);
  const double bottom = (1 - fx) * img.at(x0, y1) + fx * img.at(x1, y1);
  return (1 - fy) * top + fy * bottom;
}

}  // namespace tribors::tools
