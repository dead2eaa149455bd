#include "core/wireframe/wireframe.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <functional>
#include <numbers>
#include <set>

namespace tribors {
namespace {

constexpr double kTol = 1e-12;

Wireframe UnitCubeFaces() {
  Wireframe w;
  w.name = "cube";
  for (int i = 0; i < 8; ++i)
    w.vertices.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  const std::vector<std::vector<std::uint32_t>> faces = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                                         {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : faces)
    w.faces.push_back({f, "", {}});
  return w;
}

double TriangleArea(const Wireframe& w, const WireTriangle& t) {
  const auto& a = w.vertices[t.v[0]];
  return 0.5 * (w.vertices[t.v[1]] - a).cross(w.vertices[t.v[2]] - a).norm();
}

// Even-odd point-in-polygon test in the 2D plane z = const (first two coordinates).
bool InsidePolygon2d(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
  bool in = false;
  for (std::size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    if ((poly[i].y() > p.y()) != (poly[j].y() > p.y()) &&
        p.x() < (poly[j].x() - poly[i].x()) * (p.y() - poly[i].y()) / (poly[j].y() - poly[i].y()) +
                    poly[i].x()) {
      in = !in;
    }
  }
  return in;
}

TEST(WireframeTest, CubeFromFacesGetsTwelveEdgesWithTwoFacesEach) {
  Wireframe w = UnitCubeFaces();
  std::string error;
  ASSERT_TRUE(w.Finalize(&error)) << error;
  EXPECT_EQ(w.edges.size(), 12u);
  EXPECT_EQ(w.triangles.size(), 12u);
  std::vector<int> per_face(6, 0);
  for (const auto& t : w.triangles)
    ++per_face[t.face];
  for (int n : per_face)
    EXPECT_EQ(n, 2);
  for (const auto& e : w.edges) {
    EXPECT_NE(e.face0, kNoFace);
    EXPECT_NE(e.face1, kNoFace);
    EXPECT_NE(e.face0, e.face1);
    EXPECT_EQ(e.extra_faces, 0u);
    EXPECT_NEAR((w.vertices[e.a] - w.vertices[e.b]).norm(), 1.0, kTol);
  }
  double area = 0;
  for (const auto& t : w.triangles)
    area += TriangleArea(w, t);
  EXPECT_NEAR(area, 6.0, kTol);
  EXPECT_NEAR(w.Diameter(), std::sqrt(3.0), kTol);
  EXPECT_TRUE(w.BoundsMin().isApprox(Eigen::Vector3d(0, 0, 0)));
  EXPECT_TRUE(w.BoundsMax().isApprox(Eigen::Vector3d(1, 1, 1)));
  // Face 0 = {0, 2, 3, 1} lies in z = 0 and winds clockwise seen from +z.
  EXPECT_TRUE(w.FaceNormal(0).isApprox(Eigen::Vector3d(0, 0, -1), kTol));
  // Idempotent.
  ASSERT_TRUE(w.Finalize(&error)) << error;
  EXPECT_EQ(w.edges.size(), 12u);
  EXPECT_EQ(w.triangles.size(), 12u);
}

TEST(WireframeTest, TriangulatesNonConvexLShapeInATiltedPlane) {
  // L of three unit squares: area 3, one reflex vertex at (1, 1).
  const std::vector<Eigen::Vector2d> l2 = {{0, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}};
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Vector3d offset(0.3, -1.2, 2.5);
  Wireframe w;
  for (const auto& p : l2)
    w.vertices.push_back(R * Eigen::Vector3d(p.x(), p.y(), 0) + offset);
  w.faces.push_back({{0, 1, 2, 3, 4, 5}, "L", {}});
  std::string error;
  ASSERT_TRUE(w.Finalize(&error)) << error;
  ASSERT_EQ(w.triangles.size(), 4u);
  double area = 0;
  for (const auto& t : w.triangles) {
    area += TriangleArea(w, t);
    EXPECT_EQ(t.face, 0u);
    // Each triangle lies inside the polygon (its centroid does, in the polygon's own plane) and
    // is wound like the face.
    const Eigen::Vector3d c = (w.vertices[t.v[0]] + w.vertices[t.v[1]] + w.vertices[t.v[2]]) / 3.0;
    const Eigen::Vector3d local = R.transpose() * (c - offset);
    EXPECT_TRUE(InsidePolygon2d(l2, local.head<2>()));
    const Eigen::Vector3d n =
        (w.vertices[t.v[1]] - w.vertices[t.v[0]]).cross(w.vertices[t.v[2]] - w.vertices[t.v[0]]);
    EXPECT_GT(n.dot(w.FaceNormal(0)), 0.0);
  }
  EXPECT_NEAR(area, 3.0, 1e-12);
  EXPECT_EQ(w.edges.size(), 6u);
  for (const auto& e : w.edges) {
    EXPECT_EQ(e.face0, 0);
    EXPECT_EQ(e.face1, kNoFace);
  }
}

TEST(WireframeTest, TriangulatesCombAndDropsCollinearVertices) {
  // A comb with three teeth (many reflex vertices), clockwise, with a collinear vertex at (3, 0).
  const std::vector<Eigen::Vector2d> comb = {{0, 0}, {0, 3}, {1, 3}, {1, 1}, {2, 1}, {2, 3}, {3, 3},
                                             {3, 1}, {4, 1}, {4, 3}, {5, 3}, {5, 0}, {3, 0}};
  std::vector<Eigen::Vector3d> pts;
  for (const auto& p : comb)
    pts.emplace_back(p.x(), p.y(), 0.5);
  std::vector<std::array<std::uint32_t, 3>> tris;
  ASSERT_TRUE(TriangulatePolygon(pts, &tris));
  // 12 non-collinear vertices -> 10 triangles; area = 5 x 1 base + 3 teeth x 2 = 11.
  EXPECT_EQ(tris.size(), 10u);
  double area = 0;
  for (const auto& t : tris) {
    const Eigen::Vector3d n = (pts[t[1]] - pts[t[0]]).cross(pts[t[2]] - pts[t[0]]);
    EXPECT_LT(n.z(), 0.0);  // wound like the (clockwise) polygon
    area += 0.5 * n.norm();
    const Eigen::Vector3d c = (pts[t[0]] + pts[t[1]] + pts[t[2]]) / 3.0;
    EXPECT_TRUE(InsidePolygon2d(comb, c.head<2>()));
  }
  EXPECT_NEAR(area, 11.0, 1e-12);
  std::vector<std::array<std::uint32_t, 3>> none;
  const std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  EXPECT_FALSE(TriangulatePolygon(line, &none));
}

TEST(WireframeTest, KeepsExplicitEdgesMergesDuplicatesAndLeavesWiresWithoutFaces) {
  Wireframe w = UnitCubeFaces();
  w.vertices.emplace_back(2, 2, 2);
  w.edges.push_back({0, 2, kNoFace, kNoFace, 0, ""});
  w.edges.push_back({2, 0, kNoFace, kNoFace, 0, "left"});  // duplicate, brings a name
  w.edges.push_back({7, 8, kNoFace, kNoFace, 0, "antenna"});
  std::string error;
  ASSERT_TRUE(w.Finalize(&error)) << error;
  ASSERT_EQ(w.edges.size(), 13u);
  EXPECT_EQ(w.edges[0].name, "left");
  EXPECT_NE(w.edges[0].face0, kNoFace);
  EXPECT_NE(w.edges[0].face1, kNoFace);
  EXPECT_EQ(w.edges[1].name, "antenna");
  EXPECT_EQ(w.edges[1].face0, kNoFace);
  EXPECT_EQ(w.edges[1].face1, kNoFace);
}

TEST(WireframeTest, NonManifoldEdgeCountsExtraFaces) {
  Wireframe w;
  w.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
  w.faces.push_back({{0, 1, 2}, "", {}});
  w.faces.push_back({{0, 1, 3}, "", {}});
  w.faces.push_back({{0, 1, 4}, "", {}});
  std::string error;
  ASSERT_TRUE(w.Finalize(&error)) << error;
  EXPECT_EQ(w.edges.size(), 7u);
  EXPECT_EQ(w.edges[0].face0, 0);
  EXPECT_EQ(w.edges[0].face1, 1);
  EXPECT_EQ(w.edges[0].extra_faces, 1u);
}

TEST(WireframeTest, TriangleSetFacesWithoutBoundaryEdges) {
  // A unit square made of two coplanar triangles (one face) next to a square bent by 10 degrees
  // (second face); the importer keeps only the outline as edges.
  Wireframe w;
  const double c = std::cos(10.0 * std::numbers::pi / 180.0),
               s = std::sin(10.0 * std::numbers::pi / 180.0);
  w.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {1 + c, 0, s}, {1 + c, 1, s}};
  w.faces.push_back({{}, "a", {{{0, 1, 2}}, {{0, 2, 3}}}});
  w.faces.push_back({{}, "b", {{{1, 4, 5}}, {{1, 5, 2}}}});
  w.add_boundary_edges = false;
  const std::vector<std::array<std::uint32_t, 2>> outline = {{0, 1}, {1, 4}, {4, 5},
                                                             {5, 2}, {2, 3}, {3, 0}};
  for (const auto& e : outline)
    w.edges.push_back({e[0], e[1], kNoFace, kNoFace, 0, ""});
  std::string error;
  ASSERT_TRUE(w.Finalize(&error)) << error;
  EXPECT_EQ(w.edges.size(), 6u);  // the bend (1, 2) and the diagonals are not added
  EXPECT_EQ(w.triangles.size(), 4u);
  EXPECT_EQ(w.faces[0].vertices.size(), 4u);
  EXPECT_EQ(w.edges[0].face0, 0);
  EXPECT_EQ(w.edges[1].face0, 1);
  EXPECT_EQ(w.edges[4].face0, 0);
  for (const auto& e : w.edges)
    EXPECT_EQ(e.face1, kNoFace);
  EXPECT_TRUE(w.FaceNormal(0).isApprox(Eigen::Vector3d(0, 0, 1), kTol));
  // With boundary edges added, the bend becomes an edge shared by both faces.
  w.add_boundary_edges = true;
  ASSERT_TRUE(w.Finalize(&error)) << error;
  ASSERT_EQ(w.edges.size(), 7u);
  EXPECT_EQ(std::min(w.edges[6].a, w.edges[6].b), 1u);
  EXPECT_EQ(std::max(w.edges[6].a, w.edges[6].b), 2u);
  EXPECT_EQ(w.edges[6].face0, 0);
  EXPECT_EQ(w.edges[6].face1, 1);
}

struct BadCase {
  const char* what;
  std::function<void(Wireframe&)> spoil;
  const char* expect;
};

TEST(WireframeTest, ValidationNamesTheCulprit) {
  const std::vector<BadCase> cases = {
      {"index", [](Wireframe& w) { w.faces[3].vertices[2] = 99; },
       "face 3: vertex index 99 out of range (8 vertices)"},
      {"repeat", [](Wireframe& w) { w.faces[1].vertices[2] = w.faces[1].vertices[0]; },
       "face 1: vertex 4 appears twice"},
      {"short", [](Wireframe& w) { w.faces[2].vertices.resize(2); },
       "face 2: 2 vertices, a face needs at least 3"},
      {"nan", [](Wireframe& w) { w.vertices[5].y() = std::nan(""); }, "vertex 5: not finite"},
      {"planar", [](Wireframe& w) { w.vertices[7].z() = 1.01; }, "face 1: not planar: vertex "},
      {"edge",
       [](Wireframe& w) {
         w.edges.push_back({3, 3, kNoFace, kNoFace, 0, ""});
       },
       "edge 0: both ends are vertex 3"},
      {"edge range",
       [](Wireframe& w) {
         w.edges.push_back({3, 12, kNoFace, kNoFace, 0, ""});
       },
       "edge 0: vertex index 12 out of range"},
      {"zero length",
       [](Wireframe& w) {
         w.vertices.push_back(w.vertices[2]);
         w.edges.push_back({2, 8, kNoFace, kNoFace, 0, ""});
       },
       "edge 0: zero length (vertices 2 and 8 coincide)"},
      {"degenerate",
       [](Wireframe& w) {
         w.vertices.emplace_back(3, 0, 0);
         w.faces.push_back({{0, 1, 8}, "", {}});
       },
       "face 6: degenerate (zero area)"},
  };
  for (const auto& c : cases) {
    Wireframe w = UnitCubeFaces();
    c.spoil(w);
    std::string error;
    EXPECT_FALSE(w.Finalize(&error)) << c.what;
    EXPECT_NE(error.find(c.expect), std::string::npos) << c.what << ": " << error;
  }
}

}  // namespace
}  // namespace tribors
