#include "core/triplet/triplet.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <numbers>
#include <random>
#include <vector>

namespace tribors {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kInvarianceTol = 1e-9;

Line2 Transform(const Line2& l, double angle, double scale, double tx, double ty) {
  const double c = std::cos(angle) * scale, s = std::sin(angle) * scale;
  return {c * l.x1 - s * l.y1 + tx, s * l.x1 + c * l.y1 + ty, c * l.x2 - s * l.y2 + tx,
          s * l.x2 + c * l.y2 + ty};
}

Line2 Reverse(const Line2& l) {
  return {l.x2, l.y2, l.x1, l.y1};
}

TEST(Triplet, KnownParametersOfAHandMadeTriplet) {
  // Base along +x, midpoint (0, 0), length 2. L2 vertical at (0, 1), L3 at 45 degrees at (-1, -1).
  const Line2 base{-1, 0, 1, 0}, l2{0, 0.5, 0, 1.5}, l3{-1.5, -1.5, -0.5, -0.5};
  TripletFeatures f;
  ASSERT_TRUE(ComputeTriplet(base, l2, l3, &f));
  EXPECT_NEAR(f.l1, 2.0, 1e-12);
  EXPECT_NEAR(f.p[kR2], 0.5, 1e-12);
  EXPECT_NEAR(f.p[kR3], std::sqrt(2.0) / 2.0, 1e-12);
  EXPECT_NEAR(f.p[kQ2], 0.5, 1e-12);
  EXPECT_NEAR(f.p[kQ3], std::sqrt(2.0) / 2.0, 1e-12);
  EXPECT_NEAR(f.p[kTheta2], kPi / 2, 1e-12);      // m2 at +90 degrees of +x
  EXPECT_NEAR(f.p[kTheta3], 5 * kPi / 4, 1e-12);  // m3 at 225 degrees
  EXPECT_NEAR(f.p[kGamma2], -kPi / 2, 1e-12);
  EXPECT_NEAR(f.p[kGamma3], -3 * kPi / 4, 1e-12);  // +45 degrees is -135 modulo pi
}

TEST(Triplet, BaseDirectionPutsTheSecondMidpointCounterClockwise) {
  const Line2 base{-1, 0, 1, 0}, l3{3, 3, 4, 3};
  TripletFeatures above, below;
  ASSERT_TRUE(ComputeTriplet(base, {0, 1, 0, 1.5}, l3, &above));
  ASSERT_TRUE(ComputeTriplet(base, {0, -1, 0, -1.5}, l3, &below));
  for (const TripletFeatures* f : {&above, &below}) {
    EXPECT_GE(f->p[kTheta2], 0.0);
    EXPECT_LT(f->p[kTheta2], kPi);
    EXPECT_GE(f->p[kTheta3], 0.0);
    EXPECT_LT(f->p[kTheta3], 2 * kPi);
    EXPECT_LE(f->p[kGamma2], 0.0);
    EXPECT_GT(f->p[kGamma2], -kPi);
  }
  // Below the base: the base direction is flipped, so theta2 is again pi/2 and theta3 turns by pi.
  EXPECT_NEAR(above.p[kTheta2], kPi / 2, 1e-12);
  EXPECT_NEAR(below.p[kTheta2], kPi / 2, 1e-12);
  EXPECT_NEAR(WrapAngle(below.p[kTheta3] - above.p[kTheta3], 2 * kPi), kPi, 1e-9);
}

TEST(Triplet, InvariantToTranslationRotationScaleAndSegmentDirection) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-100, 100);
  int checked = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Line2 a{u(rng), u(rng), u(rng), u(rng)}, b{u(rng), u(rng), u(rng), u(rng)},
        c{u(rng), u(rng), u(rng), u(rng)};
    TripletFeatures f0;
    if (!ComputeTriplet(a, b, c, &f0)) continue;
    // Keep away from the theta2 seam, where an arbitrarily small change flips the base.
    if (f0.p[kTheta2] < 1e-6 || f0.p[kTheta2] > kPi - 1e-6) continue;
    const double angle = u(rng) * 0.1, scale = 0.1 + std::abs(u(rng)) * 0.05;
    const double tx = u(rng) * 10, ty = u(rng) * 10;
    TripletFeatures f1;
    ASSERT_TRUE(ComputeTriplet(Reverse(Transform(a, angle, scale, tx, ty)),
                               Transform(b, angle, scale, tx, ty),
                               Reverse(Transform(c, angle, scale, tx, ty)), &f1));
    for (int i = 0; i < kNumTripletParams; ++i)
      EXPECT_NEAR(ParamDifference(i, f1.p[i], f0.p[i]), 0.0, kInvarianceTol) << "param " << i;
    EXPECT_NEAR(f1.l1, f0.l1 * scale, 1e-9 * f0.l1 * scale);
    ++checked;
  }
  EXPECT_GT(checked, 1500);
}

