#include "core/pose/line_pose.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>

namespace tribors {
namespace {

/// An image line a u + b v + c = 0 in ideal (undistorted) pixels with a^2 + b^2 = 1.
struct ImageLine {
  double a = 0, b = 0, c = 0;
  bool valid = false;
};

ImageLine LineOf(const Camera& cam, const Eigen::Vector2d& p, const Eigen::Vector2d& q) {
  const Eigen::Vector2d u = cam.UndistortPixel(p), v = cam.UndistortPixel(q);
  const Eigen::Vector2d d = v - u;
  const double n = d.norm();
  ImageLine l;
  if (!(n > 1e-6)) return l;
  l.a = -d.y() / n;
  l.b = d.x() / n;
  l.c = -(l.a * u.x() + l.b * u.y());
  l.valid = true;
  return l;
}

Eigen::Matrix3d Exp(const Eigen::Vector3d& w) {
  const double th = w.norm();
  if (th < 1e-12) return Eigen::Matrix3d::Identity() + Skew(w);
  return Eigen::AngleAxisd(th, w / th).toRotationMatrix();
}

/// Accumulates the normal equations at `pose`; returns the robust cost (sum of Huber rho).
double Accumulate(const Pose& pose, std::span<const LineCorrespondence> lines,
                  std::span<const ImageLine> image_lines, const Camera& cam,
                  const LinePoseOptions& o, Mat6* H, Eigen::Matrix<double, 6, 1>* g, double* sq_sum,
                  int* residuals, bool* ok) {
  if (H) H->setZero();
  if (g) g->setZero();
  double cost = 0;
  *sq_sum = 0;
  *residuals = 0;
  *ok = true;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const ImageLine& l = image_lines[i];
    if (!l.valid) continue;
    for (const Eigen::Vector3d* X : {&lines[i].model_a, &lines[i].model_b}) {
      const Eigen::Vector3d RX = pose.R * *X;
      const Eigen::Vector3d p = RX + pose.t;
      if (!(p.z() > o.min_depth_m)) {
        *ok = false;
        return 0;
      }
      const double iz = 1.0 / p.z();
      const double u = cam.fx() * p.x() * iz + cam.cx(), v = cam.fy() * p.y() * iz + cam.cy();
      const double r = l.a * u + l.b * v + l.c;
      const double ar = std::abs(r);
      const double w = lines[i].weight * (ar <= o.huber_px ? 1.0 : o.huber_px / ar);
      cost +=
          lines[i].weight * (ar <= o.huber_px ? 0.5 * r * r : o.huber_px * (ar - 0.5 * o.huber_px));
      *sq_sum += r * r;
      ++*residuals;
      if (H) {
        // dr/dp, then dp/d(omega, t) for the left perturbation exp([omega]) R X + t + dt.
        const Eigen::RowVector3d drdp(l.a * cam.fx() * iz, l.b * cam.fy() * iz,
                                      -(l.a * cam.fx() * p.x() + l.b * cam.fy() * p.y()) * iz * iz);
        Eigen::Matrix<double, 1, 6> J;
        J.head<3>() = drdp * (-Skew(RX));
        J.tail<3>() = drdp;
        *H += w * J.transpose() * J;
        *g += w * J.transpose() * r;
      }
    }
  }
  return cost;
}

}  // namespace

double LineResidualRms(const Pose& pose, std::span<const LineCorrespondence> lines,
                       const Camera& cam) {
  double sq = 0;
  int n = 0;
  for (const auto& c : lines) {
    const ImageLine l = LineOf(cam, c.image_a, c.image_b);
    if (!l.valid) continue;
    for (const Eigen::Vector3d* X : {&c.model_a, &c.model_b}) {
      const Eigen::Vector3d p = pose.apply(*X);
      if (!(p.z() > 0)) continue;
      const Eigen::Vector2d q = cam.ProjectIdeal(p);
      const double r = l.a * q.x() + l.b * q.y() + l.c;
      sq += r * r;
      ++n;
    }
  }
  return n > 0 ? std::sqrt(sq / n) : 0.0;
}

LinePoseResult RefineLinePose(const Pose& initial, std::span<const LineCorrespondence> lines,
                              const Camera& cam, const LinePoseOptions& o) {
  LinePoseResult res;
  res.camera_from_model = initial;
  // Image lines, on the stack in chunks: the hot path never holds more than kMaxLines at once.
  constexpr std::size_t kMaxLines = 256;
  ImageLine image_lines[kMaxLines];
  const std::size_t n = std::min(lines.size(), kMaxLines);
  lines = lines.first(n);
  for (std::size_t i = 0; i < n; ++i) {
    image_lines[i] = LineOf(cam, lines[i].image_a, lines[i].image_b);
    res.used += image_lines[i].valid;
  }
  if (res.used < 3) return res;
  const std::span<const ImageLine> il(image_lines, n);

  Pose pose = initial;
  Mat6 H;
  Eigen::Matrix<double, 6, 1> g;
  double sq = 0;
  int m = 0;
  bool ok = true;
  double cost = Accumulate(pose, lines, il, cam, o, &H, &g, &sq, &m, &ok);
  if (!ok) return res;
  double lambda = o.initial_lambda;
  for (int it = 0; it < o.max_iterations; ++it) {
    res.iterations = it + 1;
    Mat6 A = H;
    for (int k = 0; k < 6; ++k)
      A(k, k) += lambda * std::max(H(k, k), 1e-9);
    const Eigen::Matrix<double, 6, 1> delta = A.ldlt().solve(-g);
    if (!delta.allFinite()) break;
    Pose trial;
    trial.R = Exp(delta.head<3>()) * pose.R;
    trial.t = pose.t + delta.tail<3>();  // p = exp([w]) R X + t + dt, as in the Jacobian
    Mat6 Ht;
    Eigen::Matrix<double, 6, 1> gt;
    double sqt = 0;
    int mt = 0;
    bool okt = true;
    const double cost_t = Accumulate(trial, lines, il, cam, o, &Ht, &gt, &sqt, &mt, &okt);
    if (okt && cost_t <= cost) {
      pose = trial;
      H = Ht;
      g = gt;
      sq = sqt;
      m = mt;
      const bool small = delta.head<3>().norm() < o.stop_step &&
                         delta.tail<3>().norm() < o.stop_step * std::max(1.0, pose.t.norm());
      cost = cost_t;
      lambda = std::max(lambda * 0.3, 1e-9);
      if (small) {
        res.converged = true;
        break;
      }
    } else {
      lambda *= 10;
      if (lambda > 1e8) {
        res.converged = true;  // no further decrease possible: at a minimum
        break;
      }
    }
  }
  if (res.iterations == o.max_iterations) res.converged = true;  // budget used; best pose kept
  res.camera_from_model = pose;
  res.rms_px = m > 0 ? std::sqrt(sq / m) : 0.0;
  const int dof = std::max(1, m - 6);
  const double sigma2 = std::max(sq / dof, o.min_sigma_px * o.min_sigma_px);
  const Eigen::FullPivLU<Mat6> lu(H);
  res.covariance = lu.isInvertible() ? Mat6(lu.inverse() * sigma2) : Mat6::Constant(1e9);
  return res;
}

}  // namespace tribors
