#include "core/wireframe/visibility.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace tribors {
namespace {

/// Parameter gaps and pieces shorter than this (in units of the edge length) are merged away.
constexpr double kMinParam = 1e-9;
/// A face is seen edge-on when the sine of its angle to the viewing plane is below this.
constexpr double kEdgeOnSin = 1e-9;
/// Each triangle's viewing cone is widened by this angle [rad], so that an edge running exactly
/// behind a diagonal between two triangles, or behind a crease between two faces, is hidden by
/// their union instead of slipping through the crack.
constexpr double kConeSlack = 1e-9;

/// Restricts [s0, s1] to where f(s) = f0 + s (f1 - f0) >= 0 (`strict`: > 0 where f is constant).
/// Returns false when nothing is left.
inline bool ClipLinear(double f0, double f1, bool strict, double* s0, double* s1) {
  const double df = f1 - f0;
  if (df == 0.0) return strict ? f0 > 0.0 : f0 >= 0.0;
  const double root = -f0 / df;
  if (df > 0.0) {
    *s0 = std::max(*s0, root);
  } else {
    *s1 = std::min(*s1, root);
  }
  return *s0 <= *s1;
}

/// Unit direction from edge (a, b) into face f, perpendicular to the edge in the face plane;
/// zero when the edge is not a side of the face.
Eigen::Vector3d InwardDirection(const Wireframe& model, std::int32_t f, std::uint32_t a,
                                std::uint32_t b) {
  const WireFace& face = model.faces[static_cast<std::size_t>(f)];
  const Eigen::Vector3d A = model.vertices[a], B = model.vertices[b];
  const Eigen::Vector3d edge = B - A;
  Eigen::Vector3d inward = Eigen::Vector3d::Zero();
  if (face.triangles.empty()) {
    // Counter-clockwise around the Newell normal, the interior is left of each directed side.
    const Eigen::Vector3d n = model.FaceNormal(static_cast<std::size_t>(f));
    const std::size_t k = face.vertices.size();
    for (std::size_t i = 0; i < k; ++i) {
      const std::uint32_t p = face.vertices[i], q = face.vertices[(i + 1) % k];
      if (p == a && q == b) {
        inward = n.cross(edge);
        break;
      }
      if (p == b && q == a) {
        inward = -n.cross(edge);
        break;
      }
    }
  } else {
    for (const auto& t : face.triangles) {
      for (int k = 0; k < 3; ++k) {
        const std::uint32_t p = t[k], q = t[(k + 1) % 3], c = t[(k + 2) % 3];
        if ((p == a && q == b) || (p == b && q == a)) {
          const Eigen::Vector3d d = model.vertices[c] - A;
          inward = d - edge * (d.dot(edge) / edge.squaredNorm());
          break;
        }
      }
      if (!inward.isZero()) break;
    }
  }
  const double len = inward.norm();
  return len > 0 ? Eigen::Vector3d(inward / len) : Eigen::Vector3d::Zero();
}

/// Relative to the model diameter: how far outside a face's plane a vertex may lie and the model
/// still counts as convex (planarity of real CAD faces is not exact).
constexpr double kConvexTolRel = 1e-6;

/// True when the triangles form a closed mesh (every triangle side shared by exactly two
/// triangles) and every vertex lies on the inner side of every face's plane. Fills the outward
/// normal and one vertex of each face.
bool IsConvex(const Wireframe& model, std::vector<Eigen::Vector3d>* normals,
              std::vector<std::uint32_t>* face_vertex) {
  const std::size_t nf = model.faces.size(), nv = model.vertices.size();
  if (nf < 4 || nv < 4 || model.triangles.empty()) return false;
  for (const auto& e : model.edges) {
    if (e.face0 < 0 || e.face1 < 0 || e.face0 == e.face1 || e.extra_faces > 0 ||
        static_cast<std::size_t>(e.face0) >= nf || static_cast<std::size_t>(e.face1) >= nf)
      return false;
  }
  // Closed: each undirected triangle side appears exactly twice.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> sides;
  sides.reserve(3 * model.triangles.size());
  for (const auto& t : model.triangles) {
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t.v[k], b = t.v[(k + 1) % 3];
      sides.emplace_back(std::min(a, b), std::max(a, b));
    }
  }
  std::sort(sides.begin(), sides.end());
  for (std::size_t i = 0; i < sides.size(); i += 2) {
    if (i + 1 >= sides.size() || sides[i] != sides[i + 1] ||
        (i + 2 < sides.size() && sides[i + 2] == sides[i]))
      return false;
  }
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& v : model.vertices)
    centroid += v;
  centroid /= static_cast<double>(nv);
  const double tol = kConvexTolRel * model.Diameter();
  normals->assign(nf, Eigen::Vector3d::Zero());
  face_vertex->assign(nf, 0);
  std::vector<std::uint8_t> has_triangle(nf, 0);
  for (const auto& t : model.triangles) {
    if (t.face >= nf) return false;
    if (!has_triangle[t.face]) (*face_vertex)[t.face] = t.v[0];
    has_triangle[t.face] = 1;
  }
  for (std::size_t f = 0; f < nf; ++f) {
    if (!has_triangle[f]) return false;
    Eigen::Vector3d n = model.FaceNormal(f);
    if (n.isZero()) return false;
    const Eigen::Vector3d& p = model.vertices[(*face_vertex)[f]];
    const double c = n.dot(centroid - p);
    if (std::abs(c) <= tol) return false;  // a face through the centroid: flat model
    if (c > 0) n = -n;
    for (const auto& v : model.vertices) {
      if (n.dot(v - p) > tol) return false;
    }
    (*normals)[f] = n;
  }
  return true;
}

}  // namespace