TEST(Triplet, DegenerateAndCollinearTripletsAreRejected) {
  TripletFeatures f;
  const Line2 base{0, 0, 10, 0};
  EXPECT_FALSE(ComputeTriplet(base, {20, 0, 30, 0}, {40, 0, 50, 0}, &f));  // one line
  EXPECT_FALSE(ComputeTriplet(base, {1, 1, 1, 1}, {0, 5, 5, 5}, &f));      // zero length
  EXPECT_FALSE(ComputeTriplet(base, {4, -1, 6, 1}, {0, 5, 5, 5}, &f));     // m2 == m1
  EXPECT_TRUE(ComputeTriplet(base, {20, 0, 30, 0}, {40, 5, 50, 5}, &f));   // L3 off the line
}

TEST(Triplet, AngleWrapAroundAtTheRangeEnds) {
  EXPECT_NEAR(WrapAngle(2 * kPi - 0.01, 2 * kPi), -0.01, 1e-12);
  EXPECT_NEAR(WrapAngle(-kPi + 0.01, kPi), 0.01, 1e-12);
  EXPECT_NEAR(WrapAngle(kPi, 2 * kPi), kPi, 1e-12);  // (-p/2, p/2]
  // gamma near 0 and near -pi are the same orientation.
  EXPECT_NEAR(ParamDifference(kGamma2, -0.005, -kPi + 0.005), -0.01 + kPi - kPi, 1e-12);
  EXPECT_NEAR(std::abs(ParamDifference(kGamma2, -0.005, -kPi + 0.005)), 0.01, 1e-12);
  EXPECT_NEAR(std::abs(ParamDifference(kTheta3, 0.01, 2 * kPi - 0.01)), 0.02, 1e-12);
}

// PositiveMod skips std::fmod for |x| < 2m; its value must stay fmod's (shifted into [0, m)) bit
// for bit, at the boundaries and just beside them too.
TEST(Triplet, PositiveModIsFmodBitForBit) {
  const auto reference = [](double x, double m) {
    double r = std::fmod(x, m);
    if (r < 0) r += m;
    if (r >= m) r -= m;
    return r;
  };
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  int checked = 0;
  for (double m : {kPi, 2 * kPi, 1.0, 0.3, 1e-3}) {
    std::vector<double> xs;
    for (double k : {-3.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 3.0})
      for (double x0 : {k * m, std::nextafter(k * m, -10 * m), std::nextafter(k * m, 10 * m)})
        xs.push_back(x0);
    for (int i = 0; i < 20000; ++i)
      xs.push_back(u(rng) * m);
    for (double x : xs) {
      const double got = PositiveMod(x, m), want = reference(x, m);
      ASSERT_EQ(std::memcmp(&got, &want, sizeof got), 0)
          << "x " << x << " m " << m << ": " << got << " against fmod's " << want;
      ASSERT_GE(got, 0.0);
      ASSERT_LT(got, m);
      ++checked;
    }
  }
  EXPECT_GT(checked, 100000);
}

