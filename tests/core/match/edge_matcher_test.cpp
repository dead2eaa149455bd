#include "core/match/edge_matcher.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <tuple>

namespace tribors {
namespace {

VisiblePiece Piece(std::uint32_t edge, double x0, double y0, double x1, double y1,
                   EdgeKind kind = EdgeKind::kSilhouette) {
  VisiblePiece p;
  p.edge = edge;
  p.p0 = {x0, y0};
  p.p1 = {x1, y1};
  p.kind = kind;
  return p;
}

TEST(EdgeMatcher, MatchesWithinToleranceOneToOne) {
  const std::vector<VisiblePiece> pieces{Piece(0, 0, 0, 100, 0), Piece(1, 100, 0, 100, 100),
                                         Piece(2, 0, 50, 100, 50, EdgeKind::kFlat)};
  const std::vector<Line2> segs{
      {5, 1.0, 95, 1.5},    // 0: edge 0, within 2.5 px and 4 degrees
      {10, 0.5, 40, 0.5},   // 1: also edge 0 but shorter: loses (one-to-one)
      {101, 10, 99.5, 90},  // 2: edge 1
      {0, 50, 100, 50},     // 3: on the flat edge: not matched
      {0, 5, 100, 5},       // 4: 5 px off edge 0
      {150, 0, 250, 0},     // 5: collinear with edge 0 but no overlap
      {100, 20, 150, 40},   // 6: wrong angle
  };
  EdgeMatcher m(8, 16);
  std::vector<EdgeMatch> out(8);
  const int n = m.Match(pieces, segs, {}, out);
  ASSERT_EQ(n, 2);
  EXPECT_EQ(out[0].edge, 0u);
  EXPECT_EQ(out[0].segment, 0u);
  EXPECT_NEAR(out[0].overlap_px, 90.0, 1e-3);
  EXPECT_NEAR(out[0].distance_px, 1.25, 1e-6);
  EXPECT_EQ(out[1].edge, 1u);
  EXPECT_EQ(out[1].segment, 2u);
}

TEST(EdgeMatcher, PartialOverlapAndShortPieces) {
  const std::vector<VisiblePiece> pieces{Piece(0, 0, 0, 100, 0), Piece(1, 0, 30, 6, 30)};
  const std::vector<Line2> segs{{80, 0, 140, 0}, {0, 30, 6, 30}};  // 20 of 60 px on the piece
  EdgeMatcher m(4, 4);
  std::vector<EdgeMatch> out(4);
  EXPECT_EQ(m.Match(pieces, segs, {}, out), 0);  // 1/3 < min_overlap; piece 1 below 10 px
  EdgeMatchOptions o;
  o.min_overlap = 0.3;
  o.min_piece_px = 5;
  EXPECT_EQ(m.Match(pieces, segs, o, out), 2);
}

// A face seen nearly edge-on: the sliver's outer edge (0) and the crease (1) 8 px apart. Taken
// longest first, edge 0 takes the crease's long segment and edge 1 the sliver's segment; the
// swap gives each edge the segment on it.
TEST(EdgeMatcher, NearParallelEdgesDoNotTakeEachOthersSegments) {
  const std::vector<VisiblePiece> pieces{Piece(0, 0, 0, 100, 0),
                                         Piece(1, 0, 8, 100, 8, EdgeKind::kCrease)};
  const std::vector<Line2> segs{{0, 8, 100, 8}, {10, 0.2, 90, 0.2}};
  EdgeMatchOptions o;
  o.max_distance_px = 10;
  o.max_angle_deg = 10;
  EdgeMatcher m(4, 4);
  std::vector<EdgeMatch> out(4);
  ASSERT_EQ(m.Match(pieces, segs, o, out), 2);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(out[i].segment, out[i].edge == 0 ? 1u : 0u) << "edge " << out[i].edge;
    EXPECT_LT(out[i].distance_px, 0.5);
  }
  EXPECT_NEAR(out[0].overlap_px + out[1].overlap_px, 180.0, 1e-3);

