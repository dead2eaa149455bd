#include "core/wireframe/visibility.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <vector>

namespace tribors {
namespace {

constexpr double kParamTol = 1e-6;  // required accuracy of visible parameter ranges

Camera TestCamera() {
  return Camera(640, 480, 500, 500, 320, 240);
}

std::vector<std::uint32_t> Polygon(std::initializer_list<std::uint32_t> v) {
  return v;
}

/// Axis-aligned box [lo, hi] with its six faces.
Wireframe Box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  Wireframe w;
  for (int i = 0; i < 8; ++i) {
    w.vertices.emplace_back((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(),
                            (i & 4) ? hi.z() : lo.z());
  }
  for (const auto& f : {Polygon({0, 2, 3, 1}), Polygon({4, 5, 7, 6}), Polygon({0, 1, 5, 4}),
                        Polygon({2, 6, 7, 3}), Polygon({0, 4, 6, 2}), Polygon({1, 3, 7, 5})}) {
    w.faces.push_back({f, "", {}});
  }
  std::string error;
  EXPECT_TRUE(w.Finalize(&error)) << error;
  return w;
}

/// The L of three unit squares in the x-z plane, {x in [0,2], z in [0,1]} u {x in [0,1],
/// z in [0,2]}, extruded over y in [0, 1]: arm A along x, arm B along z.
Wireframe LPrism() {
  const std::vector<Eigen::Vector2d> l = {{0, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}};
  Wireframe w;
  for (int y = 0; y < 2; ++y) {
    for (const auto& p : l)
      w.vertices.emplace_back(p.x(), y, p.y());
  }
  w.faces.push_back({{0, 1, 2, 3, 4, 5}, "bottom", {}});
  w.faces.push_back({{11, 10, 9, 8, 7, 6}, "top", {}});
  for (std::uint32_t i = 0; i < 6; ++i) {
    const std::uint32_t j = (i + 1) % 6;
    w.faces.push_back({{i, j, j + 6, i + 6}, "side", {}});
  }
  std::string error;
  EXPECT_TRUE(w.Finalize(&error)) << error;
  return w;
}

std::vector<VisiblePiece> VisibleOf(Visibility& vis, const Pose& pose, double min_length_px = 0.5,
                                    double near_m = 1e-3) {
  std::vector<VisiblePiece> out(vis.MaxPieces());
  const int n = vis.Compute(pose, TestCamera(), out, min_length_px, near_m);
  EXPECT_GE(n, 0);
  out.resize(static_cast<std::size_t>(std::max(n, 0)));
  return out;
}

const WireEdge* FindEdge(const Wireframe& w, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                         std::uint32_t* index) {
  for (std::size_t e = 0; e < w.edges.size(); ++e) {
    const auto& A = w.vertices[w.edges[e].a];
    const auto& B = w.vertices[w.edges[e].b];
    if ((A.isApprox(a) && B.isApprox(b)) || (A.isApprox(b) && B.isApprox(a))) {
      *index = static_cast<std::uint32_t>(e);
      return &w.edges[e];
    }
  }
  return nullptr;
}

TEST(VisibilityTest, CubeFromTheFrontShowsExactlyTheFourFrontEdges) {
  const Wireframe cube = Box({-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5});
  Visibility vis(cube);
  const Pose pose = Pose::LookAt({0, 0, -3}, {0, 0, 0}, {0, -1, 0});
  const auto pieces = VisibleOf(vis, pose);
  ASSERT_EQ(pieces.size(), 4u);
  for (const auto& p : pieces) {
    const auto& e = cube.edges[p.edge];
    EXPECT_DOUBLE_EQ(cube.vertices[e.a].z(), -0.5);
    EXPECT_DOUBLE_EQ(cube.vertices[e.b].z(), -0.5);
    EXPECT_NEAR(p.s0, 0.0, 1e-12);
    EXPECT_NEAR(p.s1, 1.0, 1e-12);
    EXPECT_EQ(p.kind, EdgeKind::kSilhouette);
    // Full length: 1 m at 2.5 m depth with f = 500 px.
    EXPECT_NEAR((p.p1 - p.p0).norm(), 200.0, 1e-9);
    const Eigen::Vector2d q0 = TestCamera().Project(pose.apply(cube.vertices[e.a]));
    EXPECT_NEAR((p.p0 - q0).norm(), 0.0, 1e-9);
  }
}

TEST(VisibilityTest, FaceSeenExactlyEdgeOnHidesNothingAndMakesAnOutline) {
  // The camera lies in the plane of the top face y = -0.5: the edges behind it project onto the
  // front top edge and are hidden by the front face; the front top edge is an outline.
  const Wireframe cube = Box({-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5});
  Visibility vis(cube);
  const Pose pose = Pose::LookAt({0.2, -0.5, -3}, {0, -0.5, 0}, {0, -1, 0});
  const auto pieces = VisibleOf(vis, pose);
  ASSERT_EQ(pieces.size(), 4u);
  for (const auto& p : pieces) {
    const auto& e = cube.edges[p.edge];
    EXPECT_DOUBLE_EQ(cube.vertices[e.a].z(), -0.5);
    EXPECT_DOUBLE_EQ(cube.vertices[e.b].z(), -0.5);
    EXPECT_NEAR(p.s1 - p.s0, 1.0, 1e-12);
    EXPECT_EQ(p.kind, EdgeKind::kSilhouette);
  }
}

TEST(VisibilityTest, CubeFromACornerShowsNineEdgesSixSilhouettesThreeCreases) {
  const Wireframe cube = Box({-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5});
  Visibility vis(cube);
  const Pose pose = Pose::LookAt({2.0, 2.6, 3.1}, {0, 0, 0}, {0, -1, 0});
  const auto pieces = VisibleOf(vis, pose);
  ASSERT_EQ(pieces.size(), 9u);
  int silhouettes = 0, creases = 0;
  const Eigen::Vector3d nearest(0.5, 0.5, 0.5);
  for (const auto& p : pieces) {
    EXPECT_NEAR(p.s0, 0.0, 1e-12);
    EXPECT_NEAR(p.s1, 1.0, 1e-12);
    const auto& e = cube.edges[p.edge];
    const bool at_nearest =
        cube.vertices[e.a].isApprox(nearest) || cube.vertices[e.b].isApprox(nearest);
    if (p.kind == EdgeKind::kSilhouette) {
      ++silhouettes;
      EXPECT_FALSE(at_nearest);
    } else if (p.kind == EdgeKind::kCrease) {
      ++creases;
      EXPECT_TRUE(at_nearest);
    }
  }
  EXPECT_EQ(silhouettes, 6);
  EXPECT_EQ(creases, 3);
}

TEST(VisibilityTest, OneArmOfAnLShapeHidesPartOfTheOther) {
  const Wireframe l = LPrism();
  Visibility vis(l);
  // From (3, 0.4, 0.3), looking along -x: the end face of arm A (x = 2, z in [0, 1]) hides the
  // inner face x = 1 of arm B up to z = 0.3 + 2 (1 - 0.3) = 1.7 (the ray through the occluding
  // edge x = 2, z = 1 reaches x = 1 at z = 1.7). The inner face's top edge (1, 1, z), z from 1
  // to 2, is therefore visible for s in [0.7, 1] exactly.
  const Pose pose = Pose::LookAt({3, 0.4, 0.3}, {0.5, 0.5, 1.0}, {0, -1, 0});
  const auto pieces = VisibleOf(vis, pose);
  std::uint32_t top = 0, bottom = 0, corner = 0;
  ASSERT_NE(FindEdge(l, {1, 1, 1}, {1, 1, 2}, &top), nullptr);
  ASSERT_NE(FindEdge(l, {1, 0, 1}, {1, 0, 2}, &bottom), nullptr);
  ASSERT_NE(FindEdge(l, {1, 0, 1}, {1, 1, 1}, &corner), nullptr);
  int top_pieces = 0, bottom_pieces = 0;
  for (const auto& p : pieces) {
    EXPECT_NE(p.edge, corner);  // the inner corner edge is hidden behind arm A
    if (p.edge != top && p.edge != bottom) continue;
    const bool forward = l.vertices[l.edges[p.edge].a].z() < 1.5;
    const double z0 = forward ? 1 + p.s0 : 2 - p.s1;
    const double z1 = forward ? 1 + p.s1 : 2 - p.s0;
    EXPECT_NEAR(z0, 1.7, kParamTol);
    EXPECT_NEAR(z1, 2.0, kParamTol);
    (p.edge == top ? top_pieces : bottom_pieces)++;
  }
  EXPECT_EQ(top_pieces, 1);
  EXPECT_EQ(bottom_pieces, 1);
  // The occluding vertical edge of arm A (x = 2, z = 1) is fully visible and an outline.
  std::uint32_t occluder = 0;
  ASSERT_NE(FindEdge(l, {2, 0, 1}, {2, 1, 1}, &occluder), nullptr);
  const auto it = std::find_if(pieces.begin(), pieces.end(),
                               [&](const VisiblePiece& p) { return p.edge == occluder; });
  ASSERT_NE(it, pieces.end());
  EXPECT_NEAR(it->s1 - it->s0, 1.0, 1e-12);
  EXPECT_EQ(it->kind, EdgeKind::kSilhouette);
}

TEST(VisibilityTest, HiddenMiddleSplitsAnEdgeInTwo) {
  // A small box floating in front of a long wire hides the wire's middle.
  Wireframe w = Box({-0.1, -0.1, -1.2}, {0.1, 0.1, -1.0});
  const std::uint32_t base = static_cast<std::uint32_t>(w.vertices.size());
  w.vertices.emplace_back(-1, 0, 0);
  w.vertices.emplace_back(1, 0, 0);
  w.edges.push_back({base, base + 1, kNoFace, kNoFace, 0, "wire"});
  std::string error;
  ASSERT_TRUE(w.Finalize(&error)) << error;
  Visibility vis(w);
  const Pose pose = Pose::LookAt({0, 0, -3}, {0, 0, 0}, {0, -1, 0});
  const auto pieces = VisibleOf(vis, pose);
  std::vector<VisiblePiece> wire;
  for (const auto& p : pieces) {
    if (w.edges[p.edge].name == "wire") wire.push_back(p);
  }
  ASSERT_EQ(wire.size(), 2u);
  // The box's front face (z = -1.2, 1.8 m from the camera) spans x in [-0.1, 0.1]; its shadow on
  // the wire at 3 m depth spans x in [-1/6, 1/6], i.e. s in [5/12, 7/12].
  std::sort(wire.begin(), wire.end(),
            [](const VisiblePiece& a, const VisiblePiece& b) { return a.s0 < b.s0; });
  EXPECT_NEAR(wire[0].s0, 0.0, 1e-12);
  EXPECT_NEAR(wire[0].s1, 5.0 / 12.0, kParamTol);
  EXPECT_NEAR(wire[1].s0, 7.0 / 12.0, kParamTol);
  EXPECT_NEAR(wire[1].s1, 1.0, 1e-12);
  EXPECT_EQ(wire[0].kind, EdgeKind::kWire);
}

TEST(VisibilityTest, EdgePartlyBehindTheCameraIsClippedAtTheNearPlane) {
  Wireframe w;
  w.vertices = {{-0.5, 0.1, -1.0}, {0.5, 0.1, 1.0}, {0.5, 0.1, -1.0}, {0.6, 0.1, -2.0}};
  w.edges.push_back({0, 1, kNoFace, kNoFace, 0, "crossing"});
  w.edges.push_back({2, 3, kNoFace, kNoFace, 0, "behind"});
  std::string error;
  ASSERT_TRUE(w.Finalize(&error)) << error;
  Visibility vis(w);
  const double near = 0.01;
  const auto pieces = VisibleOf(vis, Pose{}, 0.5, near);
  ASSERT_EQ(pieces.size(), 1u);
  EXPECT_EQ(pieces[0].edge, 0u);
  EXPECT_NEAR(pieces[0].s0, (1.0 + near) / 2.0, 1e-12);
  EXPECT_NEAR(pieces[0].s1, 1.0, 1e-12);
  const Eigen::Vector3d near_point(-0.5 + (1.0 + near) / 2.0, 0.1, near);
  EXPECT_NEAR((pieces[0].p0 - TestCamera().Project(near_point)).norm(), 0.0, 1e-6);
  EXPECT_NEAR((pieces[0].p1 - TestCamera().Project({0.5, 0.1, 1.0})).norm(), 0.0, 1e-9);
}

TEST(VisibilityTest, CoplanarFacesGiveFlatEdgesAndSmallOutputIsReported) {
  // A 2 x 1 rectangle split into two unit squares, seen from the front.
  Wireframe w;
  w.vertices = {{-1, -0.5, 0}, {0, -0.5, 0}, {1, -0.5, 0}, {1, 0.5, 0}, {0, 0.5, 0}, {-1, 0.5, 0}};
  w.faces.push_back({{0, 1, 4, 5}, "", {}});
  w.faces.push_back({{1, 2, 3, 4}, "", {}});
  std::string error;
  ASSERT_TRUE(w.Finalize(&error)) << error;
  Visibility vis(w);
  const Pose pose = Pose::LookAt({0.1, 0.2, -4}, {0, 0, 0}, {0, -1, 0});
  const auto pieces = VisibleOf(vis, pose);
  ASSERT_EQ(pieces.size(), 7u);
  int flat = 0;
  for (const auto& p : pieces) {
    const auto& e = w.edges[p.edge];
    if (std::min(e.a, e.b) == 1 && std::max(e.a, e.b) == 4) {
      EXPECT_EQ(p.kind, EdgeKind::kFlat);
      ++flat;
    } else {
      EXPECT_EQ(p.kind, EdgeKind::kSilhouette);
    }
  }
  EXPECT_EQ(flat, 1);
  std::vector<VisiblePiece> small(3);
  EXPECT_EQ(vis.Compute(pose, TestCamera(), small), -1);
  EXPECT_EQ(small[2].edge, pieces[2].edge);
  EXPECT_GE(vis.MaxPieces(), 7u);
}

TEST(VisibilityTest, MaxPiecesBoundsARandomSweep) {
  const Wireframe l = LPrism();
  Visibility vis(l);
  std::vector<VisiblePiece> out(vis.MaxPieces());
  std::uint32_t seed = 12345;
  auto next = [&seed] {
    seed = seed * 1664525u + 1013904223u;
    return (seed >> 8) / double(1 << 24);
  };
  int total = 0;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d dir =
        Eigen::Vector3d(next() - 0.5, next() - 0.5, next() - 0.5).normalized();
    const Pose pose = Pose::LookAt(Eigen::Vector3d(1, 0.5, 1) + 6 * dir, {1, 0.5, 1}, {0, -1, 0});
    const int n = vis.Compute(pose, TestCamera(), out);
    ASSERT_GE(n, 3);
    total += n;
    for (int k = 0; k < n; ++k) {
      EXPECT_LE(out[k].s0, out[k].s1);
      EXPECT_GE(out[k].s0, 0.0);
      EXPECT_LE(out[k].s1, 1.0);
    }
  }
  EXPECT_GT(total, 200 * 6);
}

// The convex shortcut (an edge is visible, whole, when one of its faces faces the camera) must
// give what the general hidden-line method gives, piece for piece, over poses from every side,
// near and far, including ones where the cube reaches behind the near plane or the camera is
// inside it (the shortcut steps aside there). The one difference allowed: with the camera within
// a few cm of the box the general method keeps slivers of hidden edges at a vertex, where they
// lie within its depth tolerance of the face in front (parameter length < 1e-3); the shortcut
// hides them. At 1 m and more there are none.
TEST(VisibilityTest, ConvexShortcutGivesTheGeneralMethodsPieces) {
  const Wireframe cube = Box({-0.5, -0.3, -0.4}, {0.5, 0.3, 0.4});
  Visibility fast(cube), general(cube, -1.0, false);
  ASSERT_TRUE(fast.convex());
  ASSERT_FALSE(general.convex());
  std::vector<VisiblePiece> a(fast.MaxPieces()), b(general.MaxPieces());
  std::uint32_t seed = 777;
  auto next = [&seed] {
    seed = seed * 1664525u + 1013904223u;
    return (seed >> 8) / double(1 << 24);
  };
  int compared = 0, pieces = 0, near_slivers = 0, far_slivers = 0;
  for (int i = 0; i < 3000; ++i) {
    const Eigen::Vector3d dir =
        Eigen::Vector3d(next() - 0.5, next() - 0.5, next() - 0.5).normalized();
    const bool near = i % 10 == 0;
    const double distance = near ? 0.2 + 0.6 * next() : 1.0 + 9.0 * next();
    const Eigen::Vector3d target(0.4 * (next() - 0.5), 0.4 * (next() - 0.5), 0);
    const Eigen::Vector3d up =
        Eigen::Vector3d(next() - 0.5, next() - 0.5, next() - 0.5).normalized();
    if (std::abs(up.dot(dir)) > 0.95) continue;
    const Pose pose = Pose::LookAt(target + distance * dir, target, up);
    const int na = fast.Compute(pose, TestCamera(), a);
    const int nb = general.Compute(pose, TestCamera(), b);
    ASSERT_GE(na, 0);
    ASSERT_GE(nb, na) << "pose " << i;
    int k = 0;
    for (int j = 0; j < nb; ++j) {
      if (k < na && a[k].edge == b[j].edge) {
        EXPECT_EQ(a[k].kind, b[j].kind) << "pose " << i << " edge " << a[k].edge;
        EXPECT_NEAR(a[k].s0, b[j].s0, 1e-9) << "pose " << i << " edge " << a[k].edge;
        EXPECT_NEAR(a[k].s1, b[j].s1, 1e-9) << "pose " << i << " edge " << a[k].edge;
        EXPECT_NEAR((a[k].p0 - b[j].p0).norm(), 0.0, 1e-6) << "pose " << i;
        EXPECT_NEAR((a[k].p1 - b[j].p1).norm(), 0.0, 1e-6) << "pose " << i;
        ++k;
      } else {
        EXPECT_LT(b[j].s1 - b[j].s0, 1e-3) << "pose " << i << " edge " << b[j].edge;
        ++(near ? near_slivers : far_slivers);
      }
    }
    EXPECT_EQ(k, na) << "pose " << i;
    ++compared;
    pieces += na;
  }
  EXPECT_GT(compared, 2800);
  EXPECT_GT(pieces, compared * 4);
  EXPECT_EQ(far_slivers, 0);
  EXPECT_LT(near_slivers, 100);
}

TEST(VisibilityTest, OnlyClosedConvexModelsTakeTheShortcut) {
  EXPECT_TRUE(Visibility(Box({0, 0, 0}, {1, 2, 3})).convex());
  EXPECT_FALSE(Visibility(LPrism()).convex());  // the inner corner
  Wireframe open = Box({0, 0, 0}, {1, 1, 1});   // a box without its lid: one can see inside
  open.faces.pop_back();
  open.edges.clear();
  std::string error;
  ASSERT_TRUE(open.Finalize(&error)) << error;
  EXPECT_FALSE(Visibility(open).convex());
}

VisiblePiece Piece(std::uint32_t edge, Eigen::Vector2d a, Eigen::Vector2d b,
                   EdgeKind kind = EdgeKind::kSilhouette) {
  VisiblePiece p;
  p.edge = edge;
  p.p0 = a;
  p.p1 = b;
  p.kind = kind;
  p.coincident = true;  // MarkCoincident must clear stale marks
  return p;
}

TEST(MarkCoincidentTest, TheShorterOfTwoNearlyCollinearEdgesIsMarked) {
  std::vector<VisiblePiece> pieces = {
      Piece(0, {100, 100}, {200, 100}),      // long edge
      Piece(1, {110, 101.5}, {190, 101.8}),  // 1.5-1.8 px beside it, shorter: coincident
      Piece(2, {110, 105}, {190, 105}),      // 5 px away: its own edge
      Piece(3, {150, 100}, {150, 160}),      // perpendicular
      Piece(4, {180, 100.5}, {260, 100.5}),  // beside edge 0 over only 20 of its 80 px
      Piece(0, {120, 100.2}, {140, 100.2}),  // a piece of the same edge is never coincident
      Piece(5, {100, 99}, {200, 99}, EdgeKind::kFlat)};  // flat pieces neither mark nor are
  MarkCoincident(pieces, 3.0, 4.0);
  EXPECT_FALSE(pieces[0].coincident);
  EXPECT_TRUE(pieces[1].coincident);
  EXPECT_FALSE(pieces[2].coincident);
  EXPECT_FALSE(pieces[3].coincident);
  EXPECT_FALSE(pieces[4].coincident);
  EXPECT_FALSE(pieces[5].coincident);
  EXPECT_FALSE(pieces[6].coincident);
  // A tighter distance keeps edge 1 apart; a tighter angle too.
  MarkCoincident(pieces, 1.0, 4.0);
  EXPECT_FALSE(pieces[1].coincident);
  pieces[1].p1 = {190, 106};  // 4.3 degrees off
  MarkCoincident(pieces, 3.0, 2.0);
  EXPECT_FALSE(pieces[1].coincident);
}

TEST(MarkCoincidentTest, AFaceSeenEdgeOnLeavesOneEdgeWhereTwoProject) {
  // The unit cube from the front, moved sideways until the camera centre lies 1 cm outside the
  // plane of its face x = +0.5: that face is seen almost edge-on, its near (crease) and far
  // (silhouette) vertical edges project 0.2 px apart.
  const Wireframe cube = Box({-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5});
  Visibility vis(cube);
  Pose pose;
  pose.t = {-0.51, 0, 5};
  std::vector<VisiblePiece> pieces(vis.MaxPieces());
  const int n = vis.Compute(pose, TestCamera(), pieces);
  ASSERT_GT(n, 0);
  pieces.resize(static_cast<std::size_t>(n));
  MarkCoincident(pieces, 3.0, 4.0);
  int coincident = 0;
  for (const VisiblePiece& p : pieces)
    coincident += p.coincident;
  EXPECT_GE(coincident, 1);
  for (const VisiblePiece& p : pieces) {  // what is left shows no two edges on one line
    if (p.coincident || p.kind == EdgeKind::kFlat) continue;
    for (const VisiblePiece& q : pieces) {
      if (&p == &q || q.coincident || q.kind == EdgeKind::kFlat || p.edge == q.edge) continue;
      const bool same_line = (p.p0 - q.p0).norm() < 1.5 && (p.p1 - q.p1).norm() < 1.5;
      EXPECT_FALSE(same_line) << "edges " << p.edge << " and " << q.edge;
    }
  }
}

}  // namespace
}  // namespace tribors
