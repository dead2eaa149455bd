#include "tools/train/view_classes.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "core/wireframe/visibility.hpp"

namespace tribors::tools {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Eigen::Vector3d Direction(const ViewAngles& v) {
  const double az = v.azimuth_deg * kDeg, el = v.elevation_deg * kDeg;
  return {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
}

}  // namespace

double RelationalDistance(std::span<const float> a, std::span<const float> b) {
  double diff = 0, total = 0;
  const std::size_t n = std::min(a.size(), b.size());
  for (std::size_t i = 0; i < n; ++i) {
    diff += std::abs(a[i] - b[i]);
    total += std::max(a[i], b[i]);
  }
  return total > 0 ? diff / total : 0.0;
}

ViewClasses ComputeViewClasses(const Wireframe& model, const Camera& camera, const ViewRange& range,
                               const ViewClassOptions& o) {
  ViewClasses out;
  ViewRange fixed = range;
  fixed.roll_min_deg = fixed.roll_max_deg = 0;
  const double distance = 0.5 * (range.distance_min_m + range.distance_max_m);
  fixed.distance_min_m = fixed.distance_max_m = distance;
  const std::vector<Pose> poses = FibonacciViews(fixed, o.views);
  const std::size_t n = poses.size();
  const std::size_t num_edges = model.edges.size();

  // Structural descriptions.
  Visibility visibility(model);
  std::vector<VisiblePiece> pieces(visibility.MaxPieces());
  out.views.reserve(n);
  out.descriptions.assign(n, std::vector<float>(num_edges, 0.0f));
  for (std::size_t v = 0; v < n; ++v) {
    out.views.push_back(ViewOfPose(poses[v], range.centre, range.up));
    const int count = visibility.Compute(poses[v], camera, pieces);
    for (int i = 0; i < std::max(count, 0); ++i) {
      const VisiblePiece& p = pieces[i];
      if (p.kind == EdgeKind::kFlat) continue;
      out.descriptions[v][p.edge] += static_cast<float>((p.p1 - p.p0).norm());
    }
    for (float& len : out.descriptions[v])
      if (len < o.min_edge_px) len = 0.0f;
  }
  const double patch_sr = std::abs(
      (range.azimuth_max_deg - range.azimuth_min_deg) * kDeg *
      (std::sin(range.elevation_max_deg * kDeg) - std::sin(range.elevation_min_deg * kDeg)));
  out.spacing_deg = n > 0 ? std::sqrt(patch_sr / static_cast<double>(n)) / kDeg : 0.0;

  // Average-linkage agglomerative clustering on the full distance matrix (Lance-Williams).
  std::vector<float> dist(n * n, 0.0f);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j)
      dist[i * n + j] = dist[j * n + i] =
          static_cast<float>(RelationalDistance(out.descriptions[i], out.descriptions[j]));
  const std::vector<float> view_dist = dist;  // kept for the medoids
  std::vector<std::vector<int>> groups(n);
  for (std::size_t i = 0; i < n; ++i)
    groups[i] = {static_cast<int>(i)};
  std::vector<bool> active(n, true);
  auto merge = [&](std::size_t i, std::size_t j) {  // j into i
    const double ni = static_cast<double>(groups[i].size()),
                 nj = static_cast<double>(groups[j].size());
    for (std::size_t k = 0; k < n; ++k) {
      if (!active[k] || k == i || k == j) continue;
      const float d = static_cast<float>((ni * dist[k * n + i] + nj * dist[k * n + j]) / (ni + nj));
      dist[k * n + i] = dist[i * n + k] = d;
    }
    groups[i].insert(groups[i].end(), groups[j].begin(), groups[j].end());
    groups[j].clear();
    active[j] = false;
  };
  auto closest_pair = [&](bool only_small, std::size_t* bi, std::size_t* bj) {
    float best = std::numeric_limits<float>::infinity();
    for (std::size_t i = 0; i < n; ++i) {
      if (!active[i]) continue;
      if (only_small && static_cast<int>(groups[i].size()) >= o.min_members) continue;
      for (std::size_t j = 0; j < n; ++j) {
        if (j == i || !active[j] || (!only_small && j < i)) continue;
        if (dist[i * n + j] < best) {
          best = dist[i * n + j];
          *bi = i;
          *bj = j;
        }
      }
    }
    return best;
  };
  for (;;) {
    std::size_t i = 0, j = 0;
    if (!(closest_pair(false, &i, &j) <= o.merge_distance)) break;
    merge(i, j);
  }
  for (;;) {  // small groups join their nearest group
    std::size_t i = 0, j = 0;
    if (!std::isfinite(closest_pair(true, &i, &j))) break;
    merge(j, i);
  }

  for (std::size_t g = 0; g < n; ++g) {
    if (!active[g]) continue;
    ViewClass c;
    c.members = groups[g];
    std::sort(c.members.begin(), c.members.end());
    double best = std::numeric_limits<double>::infinity();
    for (int a : c.members) {
      double s = 0;
      for (int b : c.members)
        s += view_dist[static_cast<std::size_t>(a) * n + b];
      if (s < best) {
        best = s;
        c.centre = a;
      }
    }
    c.prior = static_cast<double>(c.members.size()) / static_cast<double>(n);
    const Eigen::Vector3d dc = Direction(out.views[c.centre]);
    double sq = 0;
    for (int m : c.members) {
      const double ang = std::acos(std::clamp(dc.dot(Direction(out.views[m])), -1.0, 1.0));
      sq += ang * ang;
    }
    c.spread_deg = std::sqrt(sq / static_cast<double>(c.members.size())) / kDeg;
    out.classes.push_back(std::move(c));
  }
  std::stable_sort(out.classes.begin(), out.classes.end(),
                   [](const ViewClass& a, const ViewClass& b) {
                     if (a.members.size() != b.members.size())
                       return a.members.size() > b.members.size();
                     return a.members.front() < b.members.front();
                   });
  return out;
}

}  // namespace tribors::tools
