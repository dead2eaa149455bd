// FindNearSymmetries: the motions that lay most but not all of a wireframe's edges onto its own
// edges; exact symmetries (cube, box, L prism) are not near-symmetries.
#include "core/wireframe/near_symmetry.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

namespace tribors {
namespace {

/// Axis-aligned box [lo, hi] with its six faces; `plate` adds a flat quad on the floor y = lo.y
/// beside the face x = hi.x, out to x = plate_x (the chateau's floor plate by its tower).
Wireframe Box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double plate_x = 0) {
  Wireframe w;
  for (int i = 0; i < 8; ++i)
    w.vertices.emplace_back((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(),
                            (i & 4) ? hi.z() : lo.z());
  using P = std::vector<std::uint32_t>;
  for (const P& f :
       {P{0, 2, 3, 1}, P{4, 5, 7, 6}, P{0, 1, 5, 4}, P{2, 6, 7, 3}, P{0, 4, 6, 2}, P{1, 3, 7, 5}})
    w.faces.push_back({f, "", {}});
  if (plate_x > hi.x()) {
    w.vertices.emplace_back(plate_x, lo.y(), lo.z());  // 8
    w.vertices.emplace_back(plate_x, lo.y(), hi.z());  // 9
    w.faces.push_back({P{1, 8, 9, 5}, "plate", {}});
  }
  std::string error;
  EXPECT_TRUE(w.Finalize(&error)) << error;
  return w;
}

TEST(NearSymmetry, ExactSymmetriesAreNotNearOnes) {
  EXPECT_TRUE(FindNearSymmetries(Box({0, 0, 0}, {1, 1, 1})).empty());  // the cube's 23
  EXPECT_TRUE(FindNearSymmetries(Box({0, 0, 0}, {1, 2, 3})).empty());  // a box's 3 half turns
  EXPECT_TRUE(FindNearSymmetries(Box({0, 0, 0}, {2, 3, 2})).empty());  // a square prism's 7
}

// The prism's 7 motions lay its 28 of the 36 units of edge length onto edges; 3 more lay the
// plate onto a side face and that face onto the plate (with the edges they share, 51%).
TEST(NearSymmetry, ASquarePrismWithAPlateHasThePrismsSevenMotions) {
  const Wireframe w = Box({0, 0, 0}, {2, 3, 2}, 5);
  const std::vector<NearSymmetry> all = FindNearSymmetries(w);
  ASSERT_EQ(all.size(), 10u);
  const std::vector<NearSymmetry> s(all.begin(), all.begin() + 7);
  for (std::size_t i = 7; i < all.size(); ++i) {
    EXPECT_GE(all[i].overlap, 0.5);
    EXPECT_LT(all[i].overlap, 0.6);
  }
  int quarter_turns_about_the_axis = 0;
  for (const NearSymmetry& n : s) {
    EXPECT_NEAR((n.R.transpose() * n.R - Eigen::Matrix3d::Identity()).norm(), 0, 1e-9);
    EXPECT_NEAR(n.R.determinant(), 1, 1e-9);
    EXPECT_GE(n.overlap, 28.0 / 36 - 1e-9);
    EXPECT_LT(n.overlap, 0.98);
    for (int i = 0; i < 8; ++i) {  // every prism corner onto a prism corner
      const Eigen::Vector3d p = n.R * w.vertices[static_cast<std::size_t>(i)] + n.t;
      double nearest = 1e9;
      for (int j = 0; j < 8; ++j)
        nearest = std::min(nearest, (p - w.vertices[static_cast<std::size_t>(j)]).norm());
      EXPECT_LT(nearest, 1e-9) << "corner " << i;
    }
    const Eigen::AngleAxisd aa(n.R);
    if (std::abs(aa.angle() - std::numbers::pi / 2) < 1e-6 &&
        std::abs(std::abs(aa.axis().y()) - 1) < 1e-9)
      ++quarter_turns_about_the_axis;
  }
  EXPECT_EQ(quarter_turns_about_the_axis, 2);
  // Sorted by overlap, highest first.
  for (std::size_t i = 1; i < all.size(); ++i)
    EXPECT_GE(all[i - 1].overlap, all[i].overlap);
}

TEST(NearSymmetry, OptionsBoundTheOverlapAndTheCount) {
  const Wireframe w = Box({0, 0, 0}, {2, 3, 2}, 5);
  NearSymmetryOptions o;
  o.max_results = 3;
  EXPECT_EQ(FindNearSymmetries(w, o).size(), 3u);
  o = {};
  o.min_overlap = 0.95;  // the plate keeps every motion below that
  EXPECT_TRUE(FindNearSymmetries(w, o).empty());
  Wireframe two_edges;
  two_edges.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}};
  two_edges.edges.resize(2);
  two_edges.edges[0].b = 1;
  two_edges.edges[1].a = 1;
  two_edges.edges[1].b = 2;
  EXPECT_TRUE(FindNearSymmetries(two_edges).empty());
}

}  // namespace
}  // namespace tribors
