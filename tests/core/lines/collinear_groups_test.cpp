#include "core/lines/collinear_groups.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

namespace tribors {
namespace {

Segment Seg(float x1, float y1, float x2, float y2, int polarity = 1) {
  Segment s;
  s.x1 = x1, s.y1 = y1, s.x2 = x2, s.y2 = y2;
  s.polarity = static_cast<std::int8_t>(polarity);
  s.contrast = 10;
  return s;
}

float Len(const SegmentGroup& g) {
  return std::hypot(g.x2 - g.x1, g.y2 - g.y1);
}

TEST(CollinearGrouper, ThePiecesOfABrokenEdgeBecomeOneLineSpanningThem) {
  // A 100 px edge from (100, 200) along 30 degrees in three pieces (gaps of 15 and 20 px), one
  // of them reported in the opposite direction, plus a segment elsewhere.
  const float c = std::cos(std::numbers::pi_v<float> / 6),
              s = std::sin(std::numbers::pi_v<float> / 6);
  auto at = [&](float t, float off = 0) {
    return std::pair{100 + t * c - off * s, 200 + t * s + off * c};
  };
  const auto [a0x, a0y] = at(0, 0.3f);
  const auto [a1x, a1y] = at(30, -0.2f);
  const auto [b0x, b0y] = at(45, 0.1f);
  const auto [b1x, b1y] = at(70, 0.4f);
  const auto [c0x, c0y] = at(90, -0.3f);
  const auto [c1x, c1y] = at(100, 0.0f);
  const std::vector<Segment> in{Seg(300, 50, 300, 150), Seg(a0x, a0y, a1x, a1y),
                                Seg(b1x, b1y, b0x, b0y, -1), Seg(c0x, c0y, c1x, c1y)};
  CollinearGrouper g(16);
  const auto out = g.Group(in);
  ASSERT_EQ(out.size(), 2u);
  // The lone segment comes through unchanged.
  EXPECT_EQ(out[0].members, 1u);
  EXPECT_EQ(out[0].first, 0u);
  EXPECT_EQ(out[0].x1, 300.0f);
  EXPECT_EQ(out[0].y2, 150.0f);
  EXPECT_FLOAT_EQ(out[0].support_px, 100.0f);
  const SegmentGroup& e = out[1];
  EXPECT_EQ(e.members, 3u);
  EXPECT_EQ(e.first, 1u);  // the longest piece
  EXPECT_NEAR(Len(e), 100.0f, 0.5f);
  EXPECT_NEAR(e.support_px, 30 + 25 + 10, 0.5f);
  // Along the longest piece's direction, from the edge's start to its end.
  EXPECT_NEAR(e.x1, 100.0f, 0.5f);
  EXPECT_NEAR(e.y1, 200.0f, 0.5f);
  EXPECT_NEAR(e.x2, 100 + 100 * c, 0.5f);
  EXPECT_NEAR(e.y2, 200 + 100 * s, 0.5f);
}

TEST(CollinearGrouper, JoinsOnlyPiecesOfOneEdge) {
  CollinearGroupOptions o;
  o.max_gap_px = 32;
  o.max_gap_ratio = 1.0f;
  CollinearGrouper g(16, o);
  const Segment base = Seg(0, 100, 50, 100);
  struct Case {
    const char* what;
    Segment other;
    bool joins;
  };
  const Case cases[] = {
      {"collinear, 20 px gap", Seg(70, 100.5f, 110, 100.5f), true},
      {"overlapping (a double response)", Seg(40, 100.4f, 80, 100.4f), true},
      {"the other bright side", Seg(70, 100, 110, 100, -1), false},
      {"parallel 3 px off", Seg(70, 103, 110, 103), false},
      {"one end 2 px off", Seg(70, 100, 110, 102), false},
      {"5 degrees off", Seg(70, 100, 110, 100 + 40 * std::tan(5 * std::numbers::pi_v<float> / 180)),
       false},
      {"a 40 px gap (max_gap_px 32)", Seg(90, 100, 130, 100), false},
      {"a 30 px gap", Seg(80, 100, 90, 100), true},
  };
  for (const Case& k : cases) {
    const std::vector<Segment> in{base, k.other};
    EXPECT_EQ(g.Group(in).size(), k.joins ? 1u : 2u) << k.what;
  }
  // The gap ratio: two 10 px pieces join over at most max_gap_ratio x 20 px.
  CollinearGrouper r(4, o);
  EXPECT_EQ(r.Group(std::vector{Seg(0, 0, 10, 0), Seg(35, 0, 45, 0)}).size(), 2u);
  EXPECT_EQ(r.Group(std::vector{Seg(0, 0, 10, 0), Seg(28, 0, 38, 0)}).size(), 1u);
}

TEST(CollinearGrouper, JoinsAcrossTheWrapOfDirections) {
  // Nearly horizontal lines, one just below 180 degrees and one just above 0 as undirected lines.
  const std::vector<Segment> in{Seg(0, 50.3f, 60, 49.8f), Seg(80, 49.9f, 140, 50.4f)};
  CollinearGrouper g(4);
  const auto out = g.Group(in);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NEAR(out[0].x1, 0.0f, 0.5f);
  EXPECT_NEAR(out[0].x2, 140.0f, 0.5f);
}

TEST(CollinearGrouper, AChainThatDriftsOffItsLineFallsApart) {
  // Each piece is 1.4 px off the previous one's line (within max_offset_px 1.5), so the pairs
  // join, but the chain bends 4.2 px away and back: no line fits it, and every piece stays alone.
  std::vector<Segment> in;
  for (const float off : {0.0f, 1.4f, 2.8f, 4.2f, 2.8f, 1.4f, 0.0f}) {
    const float x = 30.0f * static_cast<float>(in.size());
    in.push_back(Seg(x, 100 + off, x + 20, 100 + off));
  }
  CollinearGrouper g(8);
  const auto out = g.Group(in);
  ASSERT_EQ(out.size(), in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    EXPECT_EQ(out[i].members, 1u);
    EXPECT_EQ(out[i].y1, in[i].y1);
  }
}

TEST(CollinearGrouper, AGroupsLineFitsItsPiecesAndEachSegmentIsInOneGroup) {
  // Random scenes: broken edges among clutter. Every input segment is in exactly one group (the
  // members add up), and each group's pieces lie within max_offset_px of its line.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0, 1);
  CollinearGroupOptions o;
  CollinearGrouper g(600, o);
  for (int trial = 0; trial < 30; ++trial) {
    std::vector<Segment> in;
    for (int e = 0; e < 20; ++e) {  // broken edges
      const float a = u(rng) * std::numbers::pi_v<float>, x = 100 + 400 * u(rng),
                  y = 100 + 300 * u(rng);
      const float dx = std::cos(a), dy = std::sin(a);
      float t = 0;
      for (int k = 0; k < 4; ++k) {
        const float l = 10 + 30 * u(rng);
        in.push_back(Seg(x + t * dx, y + t * dy, x + (t + l) * dx, y + (t + l) * dy));
        t += l + 40 * u(rng);
      }
    }
    for (int k = 0; k < 300; ++k) {  // clutter
      const float x = 640 * u(rng), y = 480 * u(rng), a = 6.3f * u(rng), l = 10 + 40 * u(rng);
      in.push_back(Seg(x, y, x + l * std::cos(a), y + l * std::sin(a), u(rng) < 0.5f ? 1 : -1));
    }
    const auto out = g.Group(in);
    std::size_t members = 0;
    for (const SegmentGroup& q : out) {
      members += q.members;
      ASSERT_LT(q.first, in.size());
      EXPECT_LE(q.support_px, Len(q) + 1e-3f);
      if (q.members == 1) {
        EXPECT_EQ(q.x1, in[q.first].x1);
        continue;
      }
      // The longest member lies on the group's line.
      const float nx = -(q.y2 - q.y1) / Len(q), ny = (q.x2 - q.x1) / Len(q);
      const Segment& s = in[q.first];
      EXPECT_LE(std::fabs((s.x1 - q.x1) * nx + (s.y1 - q.y1) * ny), o.max_offset_px + 1e-3f);
      EXPECT_LE(std::fabs((s.x2 - q.x1) * nx + (s.y2 - q.y1) * ny), o.max_offset_px + 1e-3f);
    }
    EXPECT_EQ(members, in.size());
    EXPECT_LT(out.size(), in.size());  // the broken edges did join
  }
}

TEST(CollinearGrouper, MoreSegmentsThanItsCapacityAreIgnored) {
  CollinearGrouper g(2);
  const std::vector<Segment> in{Seg(0, 0, 10, 0), Seg(0, 20, 10, 20), Seg(0, 40, 10, 40)};
  EXPECT_EQ(g.Group(in).size(), 2u);
  CollinearGrouper none(0);
  EXPECT_TRUE(none.Group(in).empty());
}

}  // namespace
}  // namespace tribors