Visibility::Visibility(const Wireframe& model, double depth_tolerance_m, bool convex_shortcut)
    : vertices_(model.vertices) {
  const double diameter = model.Diameter();
  depth_tol_m_ = depth_tolerance_m >= 0 ? depth_tolerance_m : kDepthToleranceRel * diameter;

  tris_.reserve(model.triangles.size());
  std::vector<std::size_t> face_tris(model.faces.size(), 0);
  for (const auto& t : model.triangles) {
    tris_.push_back({t.v, static_cast<std::int32_t>(t.face)});
    if (t.face < face_tris.size()) ++face_tris[t.face];
  }
  // Visible pieces of one edge: at most one more than the intervals hidden by the other faces.
  // A face hides at most one interval per triangle, and at most sides/2 + 1 intervals in all
  // (each interval ends where the edge crosses the face outline).
  std::vector<std::size_t> face_bound(model.faces.size(), 0);
  std::size_t all_faces = 0;
  for (std::size_t f = 0; f < model.faces.size(); ++f) {
    const WireFace& face = model.faces[f];
    std::size_t bound = face_tris[f];
    if (face.triangles.empty()) bound = std::min(bound, face.vertices.size() / 2 + 1);
    face_bound[f] = bound;
    all_faces += bound;
  }

  const double cos_flat = std::cos(kFlatAngleDeg * std::numbers::pi / 180.0);
  edges_.reserve(model.edges.size());
  max_pieces_ = 0;
  for (const auto& e : model.edges) {
    EdgeData d;
    d.a = e.a;
    d.b = e.b;
    d.face0 = e.face0;
    d.face1 = e.face1;
    const auto valid = [&](std::int32_t f) {
      return f >= 0 && static_cast<std::size_t>(f) < model.faces.size();
    };
    if (!valid(d.face0)) std::swap(d.face0, d.face1);
    if (!valid(d.face0)) d.face0 = kNoFace;
    if (!valid(d.face1) || d.face1 == d.face0) d.face1 = kNoFace;
    std::size_t bound = all_faces;
    if (d.face0 != kNoFace) {
      ++d.num_faces;
      d.inward0 = InwardDirection(model, d.face0, d.a, d.b);
      bound -= face_bound[static_cast<std::size_t>(d.face0)];
    }
    if (d.face1 != kNoFace) {
      ++d.num_faces;
      d.inward1 = InwardDirection(model, d.face1, d.a, d.b);
      bound -= face_bound[static_cast<std::size_t>(d.face1)];
    }
    d.flat = d.num_faces == 2 && d.inward0.dot(d.inward1) < -cos_flat;
    edges_.push_back(d);
    max_pieces_ += bound + 1;
  }

  convex_ = convex_shortcut && IsConvex(model, &face_normals_, &face_vertices_);
  face_front_.resize(model.faces.size());
  cam_vertices_.resize(vertices_.size());
  tri_scratch_.resize(tris_.size());
  intervals_.resize(tris_.size());
}

