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

}  // namespace
}  // namespace tribors
