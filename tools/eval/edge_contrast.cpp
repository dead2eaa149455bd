#include "tools/eval/edge_contrast.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/wireframe/visibility.hpp"
#include "tools/common/image_io.hpp"
#include "tools/eval/grey_at.hpp"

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

EdgeContrasts::EdgeContrasts(const Wireframe& model, const EdgeCountOptions& o)
    : options_(o), visibility_(model), pieces_(visibility_.MaxPieces()) {}

std::vector<double> EdgeContrasts::Measure(const cv::Mat& grey, const Pose& camera_from_model,
                                           const Camera& camera) {
  const EdgeCountOptions& o = options_;
  const int n = std::max(0, visibility_.Compute(camera_from_model, camera, pieces_));
  const std::span<VisiblePiece> pieces(pieces_.data(), static_cast<std::size_t>(n));
  MarkCoincident(pieces, o.coincident_px, o.coincident_deg);
  std::map<std::uint32_t, const VisiblePiece*> longest;  // per edge
  for (const VisiblePiece& p : pieces) {
    if (p.kind == EdgeKind::kFlat || p.coincident || (p.p1 - p.p0).norm() < o.min_piece_px)
      continue;
    const VisiblePiece*& l = longest[p.edge];
    if (!l || (p.p1 - p.p0).norm() > (l->p1 - l->p0).norm()) l = &p;
  }
  std::vector<double> out;
  for (const auto& [edge, p] : longest) {
    const double c = StepContrast(grey, p->p0, p->p1);
    if (c >= 0) out.push_back(c);
  }
  return out;
}

std::vector<double> VisibleEdgeContrasts(const cv::Mat& grey, const Wireframe& model,
                                         const Pose& camera_from_model, const Camera& camera,
                                         const EdgeCountOptions& o) {
  return EdgeContrasts(model, o).Measure(grey, camera_from_model, camera);
}

}  // namespace tribors::tools
