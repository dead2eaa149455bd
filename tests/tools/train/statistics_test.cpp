#include "tools/train/statistics.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

namespace tribors::tools {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(ParameterStatistics, PlainAndCircular) {
  double mu, sigma;
  const std::vector<double> d{1.0, 2.0, 3.0, 4.0};
  ParameterStatistics(kR2, d, &mu, &sigma);
  EXPECT_DOUBLE_EQ(mu, 2.5);
  EXPECT_NEAR(sigma, std::sqrt(1.25), 1e-12);
  // theta3 on both sides of 0 / 2 pi.
  const std::vector<double> t{0.1, 2 * kPi - 0.1};
  ParameterStatistics(kTheta3, t, &mu, &sigma);
  EXPECT_NEAR(WrapAngle(mu, 2 * kPi), 0.0, 1e-12);
  EXPECT_NEAR(sigma, 0.1, 1e-12);
  // gamma near 0 and near -pi are neighbours (period pi); the mean is in (-pi, 0].
  const std::vector<double> g{-0.01, -kPi + 0.01};
  ParameterStatistics(kGamma2, g, &mu, &sigma);
  EXPECT_LE(mu, 0.0);
  EXPECT_GT(mu, -kPi);
  EXPECT_NEAR(std::abs(WrapAngle(mu, kPi)), 0.0, 1e-12);
  EXPECT_NEAR(sigma, 0.01, 1e-12);
  const std::vector<double> g2{-1.0, -1.2};
  ParameterStatistics(kGamma3, g2, &mu, &sigma);
  EXPECT_NEAR(mu, -1.1, 1e-12);
  EXPECT_NEAR(sigma, 0.1, 1e-9);
}

/// Five model edges seen from nearly the same view: a square's four sides and a diagonal-ish
/// fifth line. Edge 3 is detected in only 3 of 10 images.
std::vector<ImageObservations> ConstructedClass(double base_length_jitter, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.3);
  std::uniform_real_distribution<double> jitter(1.0 - base_length_jitter, 1.0 + base_length_jitter);
  std::vector<ImageObservations> images;
  for (int i = 0; i < 10; ++i) {
    ImageObservations im;
    const double j = jitter(rng);
    const Line2 lines[5] = {
        {100, 100, 100 + 100 * j, 100},  // edge 0: length varies
        {200, 110, 200, 200},            // edge 1
        {190, 210, 110, 210},            // edge 2
        {95, 200, 95, 120},              // edge 3 (rarely detected)
        {130, 140, 170, 180},            // edge 4
    };
    for (int e = 0; e < 5; ++e) {
      if (e == 3 && i >= 3) continue;
      Line2 l = lines[e];
      l.x1 += noise(rng);
      l.y1 += noise(rng);
      l.x2 += noise(rng);
      l.y2 += noise(rng);
      im.matches.push_back(
          {static_cast<std::uint32_t>(e), static_cast<std::uint32_t>(im.segments.size())});
      im.segments.push_back(l);
    }
    // Unmatched clutter.
    im.segments.push_back({400, 300, 480, 320});
    im.segments.push_back({500, 50, 520, 150});
    images.push_back(im);
  }
  return images;
}

TEST(ClassStatistics, PTAndPruningOnAConstructedCase) {
  const auto images = ConstructedClass(0.0, 1);
  StatisticsOptions o;
  const ClassStatistics s = BuildClassStatistics(images, 5, o);
  EXPECT_EQ(s.images, 10);
  EXPECT_DOUBLE_EQ(s.edge_rates[0], 1.0);
  EXPECT_DOUBLE_EQ(s.edge_rates[3], 0.3);
  // Candidates: edges {0, 1, 2, 4} (edge 3 below p_T) -> C(4, 3) = 4 triplets, all with p_T = 1.
  EXPECT_EQ(s.candidates, 4);
  EXPECT_EQ(s.kept_after_p_t, 4);
  ASSERT_EQ(s.triplets.size(), 4u);
  for (const auto& t : s.triplets) {
    EXPECT_DOUBLE_EQ(t.p_t, 1.0);
    for (std::uint32_t e : t.edges)
      EXPECT_NE(e, 3u);
    for (int p = 0; p < kNumTripletParams; ++p)
      EXPECT_GE(t.stats.sigma[p], p < 4 ? 0.02 : 0.01);
  }
  for (std::size_t r = 0; r < s.triplets.size(); ++r)
    EXPECT_EQ(s.triplets[r].rank, r);
  // With p_T allowed down to 0.3, the triplets with edge 3 appear (C(5, 3) = 10).
  o.min_p_t = 0.3;
  EXPECT_EQ(BuildClassStatistics(images, 5, o).kept_after_p_t, 10);
}

TEST(ClassStatistics, KeepsTheOrderingWithTheSmallestVariance) {
  // Edge 0's length varies by +-40%: as a base it would spread all four ratios.
  const auto images = ConstructedClass(0.4, 2);
  StatisticsOptions o;
  o.max_sigma_distance = 10;  // keep everything, only the ordering is under test
  const ClassStatistics s = BuildClassStatistics(images, 5, o);
  ASSERT_FALSE(s.triplets.empty());
  for (const auto& t : s.triplets)
    EXPECT_NE(t.edges[0], 0u) << "edge 0 must not be the base";
}

TEST(ClassStatistics, SigmaFloorOnIdenticalObservations) {
  auto images = ConstructedClass(0.0, 3);
  for (auto& im : images)
    im = images[0];  // ten identical renders
  const ClassStatistics s = BuildClassStatistics(images, 5, {});
  ASSERT_FALSE(s.triplets.empty());
  for (const auto& t : s.triplets)
    for (int p = 0; p < kNumTripletParams; ++p)
      EXPECT_DOUBLE_EQ(t.stats.sigma[p], p < 4 ? 0.02 : 0.01);
}

TEST(ClassStatistics, DistinctivenessPenalizesATripletWithLookAlikes) {
  auto images = ConstructedClass(0.0, 4);
  // In every image, plant shifted copies of edges 0, 1, 2 as seen in other images (other noise:
  // often closer to the class mean than the image's own lines) and of nothing else.
  const auto originals = images;
  for (std::size_t i = 0; i < images.size(); ++i) {
    auto& im = images[i];
    for (int rep = 1; rep <= 3; ++rep)
      for (std::uint32_t e : {0u, 1u, 2u}) {
        Line2 l = originals[(i + rep) % originals.size()].segments[e];
        l.x1 += 250 * rep;
        l.x2 += 250 * rep;
        l.y1 += 150;
        l.y2 += 150;
        im.segments.push_back(l);
      }
  }
  const ClassStatistics s = BuildClassStatistics(images, 5, {});
  ASSERT_EQ(s.triplets.size(), 4u);
  const TrainedTriplet* t012 = nullptr;
  for (const auto& t : s.triplets) {
    std::array<std::uint32_t, 3> e = t.edges;
    std::sort(e.begin(), e.end());
    if (e == std::array<std::uint32_t, 3>{0, 1, 2}) t012 = &t;
  }
  ASSERT_NE(t012, nullptr);
  for (const auto& t : s.triplets)
    if (&t != t012) {
      EXPECT_LT(t.distinctiveness, t012->distinctiveness);
    }
  EXPECT_EQ(t012->rank, 3u);  // ranked last
}

}  // namespace
}  // namespace tribors::tools
