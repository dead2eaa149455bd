#include "core/triplet/triplet_search.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <utility>
#include <vector>

namespace tribors {
namespace {

std::vector<Line2> RandomSegments(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> pos(0, 640), len(10, 120), ang(0, 6.283185307179586);
  std::vector<Line2> out;
  for (int i = 0; i < n; ++i) {
    const double cx = pos(rng), cy = pos(rng) * 0.75, l = len(rng), a = ang(rng);
    out.push_back({cx - 0.5 * l * std::cos(a), cy - 0.5 * l * std::sin(a),
                   cx + 0.5 * l * std::cos(a), cy + 0.5 * l * std::sin(a)});
  }
  return out;
}

TripletStats StatsOf(const Line2& a, const Line2& b, const Line2& c) {
  TripletFeatures f;
  EXPECT_TRUE(ComputeTriplet(a, b, c, &f));
  TripletStats m;
  m.mu = f.p;
  m.sigma = {0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05, 0.05};
  m.mu_l1 = f.l1;
  m.mu_abs = {f.l1, f.l2, f.l3, f.d2, f.d3};
  return m;
}

/// The finite costs below `max_cost` of all n^3 ordered triplets, cheapest first (brute force).
std::vector<double> BruteForceCosts(const TripletSearch& search, int n, const TripletStats& m,
                                    const CostOptions& opt,
                                    double max_cost = std::numeric_limits<double>::infinity()) {
  std::vector<double> all;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const double cst = search.Cost(i, j, k, m, opt);
        if (std::isfinite(cst) && cst < max_cost) all.push_back(cst);
      }
  std::sort(all.begin(), all.end());
  return all;
}

TEST(TripletSearch, CostEqualsTripletCost) {
  const auto segs = RandomSegments(30, 1);
  TripletSearch search(64);
  ASSERT_TRUE(search.SetSegments(segs));
  const TripletStats m = StatsOf(segs[3], segs[7], segs[11]);
  const CostOptions opt{.min_scale = 0.01, .max_scale = 100};
  int compared = 0;
  for (int a = 0; a < 30; a += 3)
    for (int b = 0; b < 30; b += 2)
      for (int c = 0; c < 30; ++c) {
        TripletFeatures f;
        if (a == b || a == c || b == c || !ComputeTriplet(segs[a], segs[b], segs[c], &f)) continue;
        const double expected = TripletCost(f, m, opt);
        EXPECT_NEAR(search.Cost(a, b, c, m, opt), expected, 1e-4 * (1 + expected));
        ++compared;
      }
  EXPECT_GT(compared, 1000);
  EXPECT_NEAR(search.Cost(3, 7, 11, m, opt), 0.0, 1e-4);
}

TEST(TripletSearch, CountCheaperMatchesBruteForce) {
  const auto segs = RandomSegments(40, 2);
  TripletSearch search(64);
  ASSERT_TRUE(search.SetSegments(segs));
  const CostOptions opt{.min_scale = 0.01, .max_scale = 100};
  for (int trial = 0; trial < 4; ++trial) {
    const TripletStats m = StatsOf(segs[trial], segs[trial + 10], segs[trial + 20]);
    for (double bound : {1.0, 5.0, 20.0, 60.0}) {  // 1: most bases have no second line below it
      std::int64_t brute = 0;
      for (int a = 0; a < 40; ++a)
        for (int b = 0; b < 40; ++b)
          for (int c = 0; c < 40; ++c)
            if (a != b && a != c && b != c) {
              // Count without the scale gate, as CountCheaper does.
              const CostOptions wide{.min_scale = 0, .max_scale = 1e300};
              if (search.Cost(a, b, c, m, wide) < bound) ++brute;
            }
      EXPECT_NEAR(static_cast<double>(search.CountCheaper(m, opt, bound)),
                  static_cast<double>(brute), 0.002 * brute + 1)
          << "trial " << trial << " bound " << bound;
    }
  }
}

TEST(TripletSearch, FindBestEqualsBruteForceForAnySizeScaleRangeAndBound) {
  // Sizes around the 8-wide blocks of the search's inner loops (and below one block), narrow and
  // wide scale ranges (the scale gate skips triplets before their exact cost), with and without a
  // cost bound: the k cheapest triplets are exactly those of a brute-force scan, in cost order.
  int checked = 0;
  for (const int n : {5, 8, 13, 16, 31, 47}) {
    const auto segs = RandomSegments(n, 100 + n);
    TripletSearch search(64);
    ASSERT_TRUE(search.SetSegments(segs));
    for (const auto& [lo, hi] : {std::pair{0.5, 2.0}, std::pair{0.9, 1.1}, std::pair{0.01, 100.0}})
      for (const double max_cost : {std::numeric_limits<double>::infinity(), 12.0}) {
        const TripletStats m = StatsOf(segs[0], segs[1 % n], segs[2 % n]);
        const CostOptions opt{.min_scale = lo, .max_scale = hi};
        const std::vector<double> all = BruteForceCosts(search, n, m, opt, max_cost);
        std::vector<TripletMatch> best(5);
        const int found = search.FindBest(m, opt, best, max_cost);
        ASSERT_EQ(found, static_cast<int>(std::min<std::size_t>(5, all.size())))
            << "n " << n << " scale " << lo << ".." << hi << " bound " << max_cost;
        for (int i = 0; i < found; ++i) {
          EXPECT_NEAR(best[i].cost, all[i], 1e-4 * (1 + all[i])) << n << " " << i;
          EXPECT_NEAR(best[i].cost, search.Cost(best[i].a, best[i].b, best[i].c, m, opt),
                      1e-4 * (1 + all[i]));
          EXPECT_GE(best[i].scale, lo);
          EXPECT_LE(best[i].scale, hi);
        }
        ++checked;
      }
  }
  EXPECT_EQ(checked, 36);
}

TEST(TripletSearch, FindBestReturnsTheCheapestInOrder) {
  auto segs = RandomSegments(60, 3);
  // Plant a scaled, rotated, shifted copy of a known triplet among the distractors.
  const Line2 a{100, 100, 180, 100}, b{200, 120, 200, 180}, c{90, 150, 140, 200};
  const TripletStats m = StatsOf(a, b, c);
  auto xf = [](const Line2& l) {
    const double cs = std::cos(0.4) * 1.3, sn = std::sin(0.4) * 1.3;
    return Line2{cs * l.x1 - sn * l.y1 + 50, sn * l.x1 + cs * l.y1 + 20, cs * l.x2 - sn * l.y2 + 50,
                 sn * l.x2 + cs * l.y2 + 20};
  };
  segs[17] = xf(a);
  segs[41] = xf(b);
  segs[5] = xf(c);
  TripletSearch search(64);
  ASSERT_TRUE(search.SetSegments(segs));
  const CostOptions opt{};
  std::vector<TripletMatch> best(8);
  ASSERT_EQ(search.FindBest(m, opt, best), 8);
  EXPECT_EQ(best[0].a, 17);
  EXPECT_EQ(best[0].b, 41);
  EXPECT_EQ(best[0].c, 5);
  EXPECT_NEAR(best[0].cost, 0.0, 1e-3);
  EXPECT_NEAR(best[0].scale, 1.3, 1e-6);
  for (int i = 1; i < 8; ++i)
    EXPECT_LE(best[i - 1].cost, best[i].cost);
  // Brute force agrees on the 8 cheapest costs.
  const std::vector<double> all = BruteForceCosts(search, 60, m, opt);
  for (int i = 0; i < 8; ++i)
    EXPECT_NEAR(best[i].cost, all[i], 1e-4 * (1 + all[i])) << i;
}

TEST(TripletSearch, FindBestWithTightStatisticsOddCapacityAndNonFiniteSegments) {
  // Tight orientation statistics make the gamma windows narrow (a few buckets, wrapped around
  // -pi/0 for a model gamma near 0); a capacity that is not a multiple of 8 leaves the padding
  // of the rows short; a segment with NaN coordinates must never be part of a result.
  int checked = 0;
  for (const int n : {9, 23, 45}) {
    auto segs = RandomSegments(n, 300 + n);
    segs[n - 1] = {std::nan(""), 10, 20, 30};
    TripletSearch search(n);
    ASSERT_TRUE(search.SetSegments(segs));
    for (const int base : {0, 1, 2}) {
      TripletStats m = StatsOf(segs[base], segs[(base + 3) % n], segs[(base + 5) % n]);
      // Loose distances, tight orientations, and a model gamma off the planted one: the gamma
      // terms dominate the cheapest costs, so a window that is too narrow loses them.
      m.sigma = {3, 3, 3, 3, 0.02, 0.02, 0.02, 0.02};
      m.mu[kGamma2] = base == 2 ? -0.001 : m.mu[kGamma2] + 0.03;  // -0.001: wraps from 0 to -pi
      m.mu[kGamma3] = std::max(-3.1, m.mu[kGamma3] - 0.03);
      const CostOptions opt{.min_scale = 0.25, .max_scale = 4};
      for (const double max_cost : {std::numeric_limits<double>::infinity(), 20.0, 3.0}) {
        const std::vector<double> all = BruteForceCosts(search, n, m, opt, max_cost);
        std::vector<TripletMatch> best(4);
        const int found = search.FindBest(m, opt, best, max_cost);
        ASSERT_EQ(found, static_cast<int>(std::min<std::size_t>(4, all.size())))
            << "n " << n << " base " << base << " bound " << max_cost;
        for (int i = 0; i < found; ++i) {
          EXPECT_NEAR(best[i].cost, all[i], 1e-4 * (1 + all[i])) << n << " " << i;
          EXPECT_NE(best[i].a, n - 1);
          EXPECT_NE(best[i].b, n - 1);
          EXPECT_NE(best[i].c, n - 1);
        }
        checked += found;
      }
    }
  }
  EXPECT_GT(checked, 40);  // 49 of at most 108
}

TEST(TripletSearch, FindBestKeepsATripletWhoseCostIsAlmostAllGammaTerm) {
  // The planted triplet's second line is 0.3 rad off the model's gamma (a term of 40, all its
  // cost, with sigma 0.015): the gamma window must reach that far, also where it wraps around
  // gamma = 0 / -pi. A window a third as wide, or one that does not wrap, loses it (checked by
  // mutation; with 400 segments the rounding to buckets and blocks of 8 adds < 0.17 rad). Tight
  // distance statistics keep the random triplets above that cost.
  for (const double planted_gamma : {-1.5, -0.2}) {
    auto segs = RandomSegments(400, 7);
    const Line2 a{100, 100, 180, 100}, c{90, 150, 140, 200};
    const double ang = std::numbers::pi + planted_gamma;  // orientation of b relative to a
    const Line2 b{200, 150 - 40 * std::sin(ang), 200 + 80 * std::cos(ang),
                  150 + 40 * std::sin(ang)};
    segs[11] = a;
    segs[320] = b;
    segs[57] = c;
    TripletSearch search(400);
    ASSERT_TRUE(search.SetSegments(segs));
    TripletStats m = StatsOf(a, b, c);
    m.sigma = {0.02, 0.02, 0.02, 0.02, 0.015, 0.015, 0.015, 0.015};
    double g = m.mu[kGamma2] + 0.3;
    if (g > 0) g -= std::numbers::pi;  // gamma lives in (-pi, 0]
    m.mu[kGamma2] = g;
    const CostOptions opt{};
    const double planted = search.Cost(11, 320, 57, m, opt);
    ASSERT_NEAR(planted, 40.0, 0.5) << planted_gamma;
    std::vector<TripletMatch> best(1);
    ASSERT_EQ(search.FindBest(m, opt, best, planted + 1.0), 1) << planted_gamma;
    EXPECT_LE(best[0].cost, planted + 1e-3) << planted_gamma;
  }
}

TEST(TripletSearch, OverflowIsReportedAndBounded) {
  const auto segs = RandomSegments(20, 4);
  TripletSearch search(10);
  EXPECT_FALSE(search.SetSegments(segs));
  EXPECT_EQ(search.size(), 10);
}

}  // namespace
}  // namespace tribors
