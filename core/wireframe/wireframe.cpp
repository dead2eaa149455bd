#include "core/wireframe/wireframe.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <unordered_map>

namespace tribors {
namespace {

std::uint64_t PairKey(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | b;
}

std::string Num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

double Cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

/// Twice the area vector of a polygon (Newell), computed relative to its first point.
Eigen::Vector3d NewellVector(std::span<const Eigen::Vector3d> p) {
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  if (p.size() < 3) return n;
  const Eigen::Vector3d o = p[0];
  for (std::size_t i = 1; i + 1 < p.size(); ++i)
    n += (p[i] - o).cross(p[i + 1] - o);
  return n;
}

/// Boundary sides of a face: the polygon loop, or the triangle sides used exactly once.
void BoundarySides(const WireFace& face, std::vector<std::array<std::uint32_t, 2>>* sides) {
  sides->clear();
  if (face.triangles.empty()) {
    const std::size_t n = face.vertices.size();
    for (std::size_t i = 0; i < n; ++i)
      sides->push_back({face.vertices[i], face.vertices[(i + 1) % n]});
    return;
  }
  std::unordered_map<std::uint64_t, int> uses;
  for (const auto& t : face.triangles) {
    for (int k = 0; k < 3; ++k)
      ++uses[PairKey(t[k], t[(k + 1) % 3])];
  }
  for (const auto& t : face.triangles) {
    for (int k = 0; k < 3; ++k) {
      if (uses[PairKey(t[k], t[(k + 1) % 3])] == 1) sides->push_back({t[k], t[(k + 1) % 3]});
    }
  }
}

}  // namespace

bool TriangulatePolygon(std::span<const Eigen::Vector3d> polygon,
                        std::vector<std::array<std::uint32_t, 3>>* out) {
  const std::size_t n = polygon.size();
  if (n < 3 || n > std::numeric_limits<std::uint32_t>::max()) return false;
  for (const auto& p : polygon) {
    if (!p.allFinite()) return false;
  }
  const Eigen::Vector3d normal = NewellVector(polygon);
  const double area2 = normal.norm();
  if (!(area2 > 0.0)) return false;
  // 2D frame (u, v, normal) is right-handed, so the polygon is counter-clockwise in it.
  const Eigen::Vector3d w = normal / area2;
  const Eigen::Vector3d u = w.unitOrthogonal();
  const Eigen::Vector3d v = w.cross(u);
  std::vector<Eigen::Vector2d> q(n);
  double extent = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d d = polygon[i] - polygon[0];
    q[i] = {d.dot(u), d.dot(v)};
    extent = std::max(extent, q[i].cwiseAbs().maxCoeff());
  }
  if (!(extent > 0.0)) return false;
  // Relative tolerances: sine of an angle, and squared distance for coincidence.
  constexpr double kSinEps = 1e-10;
  const double coincide2 = (1e-12 * extent) * (1e-12 * extent);

  std::vector<std::uint32_t> ring(n);
  for (std::size_t i = 0; i < n; ++i)
    ring[i] = static_cast<std::uint32_t>(i);

  auto turn = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c, double* scale) {
    const Eigen::Vector2d e1 = q[b] - q[a], e2 = q[c] - q[b];
    *scale = e1.norm() * e2.norm();
    return Cross2(e1, e2);
  };
  auto same = [&](std::uint32_t a, std::uint32_t b) {
    return (q[a] - q[b]).squaredNorm() <= coincide2;
  };
  // Closed-triangle containment with a relative tolerance.
  auto inside = [&](std::uint32_t p, std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    const double tol = kSinEps * extent * extent;
    return Cross2(q[b] - q[a], q[p] - q[a]) >= -tol && Cross2(q[c] - q[b], q[p] - q[b]) >= -tol &&
           Cross2(q[a] - q[c], q[p] - q[c]) >= -tol;
  };

  std::size_t start = 0;
  while (ring.size() > 3) {
    const std::size_t m = ring.size();
    bool progressed = false;
    std::size_t best = m;
    double best_turn = 0;
    for (std::size_t step = 0; step < m && !progressed; ++step) {
      const std::size_t i = (start + step) % m;
      const std::uint32_t a = ring[(i + m - 1) % m], b = ring[i], c = ring[(i + 1) % m];
      double scale = 0;
      const double t = turn(a, b, c, &scale);
      if (same(a, b) || same(b, c) || std::abs(t) <= kSinEps * scale) {
        // Collinear vertex or spike: no area, drop it without a triangle.
        ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(i));
        start = i % ring.size();
        progressed = true;
        break;
      }
      if (t <= 0) continue;  // reflex
      if (best == m || t / scale > best_turn) {
        best = i;
        best_turn = t / scale;
      }
      bool ear = true;
      for (std::size_t j = 0; j < m && ear; ++j) {
        const std::uint32_t p = ring[j];
        if (p == a || p == b || p == c || same(p, a) || same(p, b) || same(p, c)) continue;
        if (inside(p, a, b, c)) ear = false;
      }
      if (!ear) continue;
      out->push_back({a, b, c});
      ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(i));
      start = i % ring.size();
      progressed = true;
    }
    if (!progressed) {
      // No clean ear (self-crossing or numerically degenerate polygon): clip the most convex
      // vertex, or give up on what remains when nothing is convex.
      if (best == m) return !out->empty();
      const std::uint32_t a = ring[(best + m - 1) % m], b = ring[best], c = ring[(best + 1) % m];
      out->push_back({a, b, c});
      ring.erase(ring.begin() + static_cast<std::ptrdiff_t>(best));
      start = best % ring.size();
    }
  }
  double scale = 0;
  const double t = turn(ring[0], ring[1], ring[2], &scale);
  if (t > kSinEps * scale) out->push_back({ring[0], ring[1], ring[2]});
  return true;
}

