#include "tools/eval/line_recall.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <sstream>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"
#include "core/wireframe/visibility.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/common/grey_at.hpp"

namespace tribors::tools {

namespace {

struct Line2 {
  Eigen::Vector2d a, b;
  Eigen::Vector2d dir;  // unit
  double length;
};

Line2 MakeLine(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  Line2 l{a, b, Eigen::Vector2d(1, 0), (b - a).norm()};
  if (l.length > 0) l.dir = (b - a) / l.length;
  return l;
}

/// True when the image steps by at least min_step_grey across the line through `q` (normal `n`)
/// at some offset within max_distance_px.
bool StepsAcross(const ImageView& img, const Eigen::Vector2d& q, const Eigen::Vector2d& n,
                 const LineMatchParams& p) {
  for (double s = -p.max_distance_px; s <= p.max_distance_px + 1e-9; s += 0.5) {
    double plus = 0, minus = 0;
    for (int k = 1; k <= 3; ++k) {
      plus += GreyAt(img, q + n * (s + k));
      minus += GreyAt(img, q + n * (s - k));
    }
    if (std::fabs(plus - minus) / 3.0 >= p.min_step_grey) return true;
  }
  return false;
}

struct Matched {
  double length = 0;            // [px] of `from` near one of `to`
  double stepless = 0;          // [px] of `from` without an image step (audit only)
  double stepless_matched = 0;  // [px] of that near one of `to`
};

/// Length of `from` lying within the distance and angle of one of `to`, sampled; with `image`,
/// also the stepless length.
Matched MatchedLength(const Line2& from, const std::vector<Line2>& to, const LineMatchParams& p,
                      double cos_tol, const ImageView* image) {
  const int n = std::max(1, static_cast<int>(std::lround(from.length / p.sample_step_px)));
  const double piece = from.length / n;
  const Eigen::Vector2d normal(-from.dir.y(), from.dir.x());
  Matched m;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d q = from.a + from.dir * ((i + 0.5) * piece);
    bool hit = false;
    for (const Line2& t : to) {
      if (t.length <= 0) continue;
      if (std::fabs(from.dir.dot(t.dir)) < cos_tol) continue;
      if (PointSegmentDistance(q, t.a, t.b) <= p.max_distance_px) {
        hit = true;
        break;
      }
    }
    if (hit) m.length += piece;
    if (image != nullptr && !StepsAcross(*image, q, normal, p)) {
      m.stepless += piece;
      if (hit) m.stepless_matched += piece;
    }
  }
  return m;
}

Pose ReadPose(const std::string& path) {
  if (const std::string why = NotARegularFile(path); !why.empty())
    throw InputError(Where(path, 0, why));
  std::ifstream in(path);
  if (!in) throw InputError(Where(path, 0, "cannot open pose file"));
  Eigen::Matrix4d m;
  std::string line;
  int row = 0, line_no = 0;
  while (row < 4 && std::getline(in, line)) {
    ++line_no;
    std::istringstream ls(line);
    double v[4];
    int k = 0;
    while (k < 4 && ls >> v[k])
      ++k;
    if (k == 0) continue;  // blank line
    if (k != 4) throw InputError(Where(path, line_no, "expected 4 numbers of a 4x4 matrix row"));
    for (int c = 0; c < 4; ++c)
      m(row, c) = v[c];
    ++row;
  }
  if (row != 4) throw InputError(Where(path, line_no, "expected a 4x4 matrix (4 rows)"));
  Pose pose;
  pose.R = m.topLeftCorner<3, 3>();
  pose.t = m.topRightCorner<3, 1>();
  if (std::fabs(pose.R.determinant() - 1.0) > 1e-3 ||
      (pose.R.transpose() * pose.R - Eigen::Matrix3d::Identity()).norm() > 1e-3)
    throw InputError(Where(path, 1, "the 3x3 block is not a rotation"));
  return pose;
}

/// Clips segment ab to the rectangle [x0, x1] x [y0, y1] (Liang-Barsky). False when outside.
bool ClipToRect(Eigen::Vector2d* a, Eigen::Vector2d* b, double x0, double y0, double x1,
                double y1) {
  double t0 = 0, t1 = 1;
  const Eigen::Vector2d d = *b - *a;
  const double p[4] = {-d.x(), d.x(), -d.y(), d.y()};
  const double q[4] = {a->x() - x0, x1 - a->x(), a->y() - y0, y1 - a->y()};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0) {
      if (q[i] < 0) return false;
      continue;
    }
    const double r = q[i] / p[i];
    if (p[i] < 0) {
      t0 = std::max(t0, r);
    } else {
      t1 = std::min(t1, r);
    }
    if (t0 > t1) return false;
  }
  const Eigen::Vector2d a0 = *a;
  *a = a0 + t0 * d;
  *b = a0 + t1 * d;
  return true;
}

}  // namespace

