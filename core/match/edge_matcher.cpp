#include "core/match/edge_matcher.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace tribors {

namespace {
/// [rad] The angle window of Index()'s lookup is this much wider than max_angle_deg, so that
/// rounding in atan2 never hides a segment the exact cosine test accepts.
constexpr double kAngleMargin = 1e-6;

/// Direction of (dx, dy) in [0, pi).
double Direction(double dx, double dy) {
  double a = std::atan2(dy, dx);
  if (a < 0) a += std::numbers::pi;
  if (a >= std::numbers::pi) a -= std::numbers::pi;
  return a;
}
}  // namespace

EdgeMatcher::EdgeMatcher(int max_edges, int max_segments, int max_candidates)
    : indexed_(static_cast<std::size_t>(std::max(max_segments, 1))),
      angles_(static_cast<std::size_t>(std::max(max_segments, 1))),
      candidates_(static_cast<std::size_t>(std::max(max_candidates, 1))),
      edge_used_(static_cast<std::size_t>(std::max(max_edges, 1))),
      segment_used_(static_cast<std::size_t>(std::max(max_segments, 1))),
      edge_room_(static_cast<std::size_t>(std::max(max_edges, 1))) {}

void EdgeMatcher::Index(std::span<const Line2> segments) {
  num_segments_ = std::min(segments.size(), segment_used_.size());
  num_indexed_ = 0;
  for (std::size_t s = 0; s < num_segments_; ++s) {
    const Line2& l = segments[s];
    const double sx = l.x2 - l.x1, sy = l.y2 - l.y1;
    const double slen = std::sqrt(sx * sx + sy * sy);
    if (!(slen > 0) || !std::isfinite(slen)) continue;  // no direction: never a candidate
    indexed_[num_indexed_++] = {
        Direction(sx, sy), l.x1, l.y1, l.x2, l.y2, slen, static_cast<std::uint32_t>(s)};
  }
  const auto end = indexed_.begin() + static_cast<std::ptrdiff_t>(num_indexed_);
  std::sort(indexed_.begin(), end, [](const Indexed& a, const Indexed& b) {
    return a.angle != b.angle ? a.angle < b.angle : a.segment < b.segment;
  });
  for (std::size_t i = 0; i < num_indexed_; ++i)
    angles_[i] = indexed_[i].angle;
}

int EdgeMatcher::Match(std::span<const VisiblePiece> pieces, std::span<const Line2> segments,
                       const EdgeMatchOptions& o, std::span<EdgeMatch> out) {
  Index(segments);
  return Match(pieces, o, out);
}

