#include "tools/common/step_contrast.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "tools/common/grey_at.hpp"
#include "tools/common/image_io.hpp"

namespace tribors::tools {
namespace {

/// GreyAt() where the 2x2 neighbourhood lies inside the image; false elsewhere.
bool Inside(const ImageView& g, const Eigen::Vector2d& q, double* v) {
  if (!(q.x() >= 0 && q.y() >= 0 && q.x() < g.width - 1 && q.y() < g.height - 1)) return false;
  *v = GreyAt(g, q);
  return true;
}

}  // namespace

double StepContrast(const cv::Mat& grey, const Eigen::Vector2d& p0, const Eigen::Vector2d& p1) {
  if (grey.empty() || grey.type() != CV_8UC1) return -1;
  const ImageView g = View(grey);
  const Eigen::Vector2d d = p1 - p0;
  const double len = d.norm();
  if (!(len >= 7)) return -1;
  const Eigen::Vector2d u = d / len, n(-u.y(), u.x());
  std::vector<double> steps;
  for (double t = 3; t <= len - 3; t += 2) {
    const Eigen::Vector2d c = p0 + t * u;
    double a2 = 0, a3 = 0, b2 = 0, b3 = 0;
    if (!Inside(g, c + 2 * n, &a2) || !Inside(g, c + 3 * n, &a3) || !Inside(g, c - 2 * n, &b2) ||
        !Inside(g, c - 3 * n, &b3))
      continue;
    steps.push_back(std::abs(0.5 * (a2 + a3) - 0.5 * (b2 + b3)));
  }
  if (steps.empty()) return -1;
  const auto mid = steps.begin() + static_cast<std::ptrdiff_t>(steps.size() / 2);
  std::nth_element(steps.begin(), mid, steps.end());
  return *mid;
}

}  // namespace tribors::tools