double PointSegmentDistance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                            const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double l2 = ab.squaredNorm();
  if (l2 <= 0) return (p - a).norm();
  const double t = std::clamp((p - a).dot(ab) / l2, 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

LineScore ScoreLines(std::span<const GtEdge> gt, std::span<const Segment> detected,
                     const LineMatchParams& params, const ImageView* image) {
  if (image != nullptr && image->empty()) image = nullptr;
  const double cos_tol = std::cos(params.max_angle_deg * std::numbers::pi / 180.0);
  std::vector<Line2> gt_lines, det_lines;
  gt_lines.reserve(gt.size());
  det_lines.reserve(detected.size());
  for (const GtEdge& e : gt)
    gt_lines.push_back(MakeLine(e.a, e.b));
  for (const Segment& s : detected)
    det_lines.push_back(MakeLine(Eigen::Vector2d(s.x1, s.y1), Eigen::Vector2d(s.x2, s.y2)));
  LineScore score;
  for (const Line2& g : gt_lines) {
    if (g.length < params.min_gt_length_px) continue;
    score.gt_length_px += g.length;
    const Matched m = MatchedLength(g, det_lines, params, cos_tol, image);
    score.gt_matched_px += m.length;
    score.gt_stepless_px += m.stepless;
    score.gt_stepless_matched_px += m.stepless_matched;
  }
  for (const Line2& d : det_lines) {
    if (d.length <= 0) continue;
    score.detected_length_px += d.length;
    score.detected_matched_px += MatchedLength(d, gt_lines, params, cos_tol, nullptr).length;
  }
  return score;
}

Camera CastleSimuCamera() {
  return Camera(640, 480, 700, 700, 320, 240);
}

std::vector<GtImage> CastleSimuGroundTruth(const std::string& visp_root) {
  const std::string dir = visp_root + "/mbt-depth/Castle-simu";
  const Wireframe model = LoadCad(dir + "/Models/chateau.cao");
  Visibility visibility(model);
  const Camera camera = CastleSimuCamera();
  std::vector<VisiblePiece> pieces(visibility.MaxPieces());
  std::vector<GtImage> out;
  for (int i = 1; i <= 40; ++i) {
    char name[64];
    std::snprintf(name, sizeof(name), "/Images/Image_%04d.pgm", i);
    GtImage img;
    img.image_path = dir + name;
    std::snprintf(name, sizeof(name), "/CameraPose/Camera_%03d.txt", i);
    // The files hold camera-from-model (ViSP's cMo): projecting the model with the matrix as
    // given lands on the rendered part, its inverse does not (checked by
    // tests/tools/eval/line_recall_test.cpp).
    const Pose camera_from_model = ReadPose(dir + name);
    img.camera_from_model = camera_from_model;
    const int n = visibility.Compute(camera_from_model, camera, pieces, 0.5);
    if (n < 0) throw InputError(Where(dir + name, 0, "too many visible pieces"));
    for (int k = 0; k < n; ++k) {
      const VisiblePiece& p = pieces[static_cast<std::size_t>(k)];
      if (p.kind == EdgeKind::kFlat) continue;
      Eigen::Vector2d a = p.p0, b = p.p1;
      if (!ClipToRect(&a, &b, -0.5, -0.5, camera.width() - 0.5, camera.height() - 0.5)) continue;
      img.edges.push_back({a, b});
    }
    out.push_back(std::move(img));
  }
  return out;
}

}  // namespace tribors::tools