TripletStats StatsFrom(const TripletFeatures& f, double sigma_d, double sigma_o) {
  TripletStats m;
  m.mu = f.p;
  for (int i = 0; i < kNumTripletParams; ++i)
    m.sigma[i] = i < kNumDistanceParams ? sigma_d : sigma_o;
  m.mu_l1 = f.l1;
  m.mu_abs = {f.l1, f.l2, f.l3, f.d2, f.d3};
  return m;
}

TEST(TripletCost, ZeroForTheModelItselfAndScaleFromEq3) {
  const Line2 base{-10, 0, 10, 0}, l2{0, 5, 0, 15}, l3{-15, -15, -5, -5};
  TripletFeatures f;
  ASSERT_TRUE(ComputeTriplet(base, l2, l3, &f));
  const TripletStats m = StatsFrom(f, 0.05, 0.02);
  double s = 0;
  EXPECT_NEAR(TripletCost(f, m, {}, &s), 0.0, 1e-12);
  EXPECT_NEAR(s, 1.0, 1e-12);
  // The same triplet 1.5x larger: cost still 0, s = 1.5; 3x larger is outside [0.5, 2].
  TripletFeatures g;
  ASSERT_TRUE(ComputeTriplet(Transform(base, 0.3, 1.5, 7, 8), Transform(l2, 0.3, 1.5, 7, 8),
                             Transform(l3, 0.3, 1.5, 7, 8), &g));
  EXPECT_NEAR(TripletCost(g, m, {}, &s), 0.0, 1e-9);
  EXPECT_NEAR(s, 1.5, 1e-9);
  ASSERT_TRUE(ComputeTriplet(Transform(base, 0.3, 3, 7, 8), Transform(l2, 0.3, 3, 7, 8),
                             Transform(l3, 0.3, 3, 7, 8), &g));
  EXPECT_TRUE(std::isinf(TripletCost(g, m, {}, &s)));
}

TEST(TripletCost, OrientationWeightedMoreAndSigmaNormalized) {
  const Line2 base{-10, 0, 10, 0}, l2{0, 5, 0, 15}, l3{-15, -15, -5, -5};
  TripletFeatures f;
  ASSERT_TRUE(ComputeTriplet(base, l2, l3, &f));
  const TripletStats m = StatsFrom(f, 0.1, 0.1);
  TripletFeatures d = f, o = f;
  d.p[kR2] += 0.1;      // one sigma in a distance
  o.p[kGamma2] += 0.1;  // one sigma in an orientation
  const CostOptions opt{.orientation_weight = 2.0, .distance_weight = 1.0};
  EXPECT_NEAR(TripletCost(d, m, opt), 1.0, 1e-9);
  EXPECT_NEAR(TripletCost(o, m, opt), 2.0, 1e-9);
}

TEST(TripletCost, SeamFlipDoesNotHideACorrectMatch) {
  // m2 almost on the base line: observed a hair clockwise of it, the model trained a hair
  // counter-clockwise. Both describe the same lines.
  const Line2 base{-10, 0, 10, 0}, l3{-5, 8, 5, 12};
  TripletFeatures model_f, obs_f;
  ASSERT_TRUE(ComputeTriplet(base, {15, 0.05, 25, 0.05}, l3, &model_f));
  ASSERT_TRUE(ComputeTriplet(base, {15, -0.05, 25, -0.05}, l3, &obs_f));
  EXPECT_GT(std::abs(obs_f.p[kTheta2] - model_f.p[kTheta2]), 3.0);  // across the seam
  const TripletStats m = StatsFrom(model_f, 0.05, 0.02);
  EXPECT_LT(TripletCost(obs_f, m, {}), 1.0);
}

}  // namespace
}  // namespace tribors