  o.uncross = false;  // the longest-first assignment alone crosses them
  ASSERT_EQ(m.Match(pieces, segs, o, out), 2);
  EXPECT_EQ(out[0].edge, 0u);
  EXPECT_EQ(out[0].segment, 0u);
  EXPECT_NEAR(out[0].distance_px, 8.0, 1e-6);

  // Each segment already on the nearer edge: nothing to swap.
  const std::vector<Line2> close{{0, 1, 100, 1}, {10, 7, 90, 7}};
  o.uncross = true;
  ASSERT_EQ(m.Match(pieces, close, o, out), 2);
  EXPECT_EQ(out[0].edge, 0u);
  EXPECT_EQ(out[0].segment, 0u);
}

// An image edge broken into pieces: the longest is the edge's match, the others are reported as
// extra coverage, each once and together at most the edge's visible length; segments of an edge
// that has no match of its own add nothing.
TEST(EdgeMatcher, FurtherPiecesOfAMatchedEdgeCountAsExtraCoverage) {
  const std::vector<VisiblePiece> pieces{Piece(0, 0, 0, 100, 0), Piece(1, 0, 50, 100, 50)};
  const std::vector<Line2> segs{
      {0, 0.5, 40, 0.5},    // 0: edge 0's longest piece (40 px): its match
      {45, 0.4, 75, 0.4},   // 1: a second piece (30 px): extra
      {80, -0.5, 95, -0.5}  // 2: a third (15 px): extra
  };
  EdgeMatcher m(4, 8);
  std::vector<EdgeMatch> out(4);
  ASSERT_EQ(m.Match(pieces, segs, {}, out), 1);
  EXPECT_EQ(out[0].segment, 0u);
  EXPECT_NEAR(m.extra_covered_px(), 45.0, 1e-3);

  // A double line along edge 0 (both sides of a thin stripe): the extra is capped at what the
  // match leaves of the edge's 100 px.
  const std::vector<Line2> doubled{{0, 1, 90, 1}, {5, -1, 95, -1}};
  ASSERT_EQ(m.Match(pieces, doubled, {}, out), 1);
  EXPECT_NEAR(out[0].overlap_px, 90.0, 1e-3);
  EXPECT_NEAR(m.extra_covered_px(), 10.0, 1e-3);

  // Room for one match only: edge 1's segment stays unassigned, and since edge 1 has no match
  // it is not extra coverage either.
  const std::vector<Line2> two{{0, 0.5, 60, 0.5}, {10, 50.5, 50, 50.5}};
  std::vector<EdgeMatch> one(1);
  ASSERT_EQ(m.Match(pieces, two, {}, one), 1);
  EXPECT_EQ(one[0].edge, 0u);
  EXPECT_NEAR(m.extra_covered_px(), 0.0, 1e-9);
}

/// The matching rule as the header states it, tried for every piece and segment: the reference
/// for the direction index (uncross off).
std::vector<std::tuple<std::uint32_t, std::uint32_t, std::uint32_t>> ReferenceMatch(
    const std::vector<VisiblePiece>& pieces, const std::vector<Line2>& segs,
    const EdgeMatchOptions& o) {
  struct C {
    double overlap;
    std::uint32_t edge, segment, piece;
  };
  std::vector<C> cands;
  for (std::uint32_t pi = 0; pi < pieces.size(); ++pi) {
    const Eigen::Vector2d a = pieces[pi].p0, d = pieces[pi].p1 - a;
    const double len = d.norm();
    if (len < o.min_piece_px) continue;
    const Eigen::Vector2d u = d / len;
    for (std::uint32_t s = 0; s < segs.size(); ++s) {
      const Eigen::Vector2d q0(segs[s].x1, segs[s].y1), q1(segs[s].x2, segs[s].y2);
      auto off = [&](const Eigen::Vector2d& q) {
        return std::abs(u.x() * (q - a).y() - u.y() * (q - a).x());
      };
      const double slen = (q1 - q0).norm();
      const double angle = std::acos(std::min(1.0, std::abs(u.dot(q1 - q0)) / slen));
      const double t0 = u.dot(q0 - a), t1 = u.dot(q1 - a);
      const double overlap = std::min(std::max(t0, t1), len) - std::max(std::min(t0, t1), 0.0);
      if (off(q0) <= o.max_distance_px && off(q1) <= o.max_distance_px &&
          angle <= o.max_angle_deg * std::numbers::pi / 180.0 && overlap >= o.min_overlap * slen)
        cands.push_back({overlap, pieces[pi].edge, s, pi});
    }
  }
  std::sort(cands.begin(), cands.end(), [](const C& x, const C& y) {
    return std::tie(y.overlap, x.edge, x.segment, x.piece) <
           std::tie(x.overlap, y.edge, y.segment, y.piece);
  });
  std::vector<std::tuple<std::uint32_t, std::uint32_t, std::uint32_t>> out;
  std::vector<bool> edge_used(64), seg_used(segs.size());
  for (const C& c : cands) {
    if (edge_used[c.edge] || seg_used[c.segment]) continue;
    edge_used[c.edge] = seg_used[c.segment] = true;
    out.emplace_back(c.edge, c.segment, c.piece);
  }
  return out;
}

// Random pieces in every direction (with some just either side of 0 = 180 degrees, where the
// direction index wraps) and segments near them, many just inside or outside the angle and
// distance limits: the indexed matcher finds what trying every segment finds. One Index() serves
// many Match() calls.
TEST(EdgeMatcher, TheDirectionIndexFindsWhatTryingEverySegmentFinds) {
  std::uint32_t seed = 4242;
  auto next = [&seed] {
    seed = seed * 1664525u + 1013904223u;
    return (seed >> 8) / double(1 << 24);
  };
  EdgeMatchOptions o;
  o.uncross = false;
  EdgeMatcher m(64, 512);
  std::vector<EdgeMatch> out(64);
  int matched = 0;
  for (int trial = 0; trial < 40; ++trial) {
    std::vector<VisiblePiece> pieces;
    for (std::uint32_t e = 0; e < 24; ++e) {
      const double dir = e < 4 ? (e % 2 ? std::numbers::pi - 0.01 * next() : 0.01 * next())
                               : std::numbers::pi * next();
      const double len = 15 + 150 * next();
      const double x = 100 + 400 * next(), y = 100 + 300 * next();
      pieces.push_back(Piece(e, x, y, x + len * std::cos(dir), y + len * std::sin(dir)));
    }
    std::vector<Line2> segs;
    while (segs.size() < 500) {
      const VisiblePiece& p = pieces[static_cast<std::size_t>(next() * 24) % 24];
      const Eigen::Vector2d d = p.p1 - p.p0, u = d.normalized(), n(-u.y(), u.x());
      const double turn = (next() - 0.5) * 12 * std::numbers::pi / 180;  // +-6 degrees
      const Eigen::Vector2d v(std::cos(turn) * u.x() - std::sin(turn) * u.y(),
                              std::sin(turn) * u.x() + std::cos(turn) * u.y());
      const Eigen::Vector2d c = p.p0 + next() * d + (next() - 0.5) * 6 * n;
      const double half = 3 + 0.4 * d.norm() * next();
      const Eigen::Vector2d a = c - half * v, b = c + half * v;
      segs.push_back(next() < 0.5 ? Line2{a.x(), a.y(), b.x(), b.y()}
                                  : Line2{b.x(), b.y(), a.x(), a.y()});
    }
    const auto want = ReferenceMatch(pieces, segs, o);
    m.Index(segs);
    for (int rerun = 0; rerun < 2; ++rerun) {
      const int n = m.Match(pieces, o, out);
      ASSERT_EQ(static_cast<std::size_t>(n), want.size()) << "trial " << trial;
      for (int i = 0; i < n; ++i) {
        EXPECT_EQ(std::make_tuple(out[i].edge, out[i].segment, out[i].piece), want[i])
            << "trial " << trial << " match " << i;
      }
      matched += n;
    }
  }
  EXPECT_GT(matched, 40 * 2 * 12);
}

}  // namespace
}  // namespace tribors