Eigen::Vector3d Wireframe::FaceNormal(std::size_t f) const {
  if (f >= faces.size()) return Eigen::Vector3d::Zero();
  const WireFace& face = faces[f];
  const std::size_t nv = vertices.size();
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  if (!face.triangles.empty()) {
    for (const auto& t : face.triangles) {
      if (t[0] >= nv || t[1] >= nv || t[2] >= nv) return Eigen::Vector3d::Zero();
      n += (vertices[t[1]] - vertices[t[0]]).cross(vertices[t[2]] - vertices[t[0]]);
    }
  } else {
    const std::size_t k = face.vertices.size();
    if (k < 3) return n;
    for (const auto i : face.vertices) {
      if (i >= nv) return Eigen::Vector3d::Zero();
    }
    const Eigen::Vector3d o = vertices[face.vertices[0]];
    for (std::size_t i = 1; i + 1 < k; ++i) {
      n += (vertices[face.vertices[i]] - o).cross(vertices[face.vertices[i + 1]] - o);
    }
  }
  const double len = n.norm();
  return len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::Zero();
}

Eigen::Vector3d Wireframe::BoundsMin() const {
  if (vertices.empty()) return Eigen::Vector3d::Zero();
  Eigen::Vector3d m = vertices[0];
  for (const auto& v : vertices)
    m = m.cwiseMin(v);
  return m;
}

Eigen::Vector3d Wireframe::BoundsMax() const {
  if (vertices.empty()) return Eigen::Vector3d::Zero();
  Eigen::Vector3d m = vertices[0];
  for (const auto& v : vertices)
    m = m.cwiseMax(v);
  return m;
}

double Wireframe::Diameter() const {
  return (BoundsMax() - BoundsMin()).norm();
}

