#pragma once
/// A straight image line segment, as the extractor reports it.

#include <cmath>
#include <cstdint>

namespace tribors {

struct Segment {
  float x1 = 0,
        y1 = 0;  ///< [px] first end point (OpenCV convention: (0,0) = centre of top-left pixel)
  float x2 = 0, y2 = 0;  ///< [px] second end point
  float contrast = 0;    ///< [grey levels] mean absolute intensity step across the edge
  /// +1 when the image is brighter on the left of the direction (x1,y1)->(x2,y2) (image axes:
  /// x right, y down; "left" = the side of the normal (dy, -dx)), -1 otherwise.
  std::int8_t polarity = 0;

  [[nodiscard]] float dx() const { return x2 - x1; }
  [[nodiscard]] float dy() const { return y2 - y1; }
  [[nodiscard]] float length() const { return std::sqrt(dx() * dx() + dy() * dy()); }
  [[nodiscard]] float mid_x() const { return 0.5f * (x1 + x2); }
  [[nodiscard]] float mid_y() const { return 0.5f * (y1 + y2); }
};

}  // namespace tribors
