#include "core/pose/line_pose.hpp"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace tribors {
namespace {

constexpr double kRotTolDeg = 0.01;
constexpr double kTransTolRel = 1e-4;

/// The 12 edges of a 84 mm cube.
std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> CubeEdges() {
  std::vector<Eigen::Vector3d> v;
  for (int i = 0; i < 8; ++i)
    v.push_back(0.084 * Eigen::Vector3d(i & 1, (i >> 1) & 1, (i >> 2) & 1));
  const int e[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                        {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> out;
  for (auto& x : e)
    out.push_back({v[x[0]], v[x[1]]});
  return out;
}

/// N draws of `dist` into a vector, the last component first. The test data used to come from
/// `Vector2d(n(rng), n(rng))`, whose arguments C++ evaluates in an unspecified order: g++ (right
/// to left) and clang made different data, and the tolerances below were set on g++'s. This
/// keeps g++'s data for both compilers.
template <int N, typename Dist>
Eigen::Matrix<double, N, 1> Draw(Dist& dist, std::mt19937_64& rng) {
  Eigen::Matrix<double, N, 1> v;
  for (int i = N - 1; i >= 0; --i)
    v[i] = dist(rng);
  return v;
}

/// Image segments of the edges at `truth`, shortened/broken (a random sub-interval of each edge)
/// and perturbed by `noise_px`.
std::vector<LineCorrespondence> Observe(const Pose& truth, const Camera& cam, double noise_px,
                                        std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> lo(0.0, 0.3), hi(0.7, 1.0);
  std::normal_distribution<double> n(0.0, noise_px);
  std::vector<LineCorrespondence> out;
  for (const auto& [a, b] : CubeEdges()) {
    const double s0 = lo(rng), s1 = hi(rng);
    Eigen::Vector2d p = cam.Project(truth.apply(a + s0 * (b - a)));
    Eigen::Vector2d q = cam.Project(truth.apply(a + s1 * (b - a)));
    p += Draw<2>(n, rng);
    q += Draw<2>(n, rng);
    out.push_back({a, b, p, q, 1.0});
  }
  return out;
}

Pose Truth() {
  return Pose::FromRvecT({2.085531, 1.134392, -0.466252}, {0.022526, 0.108448, 0.511004});
}

Pose Perturb(const Pose& p, double rot_deg, double trans_m, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d axis = Draw<3>(n, rng);
  axis.normalize();
  Pose q = p;
  q.R = Eigen::AngleAxisd(rot_deg * M_PI / 180, axis).toRotationMatrix() * p.R;
  q.t += trans_m * Draw<3>(n, rng).normalized();
  return q;
}

TEST(LinePose, ConvergesFromPerturbedStartsOnExactLines) {
  const Camera cam(640, 480, 547.7, 542.1, 338.7, 234.5, Distortion{-0.1, 0.02, 0.001, -0.001, 0});
  const Pose truth = Truth();
  const auto lines = Observe(truth, cam, 0.0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const Pose start = Perturb(truth, 8.0, 0.02, 100 + trial);
    const LinePoseResult r = RefineLinePose(start, lines, cam);
    ASSERT_TRUE(r.converged);
    EXPECT_LT(RotationAngle(r.camera_from_model.R, truth.R) * 180 / M_PI, kRotTolDeg) << trial;
    EXPECT_LT((r.camera_from_model.t - truth.t).norm() / truth.t.norm(), kTransTolRel) << trial;
    EXPECT_LT(r.rms_px, 1e-4);
    EXPECT_EQ(r.used, 12);
  }
}

TEST(LinePose, NoisyLinesGiveSmallErrorAndAMatchingCovariance) {
  const Camera cam(640, 480, 547.7, 542.1, 338.7, 234.5);
  const Pose truth = Truth();
  double rot_err = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const auto lines = Observe(truth, cam, 0.5, 7 + trial);
    const LinePoseResult r = RefineLinePose(Perturb(truth, 3.0, 0.01, trial), lines, cam);
    rot_err = std::max(rot_err, RotationAngle(r.camera_from_model.R, truth.R) * 180 / M_PI);
    EXPECT_NEAR(r.rms_px, 0.5, 0.35);
    // The covariance is positive definite and of the right order for 0.5 px noise.
    const double sigma_rot_deg = std::sqrt(r.covariance.topLeftCorner<3, 3>().trace()) * 180 / M_PI;
    EXPECT_GT(sigma_rot_deg, 0.001);
    EXPECT_LT(sigma_rot_deg, 2.0);
  }
  EXPECT_LT(rot_err, 1.0);
}

TEST(LinePose, RobustToAWrongCorrespondence) {
  const Camera cam(640, 480, 547.7, 542.1, 338.7, 234.5);
  const Pose truth = Truth();
  auto lines = Observe(truth, cam, 0.2, 3);
  lines[4].image_a += Eigen::Vector2d(25, -10);  // one segment matched to the wrong place
  lines[4].image_b += Eigen::Vector2d(25, -10);
  const LinePoseResult r = RefineLinePose(Perturb(truth, 2.0, 0.005, 9), lines, cam);
  EXPECT_LT(RotationAngle(r.camera_from_model.R, truth.R) * 180 / M_PI, 0.5);
}

TEST(LinePose, TooFewLinesIsReported) {
  const Camera cam(640, 480, 500, 500, 320, 240);
  const auto lines = Observe(Truth(), cam, 0.0, 1);
  const LinePoseResult r = RefineLinePose(Truth(), std::span(lines).first(2), cam);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.used, 2);
}

}  // namespace
}  // namespace tribors