bool Wireframe::Finalize(std::string* error, double planarity_tol) {
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  triangles.clear();
  const std::size_t nv = vertices.size();
  if (nv > std::numeric_limits<std::uint32_t>::max()) return fail("too many vertices");
  if (faces.size() > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max())) {
    return fail("too many faces");
  }
  for (std::size_t i = 0; i < nv; ++i) {
    if (!vertices[i].allFinite()) return fail("vertex " + std::to_string(i) + ": not finite");
    // Metres by convention (the model format's bound): beyond it the diameter overflows and
    // every edge reads as of zero length.
    if (!(vertices[i].cwiseAbs().maxCoeff() <= 1e6))
      return fail("vertex " + std::to_string(i) + ": a coordinate beyond 1e6 (expected metres)");
  }
  if (!(planarity_tol >= 0)) return fail("planarity tolerance must be >= 0");
  const double diameter = Diameter();
  const double zero_length = 1e-12 * diameter;
  auto coincide = [&](std::uint32_t a, std::uint32_t b) {
    return (vertices[a] - vertices[b]).norm() <= zero_length;
  };

  // Edges: indices, length, duplicates.
  std::unordered_map<std::uint64_t, std::uint32_t> edge_index;
  std::vector<WireEdge> unique_edges;
  unique_edges.reserve(edges.size());
  for (std::size_t e = 0; e < edges.size(); ++e) {
    const WireEdge& edge = edges[e];
    const std::string where = "edge " + std::to_string(e) + ": ";
    if (edge.a >= nv || edge.b >= nv) {
      return fail(where + "vertex index " + std::to_string(std::max(edge.a, edge.b)) +
                  " out of range (" + std::to_string(nv) + " vertices)");
    }
    if (edge.a == edge.b) return fail(where + "both ends are vertex " + std::to_string(edge.a));
    if (coincide(edge.a, edge.b)) {
      return fail(where + "zero length (vertices " + std::to_string(edge.a) + " and " +
                  std::to_string(edge.b) + " coincide)");
    }
    const auto [it, inserted] = edge_index.emplace(PairKey(edge.a, edge.b),
                                                   static_cast<std::uint32_t>(unique_edges.size()));
    if (inserted) {
      unique_edges.push_back(edge);
    } else if (unique_edges[it->second].name.empty()) {
      unique_edges[it->second].name = edge.name;
    }
  }
  edges = std::move(unique_edges);

  // Faces: indices, repeats, area, planarity, triangulation.
  std::vector<std::uint32_t> seen(nv, std::numeric_limits<std::uint32_t>::max());
  std::vector<Eigen::Vector3d> points;
  std::vector<std::array<std::uint32_t, 3>> local;
  for (std::size_t f = 0; f < faces.size(); ++f) {
    WireFace& face = faces[f];
    const std::string where = "face " + std::to_string(f) + ": ";
    const auto mark = static_cast<std::uint32_t>(f);
    if (face.triangles.empty()) {
      if (face.vertices.size() < 3) {
        return fail(where + std::to_string(face.vertices.size()) +
                    " vertices, a face needs at least 3");
      }
      for (const auto i : face.vertices) {
        if (i >= nv) {
          return fail(where + "vertex index " + std::to_string(i) + " out of range (" +
                      std::to_string(nv) + " vertices)");
        }
        if (seen[i] == mark) return fail(where + "vertex " + std::to_string(i) + " appears twice");
        seen[i] = mark;
      }
      const std::size_t k = face.vertices.size();
      for (std::size_t i = 0; i < k; ++i) {
        const std::uint32_t a = face.vertices[i], b = face.vertices[(i + 1) % k];
        if (coincide(a, b)) {
          return fail(where + "side " + std::to_string(i) + " has zero length (vertices " +
                      std::to_string(a) + " and " + std::to_string(b) + " coincide)");
        }
      }
    } else {
      for (std::size_t t = 0; t < face.triangles.size(); ++t) {
        const auto& tri = face.triangles[t];
        for (const auto i : tri) {
          if (i >= nv) {
            return fail(where + "triangle " + std::to_string(t) + ": vertex index " +
                        std::to_string(i) + " out of range (" + std::to_string(nv) + " vertices)");
          }
        }
        if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) {
          return fail(where + "triangle " + std::to_string(t) + " repeats a vertex");
        }
      }
      if (face.vertices.empty()) {
        for (const auto& tri : face.triangles) {
          for (const auto i : tri) {
            if (seen[i] != mark) face.vertices.push_back(i);
            seen[i] = mark;
          }
        }
      } else {
        for (const auto i : face.vertices) {
          if (i >= nv) {
            return fail(where + "vertex index " + std::to_string(i) + " out of range (" +
                        std::to_string(nv) + " vertices)");
          }
        }
      }
    }
    // Area and planarity against the mean plane through the centroid.
    const Eigen::Vector3d normal = FaceNormal(f);
    if (normal.isZero()) return fail(where + "degenerate (zero area)");
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const auto i : face.vertices)
      centroid += vertices[i];
    centroid /= static_cast<double>(face.vertices.size());
    double worst = 0;
    std::uint32_t worst_vertex = 0;
    for (const auto i : face.vertices) {
      const double d = std::abs((vertices[i] - centroid).dot(normal));
      if (d > worst) {
        worst = d;
        worst_vertex = i;
      }
    }
    if (worst > planarity_tol) {
      return fail(where + "not planar: vertex " + std::to_string(worst_vertex) + " is " +
                  Num(worst) + " m from the face plane (tolerance " + Num(planarity_tol) + " m)");
    }
    if (face.triangles.empty()) {
      points.clear();
      for (const auto i : face.vertices)
        points.push_back(vertices[i]);
      local.clear();
      if (!TriangulatePolygon(points, &local) || local.empty()) {
        return fail(where + "degenerate (cannot be triangulated)");
      }
      for (const auto& t : local) {
        triangles.push_back(
            {{face.vertices[t[0]], face.vertices[t[1]], face.vertices[t[2]]}, mark});
      }
    } else {
      for (const auto& t : face.triangles)
        triangles.push_back({t, mark});
    }
  }

  // Boundary edges and adjacency.
  for (auto& edge : edges) {
    edge.face0 = edge.face1 = kNoFace;
    edge.extra_faces = 0;
  }
  std::vector<std::array<std::uint32_t, 2>> sides;
  for (std::size_t f = 0; f < faces.size(); ++f) {
    BoundarySides(faces[f], &sides);
    const auto fi = static_cast<std::int32_t>(f);
    for (const auto& s : sides) {
      auto it = edge_index.find(PairKey(s[0], s[1]));
      if (it == edge_index.end()) {
        if (!add_boundary_edges) continue;
        WireEdge edge;
        edge.a = s[0];
        edge.b = s[1];
        it =
            edge_index.emplace(PairKey(s[0], s[1]), static_cast<std::uint32_t>(edges.size())).first;
        edges.push_back(edge);
      }
      WireEdge& edge = edges[it->second];
      if (edge.face0 == fi || edge.face1 == fi) continue;
      if (edge.face0 == kNoFace) {
        edge.face0 = fi;
      } else if (edge.face1 == kNoFace) {
        edge.face1 = fi;
      } else {
        ++edge.extra_faces;
      }
    }
  }
  return true;
}

}  // namespace tribors
