// MaxPointSigmaPx: the 1-sigma image uncertainty of projected points under a pose covariance,
// checked against closed forms and against sampled poses.
#include "core/pose/pose_uncertainty.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <random>
#include <vector>

namespace tribors {
namespace {

const Camera kCam(640, 480, 550.0, 540.0, 320.0, 240.0);

Pose At(double z) {
  Pose p;
  p.R = Eigen::Matrix3d::Identity();
  p.t = {0.0, 0.0, z};
  return p;
}

TEST(PoseUncertainty, TranslationAcrossTheOpticalAxisScalesWithFocalLengthOverDepth) {
  Mat6 c = Mat6::Zero();
  c(3, 3) = 1e-6;  // sigma_tx = 1 mm
  const std::array<Eigen::Vector3d, 1> origin{Eigen::Vector3d::Zero()};
  // A point on the axis at 0.5 m moves fx * 1 mm / 0.5 m = 1.1 px per sigma.
  EXPECT_NEAR(MaxPointSigmaPx(At(0.5), c, origin, kCam), 1.1, 1e-9);
  EXPECT_NEAR(MaxPointSigmaPx(At(1.0), c, origin, kCam), 0.55, 1e-9);
  c(3, 3) = 0;
  c(4, 4) = 1e-6;  // sigma_ty = 1 mm: fy
  EXPECT_NEAR(MaxPointSigmaPx(At(0.5), c, origin, kCam), 1.08, 1e-9);
}

TEST(PoseUncertainty, DepthAloneDoesNotMoveAPointOnTheAxisButMovesOneBesideIt) {
  Mat6 c = Mat6::Zero();
  c(5, 5) = 1e-4;  // sigma_tz = 1 cm
  const std::array<Eigen::Vector3d, 1> on_axis{Eigen::Vector3d::Zero()};
  EXPECT_NEAR(MaxPointSigmaPx(At(0.5), c, on_axis, kCam), 0.0, 1e-9);
  // x = 0.1 m at z = 0.5 m: u - cx = fx x / z; d/dz = -fx x / z^2 = -220 px/m -> 2.2 px.
  const std::array<Eigen::Vector3d, 2> two{Eigen::Vector3d::Zero(), Eigen::Vector3d(0.1, 0, 0)};
  EXPECT_NEAR(MaxPointSigmaPx(At(0.5), c, two, kCam), 2.2, 1e-9);
}

TEST(PoseUncertainty, RotationAboutTheOpticalAxisMovesPointsByTheirRadius) {
  Mat6 c = Mat6::Zero();
  c(2, 2) = 1e-6;  // sigma_omega_z = 1 mrad
  const std::array<Eigen::Vector3d, 1> point{Eigen::Vector3d(0.05, 0, 0)};
  // The point moves 0.05 m * 1 mrad = 50 um sideways (in y) at 0.5 m: fy * 5e-5 / 0.5 px.
  EXPECT_NEAR(MaxPointSigmaPx(At(0.5), c, point, kCam), 540.0 * 5e-5 / 0.5, 1e-9);
}

TEST(PoseUncertainty, MatchesTheSpreadOfSampledPoses) {
  // A full covariance: the predicted sigma is the largest, over the points, of the spread of their
  // projections under poses drawn from it (left perturbation), along the worst direction.
  Eigen::Matrix<double, 6, 6> a;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j)
      a(i, j) = n(rng);
  Mat6 c = a * a.transpose();
  c.topLeftCorner<3, 3>() *= 1e-6;      // ~1 mrad
  c.bottomRightCorner<3, 3>() *= 1e-6;  // ~1 mm
  c.topRightCorner<3, 3>() *= 1e-6;
  c.bottomLeftCorner<3, 3>() *= 1e-6;
  Pose pose = At(0.6);
  pose.R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  std::vector<Eigen::Vector3d> cube;
  for (int k = 0; k < 8; ++k)
    cube.emplace_back(k & 1 ? 0.06 : -0.06, k & 2 ? 0.06 : -0.06, k & 4 ? 0.06 : -0.06);
  const double predicted = MaxPointSigmaPx(pose, c, cube, kCam);
  ASSERT_GT(predicted, 0.1);

  const Eigen::LLT<Mat6> llt(c);
  const Mat6 L = llt.matrixL();
  constexpr int kSamples = 20000;
  double sampled = 0;
  for (const Eigen::Vector3d& X : cube) {
    const Eigen::Vector2d q0 = kCam.ProjectIdeal(pose.apply(X));
    Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
    std::mt19937_64 r(11);
    for (int s = 0; s < kSamples; ++s) {
      Eigen::Matrix<double, 6, 1> z;
      for (int i = 0; i < 6; ++i)
        z(i) = n(r);
      const Eigen::Matrix<double, 6, 1> d = L * z;
      Pose q;
      const Eigen::Vector3d w = d.head<3>();
      q.R = (w.norm() > 0 ? Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix()
                          : Eigen::Matrix3d::Identity()) *
            pose.R;
      q.t = pose.t + d.tail<3>();
      const Eigen::Vector2d e = kCam.ProjectIdeal(q.apply(X)) - q0;
      scatter += e * e.transpose();
    }
    scatter /= kSamples;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(scatter);
    sampled = std::max(sampled, std::sqrt(es.eigenvalues().maxCoeff()));
  }
  EXPECT_NEAR(predicted, sampled, 0.03 * predicted);
}

TEST(PoseUncertainty, PointsBehindTheCameraAreLeftOut) {
  Mat6 c = Mat6::Identity() * 1e-6;
  const std::array<Eigen::Vector3d, 1> behind{Eigen::Vector3d(0, 0, -1.0)};
  EXPECT_EQ(MaxPointSigmaPx(At(0.5), c, behind, kCam), 0.0);
  EXPECT_EQ(MaxPointSigmaPx(At(0.5), c, {}, kCam), 0.0);
}

}  // namespace
}  // namespace tribors