std::size_t Visibility::MaxPieces() const {
  return max_pieces_;
}

EdgeKind Visibility::Classify(const EdgeData& e, const Eigen::Matrix3d& R, const Eigen::Vector3d& A,
                              const Eigen::Vector3d& B) const {
  if (e.num_faces == 0) return EdgeKind::kWire;
  if (e.num_faces == 1) return EdgeKind::kSilhouette;
  if (e.flat) return EdgeKind::kFlat;
  // The plane through the camera centre and the edge: each face lies on one side of it in the
  // image. A face seen exactly edge-on covers no image area, so the edge is an outline.
  const Eigen::Vector3d m = A.cross(B);
  const double tol = kEdgeOnSin * m.norm();
  const double side0 = m.dot(R * e.inward0);
  const double side1 = m.dot(R * e.inward1);
  if (std::abs(side0) <= tol || std::abs(side1) <= tol) return EdgeKind::kSilhouette;
  return (side0 > 0) == (side1 > 0) ? EdgeKind::kSilhouette : EdgeKind::kCrease;
}

int Visibility::Compute(const Pose& camera_from_model, const Camera& camera,
                        std::span<VisiblePiece> out, double min_length_px, double near_m) {
  const double near = std::max(near_m, 1e-9);
  const Eigen::Matrix3d& R = camera_from_model.R;
  for (std::size_t i = 0; i < vertices_.size(); ++i) {
    cam_vertices_[i] = R * vertices_[i] + camera_from_model.t;
  }
  if (convex_) {
    int written = 0;
    if (ComputeConvex(R, camera, out, min_length_px, near, &written)) return written;
  }

  for (std::size_t t = 0; t < tris_.size(); ++t) {
    TriScratch& s = tri_scratch_[t];
    const Eigen::Vector3d& V0 = cam_vertices_[tris_[t].v[0]];
    const Eigen::Vector3d& V1 = cam_vertices_[tris_[t].v[1]];
    const Eigen::Vector3d& V2 = cam_vertices_[tris_[t].v[2]];
    Eigen::Vector3d n = (V1 - V0).cross(V2 - V0);
    const double len = n.norm();
    double h = len > 0 ? n.dot(V0) / len : 0.0;
    const double reach = std::max({V0.norm(), V1.norm(), V2.norm()});
    s.valid = len > 0 && std::abs(h) > 1e-12 * reach;
    if (!s.valid) continue;
    // Orient everything so that the camera centre is on the negative side of the plane and the
    // cone through the triangle is where all three side planes are non-negative.
    const double sign = h > 0 ? 1.0 : -1.0;
    s.normal = n * (sign / len);
    s.offset = h * sign;
    s.cone[0] = V0.cross(V1) * sign;
    s.cone[1] = V1.cross(V2) * sign;
    s.cone[2] = V2.cross(V0) * sign;
    for (auto& c : s.cone)
      c.normalize();
    s.zmin = std::min({V0.z(), V1.z(), V2.z()});
    s.boxed = s.zmin > near;
    if (s.boxed) {
      const double x0 = V0.x() / V0.z(), y0 = V0.y() / V0.z();
      const double x1 = V1.x() / V1.z(), y1 = V1.y() / V1.z();
      const double x2 = V2.x() / V2.z(), y2 = V2.y() / V2.z();
      s.box[0] = std::min({x0, x1, x2});
      s.box[1] = std::min({y0, y1, y2});
      s.box[2] = std::max({x0, x1, x2});
      s.box[3] = std::max({y0, y1, y2});
    }
  }

  std::size_t count = 0;
  const std::size_t capacity = out.size();
  for (std::size_t ei = 0; ei < edges_.size(); ++ei) {
    const EdgeData& e = edges_[ei];
    const Eigen::Vector3d& A = cam_vertices_[e.a];
    const Eigen::Vector3d& B = cam_vertices_[e.b];
    double lo = 0.0, hi = 1.0;
    if (!ClipLinear(A.z() - near, B.z() - near, false, &lo, &hi)) continue;
    if (hi - lo < kMinParam) continue;
    const Eigen::Vector3d D = B - A;
    const Eigen::Vector3d P0 = A + lo * D, P1 = A + hi * D;
    const double ex0 = P0.x() / P0.z(), ey0 = P0.y() / P0.z();
    const double ex1 = P1.x() / P1.z(), ey1 = P1.y() / P1.z();
    const double box[4] = {std::min(ex0, ex1), std::min(ey0, ey1), std::max(ex0, ex1),
                           std::max(ey0, ey1)};
    const double zmax = std::max(P0.z(), P1.z());
    const double slack = kConeSlack * std::max(A.norm(), B.norm());

    std::size_t k = 0;
    for (std::size_t t = 0; t < tris_.size(); ++t) {
      const std::int32_t face = tris_[t].face;
      if (face == e.face0 || face == e.face1) continue;
      const TriScratch& s = tri_scratch_[t];
      if (!s.valid || s.zmin >= zmax) continue;
      if (s.boxed &&
          (s.box[0] > box[2] || s.box[2] < box[0] || s.box[1] > box[3] || s.box[3] < box[1])) {
        continue;
      }
      double s0 = lo, s1 = hi;
      bool hit = true;
      for (int c = 0; c < 3 && hit; ++c) {
        hit = ClipLinear(s.cone[c].dot(A) + slack, s.cone[c].dot(B) + slack, true, &s0, &s1);
      }
      if (!hit) continue;
      const double g0 = s.normal.dot(A) - s.offset - depth_tol_m_;
      const double g1 = s.normal.dot(B) - s.offset - depth_tol_m_;
      if (!ClipLinear(g0, g1, true, &s0, &s1) || s1 - s0 < kMinParam) continue;
      intervals_[k++] = {s0, s1};
    }
    std::sort(
        intervals_.begin(), intervals_.begin() + static_cast<std::ptrdiff_t>(k),
        [](const std::array<double, 2>& x, const std::array<double, 2>& y) { return x[0] < y[0]; });

    bool classified = false;
    EdgeKind kind = EdgeKind::kWire;
    auto emit = [&](double s0, double s1) {
      if (s1 - s0 < kMinParam) return true;
      const Eigen::Vector2d p0 = camera.Project(A + s0 * D);
      const Eigen::Vector2d p1 = camera.Project(A + s1 * D);
      if (!((p1 - p0).norm() >= min_length_px)) return true;
      if (count >= capacity) return false;
      if (!classified) {
        kind = Classify(e, R, A, B);
        classified = true;
      }
      VisiblePiece& piece = out[count++];
      piece.edge = static_cast<std::uint32_t>(ei);
      piece.s0 = s0;
      piece.s1 = s1;
      piece.p0 = p0;
      piece.p1 = p1;
      piece.kind = kind;
      piece.coincident = false;
      return true;
    };
    double cursor = lo;
    for (std::size_t i = 0; i < k && cursor < hi; ++i) {
      const auto& iv = intervals_[i];
      if (iv[0] > cursor + kMinParam && !emit(cursor, std::min(iv[0], hi))) return -1;
      cursor = std::max(cursor, iv[1]);
    }
    if (hi > cursor + kMinParam && !emit(cursor, hi)) return -1;
  }
  return static_cast<int>(count);
}

