#include "core/match/edge_matcher.hpp"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace tribors