int EdgeMatcher::Match(std::span<const VisiblePiece> pieces, const EdgeMatchOptions& o,
                       std::span<EdgeMatch> out) {
  const double cos_max = std::cos(o.max_angle_deg * std::numbers::pi / 180.0);
  const double window = o.max_angle_deg * std::numbers::pi / 180.0 + kAngleMargin;
  const auto angles_end = angles_.begin() + static_cast<std::ptrdiff_t>(num_indexed_);
  auto lower = [&](double a) {
    return static_cast<std::size_t>(std::lower_bound(angles_.begin(), angles_end, a) -
                                    angles_.begin());
  };
  auto upper = [&](double a) {
    return static_cast<std::size_t>(std::upper_bound(angles_.begin(), angles_end, a) -
                                    angles_.begin());
  };
  std::size_t n = 0;
  dropped_ = 0;
  std::fill(edge_room_.begin(), edge_room_.end(), 0.0);
  for (std::size_t pi = 0; pi < pieces.size(); ++pi) {
    const VisiblePiece& p = pieces[pi];
    if (o.skip_flat && p.kind == EdgeKind::kFlat) continue;
    if (o.skip_coincident && p.coincident) continue;
    if (p.edge >= edge_used_.size()) continue;
    const double px = p.p0.x(), py = p.p0.y();
    const double dx = p.p1.x() - px, dy = p.p1.y() - py;
    const double len = std::sqrt(dx * dx + dy * dy);
    if (len < o.min_piece_px) continue;
    edge_room_[p.edge] += len;
    const double ux = dx / len, uy = dy / len;
    auto collect = [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i) {
        const Indexed& l = indexed_[i];
        // Perpendicular distances of both end points to the piece's line first: they reject
        // almost every segment of the angle window.
        const double d1 = std::abs((l.x1 - px) * uy - (l.y1 - py) * ux);
        if (d1 > o.max_distance_px) continue;
        const double d2 = std::abs((l.x2 - px) * uy - (l.y2 - py) * ux);
        if (d2 > o.max_distance_px) continue;
        const double sx = l.x2 - l.x1, sy = l.y2 - l.y1;
        const double cosang = std::abs(sx * ux + sy * uy) / l.length;
        if (cosang < cos_max) continue;
        // Overlap of the segment's projection with [0, len].
        const double t1 = (l.x1 - px) * ux + (l.y1 - py) * uy;
        const double t2 = (l.x2 - px) * ux + (l.y2 - py) * uy;
        const double overlap = std::min(std::max(t1, t2), len) - std::max(std::min(t1, t2), 0.0);
        if (overlap < o.min_overlap * l.length) continue;
        if (n == candidates_.size()) {
          ++dropped_;
          continue;
        }
        candidates_[n++] = {p.edge,
                            l.segment,
                            static_cast<std::uint32_t>(pi),
                            static_cast<float>(overlap),
                            static_cast<float>(0.5 * (d1 + d2)),
                            static_cast<float>(std::acos(std::min(1.0, cosang)))};
      }
    };
    if (window >= 0.5 * std::numbers::pi) {  // the window covers every direction
      collect(0, num_indexed_);
      continue;
    }
    const double phi = Direction(dx, dy);
    const double lo = phi - window, hi = phi + window;
    if (lo < 0) {  // the window wraps around 0 = pi
      collect(lower(lo + std::numbers::pi), num_indexed_);
      collect(0, upper(hi));
    } else if (hi >= std::numbers::pi) {
      collect(lower(lo), num_indexed_);
      collect(0, upper(hi - std::numbers::pi));
    } else {
      collect(lower(lo), upper(hi));
    }
  }
  std::sort(candidates_.begin(), candidates_.begin() + static_cast<std::ptrdiff_t>(n),
            [](const EdgeMatch& a, const EdgeMatch& b) {
              if (a.overlap_px != b.overlap_px) return a.overlap_px > b.overlap_px;
              if (a.edge != b.edge) return a.edge < b.edge;
              if (a.segment != b.segment) return a.segment < b.segment;
              return a.piece < b.piece;
            });
  std::fill(edge_used_.begin(), edge_used_.end(), 0);
  std::fill(segment_used_.begin(),
            segment_used_.begin() + static_cast<std::ptrdiff_t>(num_segments_), 0);
  int written = 0;
  for (std::size_t i = 0; i < n && static_cast<std::size_t>(written) < out.size(); ++i) {
    const EdgeMatch& c = candidates_[i];
    if (edge_used_[c.edge] || segment_used_[c.segment]) continue;
    edge_used_[c.edge] = segment_used_[c.segment] = 1;
    out[written++] = c;
  }
  if (o.uncross) Uncross(n, out.first(static_cast<std::size_t>(written)));
  // The other segments on matched edges, longest overlap first (the uncrossing swaps segments
  // between matches, so the set of matched segments and edges stays as marked).
  extra_px_ = 0;
  for (int i = 0; i < written; ++i)
    edge_room_[out[i].edge] -= out[i].overlap_px;
  for (std::size_t i = 0; i < n; ++i) {
    const EdgeMatch& c = candidates_[i];
    if (!edge_used_[c.edge] || segment_used_[c.segment]) continue;
    segment_used_[c.segment] = 1;
    const double add = std::min(static_cast<double>(c.overlap_px), edge_room_[c.edge]);
    if (add <= 0) continue;
    edge_room_[c.edge] -= add;
    extra_px_ += add;
  }
  return written;
}

const EdgeMatch* EdgeMatcher::FindCandidate(std::size_t n, std::uint32_t piece,
                                            std::uint32_t segment) const {
  for (std::size_t i = 0; i < n; ++i)
    if (candidates_[i].piece == piece && candidates_[i].segment == segment) return &candidates_[i];
  return nullptr;
}

void EdgeMatcher::Uncross(std::size_t n, std::span<EdgeMatch> m) const {
  // Two edges a little apart and nearly parallel (a face seen almost edge-on: the sliver's outer
  // edge and the crease next to it) can each take the other's segment when the matches are taken
  // longest first. Swapping such a pair keeps the matched edges and segments and only brings
  // each edge to its nearer segment; passes repeat while a swap shortens the total distance.
  constexpr double kMinGainPx = 1.0;       // the swapped pair is at least this much nearer in all
  constexpr double kMinOverlapKept = 0.7;  // and keeps most of the pair's overlap
  for (int pass = 0; pass < 4; ++pass) {
    bool swapped = false;
    for (std::size_t i = 0; i < m.size(); ++i) {
      for (std::size_t j = i + 1; j < m.size(); ++j) {
        const double before = m[i].distance_px + m[j].distance_px;
        if (before < kMinGainPx) continue;
        const EdgeMatch* a = FindCandidate(n, m[i].piece, m[j].segment);
        if (a == nullptr) continue;
        const EdgeMatch* b = FindCandidate(n, m[j].piece, m[i].segment);
        if (b == nullptr) continue;
        if (a->distance_px + b->distance_px > before - kMinGainPx) continue;
        if (a->overlap_px + b->overlap_px < kMinOverlapKept * (m[i].overlap_px + m[j].overlap_px))
          continue;
        m[i] = *a;
        m[j] = *b;
        swapped = true;
      }
    }
    if (!swapped) break;
  }
}

}  // namespace tribors