bool Visibility::ComputeConvex(const Eigen::Matrix3d& R, const Camera& camera,
                               std::span<VisiblePiece> out, double min_length_px, double near,
                               int* count) {
  for (const auto& v : cam_vertices_) {
    if (!(v.z() > near)) return false;
  }
  bool any_front = false;
  for (std::size_t f = 0; f < face_normals_.size(); ++f) {
    // The camera centre (the origin) lies outside the face's plane.
    face_front_[f] = (R * face_normals_[f]).dot(cam_vertices_[face_vertices_[f]]) < 0;
    any_front = any_front || face_front_[f];
  }
  if (!any_front) return false;  // the camera is inside the model
  std::size_t n = 0;
  for (std::size_t ei = 0; ei < edges_.size(); ++ei) {
    const EdgeData& e = edges_[ei];
    if (!face_front_[static_cast<std::size_t>(e.face0)] &&
        !face_front_[static_cast<std::size_t>(e.face1)])
      continue;
    const Eigen::Vector3d& A = cam_vertices_[e.a];
    const Eigen::Vector3d& B = cam_vertices_[e.b];
    // As the general method computes the end points (A + 1 (B - A) can differ from B in the last
    // bit), so that both give the same pieces to the bit.
    const Eigen::Vector3d D = B - A;
    const Eigen::Vector2d p0 = camera.Project(A + 0.0 * D);
    const Eigen::Vector2d p1 = camera.Project(A + 1.0 * D);
    if (!((p1 - p0).norm() >= min_length_px)) continue;
    if (n >= out.size()) {
      *count = -1;
      return true;
    }
    VisiblePiece& piece = out[n++];
    piece.edge = static_cast<std::uint32_t>(ei);
    piece.s0 = 0;
    piece.s1 = 1;
    piece.p0 = p0;
    piece.p1 = p1;
    piece.kind = Classify(e, R, A, B);
    piece.coincident = false;
  }
  *count = static_cast<int>(n);
  return true;
}

