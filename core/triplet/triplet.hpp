#pragma once
/// Line triplets and their invariant parametrization (METHOD.md, "Line triplets").
///
/// A triplet is three non-collinear segments (L1 = base, L2, L3). With m_i the midpoint, l_i the
/// length and phi_i the orientation of segment i as an undirected line:
///  * r2 = l2/l1, r3 = l3/l1, q2 = d2/l1, q3 = d3/l1 with d_i = |m_i - m1|  (scale-free lengths)
///  * theta2 in [0, pi): direction of m2 - m1 from the base direction, where the base direction
///    (phi1 or phi1 + pi) is chosen so that m2 lies counter-clockwise of it (angles measured with
///    atan2(y, x) in image coordinates)
///  * theta3 in [0, 2 pi): direction of m3 - m1 from the same base direction
///  * gamma_i in (-pi, 0]: orientation of L_i minus orientation of L1, modulo pi
/// These eight values are invariant to image translation, rotation and scale. The absolute base
/// length l1 [px] is kept beside them: it carries the scale (METHOD.md Eq. 3).

#include <array>
#include <cmath>
#include <cstdint>

namespace tribors {

/// The minimal description of a segment that triplets need [px].
struct Line2 {
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;
};

/// Parameter indices. Distances first, then orientations.
enum TripletParam : int {
  kR2 = 0,      ///< l2 / l1
  kR3 = 1,      ///< l3 / l1
  kQ2 = 2,      ///< d2 / l1
  kQ3 = 3,      ///< d3 / l1
  kTheta2 = 4,  ///< [rad] in [0, pi)
  kTheta3 = 5,  ///< [rad] in [0, 2 pi)
  kGamma2 = 6,  ///< [rad] in (-pi, 0]
  kGamma3 = 7,  ///< [rad] in (-pi, 0]
};
constexpr int kNumTripletParams = 8;
constexpr int kNumDistanceParams = 4;

struct TripletFeatures {
  std::array<double, kNumTripletParams> p{};
  double l1 = 0;                          ///< [px] absolute base length (not invariant: the scale)
  double l2 = 0, l3 = 0, d2 = 0, d3 = 0;  ///< [px] absolute, for the scale factor of Eq. 3
};

struct TripletLimits {
  double min_length_px = 1e-6;      ///< a segment shorter than this makes the triplet degenerate
  double min_midpoint_dist = 1e-6;  ///< [in units of l1] m2 must be off m1 for theta2 to exist
  /// Collinear when both other lines are within this angle [rad] of the base orientation and
  /// their midpoints within `collinear_offset` [in units of l1] of the base line.
  double collinear_angle = 0.02;
  double collinear_offset = 0.02;
};

/// Parameters of (base, b, c). False when the triplet is degenerate (a zero-length segment, m2 on
/// m1) or the three lines are collinear.
bool ComputeTriplet(const Line2& base, const Line2& b, const Line2& c, TripletFeatures* out,
                    const TripletLimits& limits = {});

/// The 6 orderings of three items: kOrderings[k] = indices (base, second, third).
inline constexpr std::array<std::array<std::uint8_t, 3>, 6> kOrderings{
    {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};

/// x modulo m into [0, m), for m > 0. The value of std::fmod, shifted; the common cases skip
/// the division: for |x| < m fmod returns x itself, and for m <= |x| < 2m it returns x minus m
/// with x's sign, a subtraction that is exact there (Sterbenz: the operands are within a factor
/// of 2; the outer copysign gives x = -m fmod's -0), so the value is fmod's bit for bit (angle
/// differences of up to two periods, as the triplet terms take, stay off the division).
inline double PositiveMod(double x, double m) {
  const double ax = std::fabs(x);
  double r = ax < m ? x : ax < 2 * m ? std::copysign(x - std::copysign(m, x), x) : std::fmod(x, m);
  if (r < 0) r += m;
  if (r >= m) r -= m;  // rounding at the boundary
  return r;
}

/// Wrap an angle difference into (-period/2, period/2].
inline double WrapAngle(double diff, double period) {
  double r = PositiveMod(diff + 0.5 * period, period) - 0.5 * period;  // [-p/2, p/2)
  if (r == -0.5 * period) r = 0.5 * period;
  return r;
}

/// Expected values of a model triplet (what the model file stores per triplet).
struct TripletStats {
  std::array<double, kNumTripletParams> mu{};
  std::array<double, kNumTripletParams> sigma{};  ///< > 0 (floored when trained)
  double mu_l1 = 0;  ///< [px] mean base length at the training distance
  /// Mean absolute distances [px] at training: l1, l2, l3, d2, d3 (Eq. 3 denominators).
  std::array<double, 5> mu_abs{};
};

struct CostOptions {
  double orientation_weight = 2.0;  ///< w for theta2, theta3, gamma2, gamma3
  double distance_weight = 1.0;     ///< w for r2, r3, q2, q3
  double min_scale = 0.5;           ///< allowed range of the scale factor s of Eq. 3
  double max_scale = 2.0;
};

/// Signed wrapped difference (observed - expected) of parameter i, honouring its period.
double ParamDifference(int i, double observed, double expected);

/// Eq. 1-3: cost of observed features against a model triplet; `scale` receives s of Eq. 3.
/// Returns +infinity when s is outside [min_scale, max_scale]. The observation is compared with
/// both choices of the base direction (the canonical one, theta2 in [0, pi), and the flipped one,
/// theta2 + pi and theta3 + pi) and the lower cost is taken, so that the ordering rule's seam
/// (m2 nearly on the base line) cannot hide a correct match. TripletSearch decomposes exactly
/// this cost.
double TripletCost(const TripletFeatures& observed, const TripletStats& model,
                   const CostOptions& options, double* scale = nullptr);

}  // namespace tribors
