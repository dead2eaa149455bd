#include "core/wireframe/near_symmetry.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace tribors {

namespace {

struct Corner {
  Eigen::Vector3d origin;
  Eigen::Matrix3d frame;  ///< columns: first edge's direction, in-plane normal, their cross
  double angle = 0;       ///< [rad] between the two edges
  double len1 = 0, len2 = 0;
};

double PointSegmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                            const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double l2 = ab.squaredNorm();
  const double s = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  return (a + s * ab - p).norm();
}

}  // namespace

std::vector<NearSymmetry> FindNearSymmetries(const Wireframe& w, const NearSymmetryOptions& o) {
  std::vector<NearSymmetry> out;
  if (w.edges.size() < 3 || w.vertices.empty()) return out;
  const double tol = o.distance_share * (w.BoundsMax() - w.BoundsMin()).norm();
  const double cos_tol = std::cos(o.angle_deg * std::numbers::pi / 180.0);
  std::vector<Eigen::Vector3d> dir(w.edges.size());
  std::vector<double> len(w.edges.size());
  double total = 0;
  for (std::size_t e = 0; e < w.edges.size(); ++e) {
    const Eigen::Vector3d d = w.vertices[w.edges[e].b] - w.vertices[w.edges[e].a];
    len[e] = d.norm();
    dir[e] = d / std::max(len[e], 1e-12);
    total += len[e];
  }
  if (!(total > 0)) return out;

  // Every corner: a vertex and an ordered pair of its edges that are not parallel.
  std::vector<std::vector<std::size_t>> incident(w.vertices.size());
  for (std::size_t e = 0; e < w.edges.size(); ++e) {
    incident[w.edges[e].a].push_back(e);
    incident[w.edges[e].b].push_back(e);
  }
  std::vector<Corner> corners;
  for (std::size_t v = 0; v < w.vertices.size(); ++v)
    for (std::size_t i : incident[v])
      for (std::size_t j : incident[v]) {
        if (i == j) continue;
        const Eigen::Vector3d d1 = w.edges[i].a == v ? dir[i] : Eigen::Vector3d(-dir[i]);
        const Eigen::Vector3d d2 = w.edges[j].a == v ? dir[j] : Eigen::Vector3d(-dir[j]);
        const Eigen::Vector3d n = d1.cross(d2);
        if (n.norm() < 0.05) continue;  // (nearly) parallel: no frame
        Corner c;
        c.origin = w.vertices[v];
        c.frame.col(0) = d1;
        c.frame.col(2) = n.normalized();
        c.frame.col(1) = c.frame.col(2).cross(d1);
        c.angle = std::acos(std::clamp(d1.dot(d2), -1.0, 1.0));
        c.len1 = len[i];
        c.len2 = len[j];
        corners.push_back(c);
      }

  // The share of the edge length that x -> R x + t lays onto edges (9 samples an edge).
  auto overlap = [&](const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
    double covered = 0, uncovered = 0;
    for (std::size_t e = 0; e < w.edges.size(); ++e) {
      const Eigen::Vector3d a = R * w.vertices[w.edges[e].a] + t;
      const Eigen::Vector3d d = R * dir[e];
      int on = 0;
      for (int s = 0; s <= 8; ++s) {
        const Eigen::Vector3d p = a + (len[e] * s / 8.0) * d;
        for (std::size_t f = 0; f < w.edges.size(); ++f)
          if (std::abs(d.dot(dir[f])) >= cos_tol &&
              PointSegmentDistance(p, w.vertices[w.edges[f].a], w.vertices[w.edges[f].b]) <= tol) {
            ++on;
            break;
          }
      }
      covered += len[e] * on / 9.0;
      uncovered += len[e] * (9 - on) / 9.0;
      if (uncovered > (1 - o.min_overlap) * total) return 0.0;  // cannot reach min_overlap
    }
    return covered / total;
  };

  const double same_angle = 3 * std::numbers::pi / 180.0,
               same_rotation = std::cos(std::numbers::pi / 180.0);
  auto rotation_cos = [](const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
    return std::clamp(((a.transpose() * b).trace() - 1) / 2, -1.0, 1.0);
  };
  const double edges = static_cast<double>(w.edges.size());
  const int max_trials =
      static_cast<int>(std::min<double>(o.max_trials, 2e8 / (9 * edges * edges)));
  int trials = 0;
  std::vector<NearSymmetry> found;  // every candidate scored, to skip repeats
  for (std::size_t ia = 0; ia < corners.size() && trials < max_trials; ++ia)
    for (std::size_t ib = 0; ib < corners.size() && trials < max_trials; ++ib) {
      const Corner& A = corners[ia];
      const Corner& B = corners[ib];
      if (std::abs(A.angle - B.angle) > same_angle ||
          std::abs(A.len1 - B.len1) > 0.1 * std::max(A.len1, B.len1) ||
          std::abs(A.len2 - B.len2) > 0.1 * std::max(A.len2, B.len2))
        continue;
      NearSymmetry s;
      s.R = B.frame * A.frame.transpose();
      s.t = B.origin - s.R * A.origin;
      if (rotation_cos(s.R, Eigen::Matrix3d::Identity()) >= same_rotation && s.t.norm() <= tol)
        continue;  // the identity
      bool repeat = false;
      for (const NearSymmetry& f : found)
        if (rotation_cos(s.R, f.R) >= same_rotation && (s.t - f.t).norm() <= tol) {
          repeat = true;
          break;
        }
      if (repeat) continue;
      ++trials;
      s.overlap = overlap(s.R, s.t);
      found.push_back(s);
    }
  std::stable_sort(found.begin(), found.end(), [](const NearSymmetry& a, const NearSymmetry& b) {
    return a.overlap > b.overlap;
  });
  // A part that is only nearly symmetric gives a motion several times over, from corners a
  // little apart: each once, as the best-scoring of those within the angle tolerance.
  for (const NearSymmetry& f : found) {
    if (f.overlap < o.min_overlap || out.size() >= static_cast<std::size_t>(o.max_results)) break;
    if (f.overlap >= o.max_overlap) continue;
    bool repeat = false;
    for (const NearSymmetry& k : out)
      repeat = repeat || (rotation_cos(f.R, k.R) >= cos_tol && (f.t - k.t).norm() <= 2 * tol);
    if (!repeat) out.push_back(f);
  }
  return out;
}

}  // namespace tribors
