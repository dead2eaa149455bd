#include "tools/eval/edge_contrast.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/wireframe/visibility.hpp"

namespace tribors::tools {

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