void MarkCoincident(std::span<VisiblePiece> pieces, double max_distance_px, double max_angle_deg) {
  const double sin_max = std::sin(max_angle_deg * std::numbers::pi / 180.0);
  for (VisiblePiece& p : pieces)
    p.coincident = false;
  for (std::size_t i = 0; i < pieces.size(); ++i) {
    VisiblePiece& p = pieces[i];
    if (p.kind == EdgeKind::kFlat) continue;
    const Eigen::Vector2d pd = p.p1 - p.p0;
    const double plen = pd.norm();
    if (!(plen > 0)) continue;
    for (std::size_t j = 0; j < pieces.size() && !p.coincident; ++j) {
      const VisiblePiece& q = pieces[j];
      if (j == i || q.edge == p.edge || q.kind == EdgeKind::kFlat || q.coincident) continue;
      const Eigen::Vector2d qd = q.p1 - q.p0;
      const double qlen = qd.norm();
      // The longer piece stays; equal lengths: the lower index stays.
      if (qlen < plen || (qlen == plen && j > i)) continue;
      const Eigen::Vector2d u = qd / qlen;
      if (std::abs(u.x() * pd.y() - u.y() * pd.x()) > sin_max * plen) continue;
      const Eigen::Vector2d a = p.p0 - q.p0, b = p.p1 - q.p0;
      if (std::abs(u.x() * a.y() - u.y() * a.x()) > max_distance_px ||
          std::abs(u.x() * b.y() - u.y() * b.x()) > max_distance_px)
        continue;
      const double t0 = u.dot(a), t1 = u.dot(b);
      const double overlap = std::min(std::max(t0, t1), qlen) - std::max(std::min(t0, t1), 0.0);
      p.coincident = overlap >= 0.5 * plen;
    }
  }
}

}  // namespace tribors
