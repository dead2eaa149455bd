#include "core/triplet/triplet.hpp"

#include <cmath>
#include <limits>
#include <numbers>

namespace tribors {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

/// (phi_i - phi_1) modulo pi, into (-pi, 0].
double RelativeOrientation(double phi_i, double phi_1) {
  const double g = PositiveMod(phi_i - phi_1, kPi);  // [0, pi)
  return g > 0.0 ? g - kPi : 0.0;
}

}  // namespace

bool ComputeTriplet(const Line2& s1, const Line2& s2, const Line2& s3, TripletFeatures* out,
                    const TripletLimits& limits) {
  const double l1 = std::hypot(s1.x2 - s1.x1, s1.y2 - s1.y1);
  const double l2 = std::hypot(s2.x2 - s2.x1, s2.y2 - s2.y1);
  const double l3 = std::hypot(s3.x2 - s3.x1, s3.y2 - s3.y1);
  if (!(l1 > limits.min_length_px && l2 > limits.min_length_px && l3 > limits.min_length_px))
    return false;
  const double m1x = 0.5 * (s1.x1 + s1.x2), m1y = 0.5 * (s1.y1 + s1.y2);
  const double v2x = 0.5 * (s2.x1 + s2.x2) - m1x, v2y = 0.5 * (s2.y1 + s2.y2) - m1y;
  const double v3x = 0.5 * (s3.x1 + s3.x2) - m1x, v3y = 0.5 * (s3.y1 + s3.y2) - m1y;
  const double d2 = std::hypot(v2x, v2y), d3 = std::hypot(v3x, v3y);
  if (!(d2 > limits.min_midpoint_dist * l1)) return false;

  const double phi1 = PositiveMod(std::atan2(s1.y2 - s1.y1, s1.x2 - s1.x1), kPi);
  const double phi2 = std::atan2(s2.y2 - s2.y1, s2.x2 - s2.x1);
  const double phi3 = std::atan2(s3.y2 - s3.y1, s3.x2 - s3.x1);
  const double gamma2 = RelativeOrientation(phi2, phi1);
  const double gamma3 = RelativeOrientation(phi3, phi1);

  // Collinearity: both lines parallel to the base and their midpoints on the base line.
  const double ux = std::cos(phi1), uy = std::sin(phi1);
  const auto near_parallel = [&](double g) {
    return std::min(-g, kPi + g) < limits.collinear_angle;  // g in (-pi, 0]
  };
  const double off2 = std::abs(ux * v2y - uy * v2x) / l1;
  const double off3 = std::abs(ux * v3y - uy * v3x) / l1;
  if (near_parallel(gamma2) && near_parallel(gamma3) && off2 < limits.collinear_offset &&
      off3 < limits.collinear_offset)
    return false;

  // Base direction: phi1 or phi1 + pi, whichever puts m2 counter-clockwise (theta2 in [0, pi)).
  const double a2 = PositiveMod(std::atan2(v2y, v2x) - phi1, kTwoPi);
  double base = phi1;
  double theta2 = a2;
  if (a2 >= kPi) {
    base = phi1 + kPi;
    theta2 = a2 - kPi;
  }
  const double theta3 = d3 > 0.0 ? PositiveMod(std::atan2(v3y, v3x) - base, kTwoPi) : 0.0;

  TripletFeatures& f = *out;
  f.p[kR2] = l2 / l1;
  f.p[kR3] = l3 / l1;
  f.p[kQ2] = d2 / l1;
  f.p[kQ3] = d3 / l1;
  f.p[kTheta2] = theta2;
  f.p[kTheta3] = theta3;
  f.p[kGamma2] = gamma2;
  f.p[kGamma3] = gamma3;
  f.l1 = l1;
  f.l2 = l2;
  f.l3 = l3;
  f.d2 = d2;
  f.d3 = d3;
  return true;
}

double ParamDifference(int i, double observed, double expected) {
  switch (i) {
    case kTheta2:  // [0, pi) canonically; the flipped base puts it in [pi, 2 pi)
    case kTheta3:
      return WrapAngle(observed - expected, kTwoPi);
    case kGamma2:
    case kGamma3:
      return WrapAngle(observed - expected, kPi);
    default:
      return observed - expected;
  }
}

namespace {

double CostOf(const std::array<double, kNumTripletParams>& p, const TripletStats& m,
              const CostOptions& o) {
  double c = 0;
  for (int i = 0; i < kNumTripletParams; ++i) {
    const double w = i < kNumDistanceParams ? o.distance_weight : o.orientation_weight;
    c += w * std::abs(ParamDifference(i, p[i], m.mu[i])) / m.sigma[i];
  }
  return c;
}

}  // namespace

double TripletCost(const TripletFeatures& f, const TripletStats& m, const CostOptions& o,
                   double* scale) {
  // Eq. 3: the mean of the ideal scale factors of the five distances.
  const std::array<double, 5> obs{f.l1, f.l2, f.l3, f.d2, f.d3};
  double s = 0;
  int n = 0;
  for (int i = 0; i < 5; ++i) {
    if (m.mu_abs[i] > 0) {
      s += obs[i] / m.mu_abs[i];
      ++n;
    }
  }
  s = n > 0 ? s / n : 1.0;
  if (scale) *scale = s;
  if (!(s >= o.min_scale && s <= o.max_scale)) return std::numeric_limits<double>::infinity();

  // The flipped base direction: the same lines observed a hair to the other side of the base
  // line give theta2 + pi and theta3 + pi (lengths and orientations modulo pi are unchanged).
  std::array<double, kNumTripletParams> flipped = f.p;
  flipped[kTheta2] = f.p[kTheta2] + kPi;
  flipped[kTheta3] = PositiveMod(f.p[kTheta3] + kPi, kTwoPi);
  return std::min(CostOf(f.p, m, o), CostOf(flipped, m, o));
}

}  // namespace tribors
