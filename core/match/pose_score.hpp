#pragma once
/// What accepted poses of one frame compete on (Recognizer, core/match/recognizer.cpp).

namespace tribors {

/// The image segment length a pose explains [px] times the number of its edges that found a
/// segment (`matched_edges`), weighted by the share of its edge samples on a grey-level step
/// (`evidence`) and by 1 / (1 + (residual_px / score_residual_px)^2), the RMS point-to-line
/// residual of its matched segments (score_residual_px <= 0: no residual weight).
/// Length, not the share of the pose's own edges: a pose that explains one face of the object
/// perfectly (taken for a frontal view) explains less of the image than the pose that explains
/// all the visible faces. The edge count: each matched edge is one more independent
/// confirmation, where the residual weight alone let a wrong-but-close pose with 4 tight edges
/// outrank the true one with 6, whose sliver edges scatter more (render S18/19); over four
/// models 13 more of 8,800 renders correct and 1 fewer, real frames unchanged
/// (docs/recognition-history.md). The evidence weight: a pose that puts an edge on texture instead
/// of the real edge explains about as much segment length but finds fewer steps along its edges.
/// The residual weight: a pose that stretches its outline over a clutter square next to the part
/// explains more length, but its segments scatter about it.
inline double AcceptedPoseScore(double covered_px, int matched_edges, double evidence,
                                double residual_px, double score_residual_px) {
  double w = 1;
  if (score_residual_px > 0) {
    const double q = residual_px / score_residual_px;
    w = 1 / (1 + q * q);
  }
  return covered_px * matched_edges * evidence * w;
}

}  // namespace tribors
