#include "tools/train/view_classes.hpp"

#include <gtest/gtest.h>

#include <numeric>

#include "tests/support/test_paths.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/common/calibration.hpp"

namespace tribors::tools {
namespace {

TEST(RelationalDistance, Basics) {
  const std::vector<float> a{10, 20, 0, 0}, b{10, 20, 0, 0}, c{0, 0, 5, 5}, d{10, 10, 0, 0};
  EXPECT_DOUBLE_EQ(RelationalDistance(a, b), 0.0);
  EXPECT_DOUBLE_EQ(RelationalDistance(a, c), 1.0);
  EXPECT_DOUBLE_EQ(RelationalDistance(a, d), 10.0 / 30.0);
  EXPECT_DOUBLE_EQ(RelationalDistance(std::vector<float>(4, 0), std::vector<float>(4, 0)), 0.0);
}

ViewRange RangeFor(const Wireframe& w, double dmin, double dmax) {
  ViewRange r;
  r.centre = 0.5 * (w.BoundsMin() + w.BoundsMax());
  r.distance_min_m = dmin;
  r.distance_max_m = dmax;
  return r;
}

TEST(ViewClasses, CubeFullSphere) {
  const Wireframe cube = LoadCad(test::VispPath("mbt/cube.cao"));
  const Camera cam = LoadCalibration(test::DataPath("visp-cube/camera.yaml"));
  const ViewClasses vc = ComputeViewClasses(cube, cam, RangeFor(cube, 0.4, 0.6), {});
  double prior = 0;
  std::size_t members = 0, same_edges = 0;
  auto visible_set = [&](int view) {
    std::vector<bool> v;
    for (float l : vc.descriptions[view])
      v.push_back(l > 0);
    return v;
  };
  for (const auto& c : vc.classes) {
    prior += c.prior;
    members += c.members.size();
    for (int m : c.members)
      same_edges += visible_set(m) == visible_set(c.centre);
    EXPECT_LT(c.spread_deg, 35.0);
  }
  EXPECT_NEAR(prior, 1.0, 1e-9);
  EXPECT_EQ(members, vc.views.size());
  // A cube shows 7 or 9 edges from almost every direction (around its 12 edges and 8 corners):
  // a few classes per corner region, not one per viewpoint.
  EXPECT_GE(vc.classes.size(), 8u);
  EXPECT_LE(vc.classes.size(), 48u);
  // Classes are structurally coherent: most members see exactly the centre's edges.
  EXPECT_GT(static_cast<double>(same_edges) / static_cast<double>(members), 0.8);
}

TEST(ViewClasses, Chateau) {
  const Wireframe chateau = LoadCad(test::VispPath("mbt-depth/Castle-simu/Models/chateau.cao"));
  const Camera cam(640, 480, 700, 700, 320, 240);
  const ViewClasses vc = ComputeViewClasses(chateau, cam, RangeFor(chateau, 0.5, 0.8), {});
  EXPECT_GE(vc.classes.size(), 4u);
  EXPECT_LE(vc.classes.size(), 80u);
  for (std::size_t i = 1; i < vc.classes.size(); ++i)
    EXPECT_GE(vc.classes[i - 1].prior, vc.classes[i].prior);  // largest first
}

}  // namespace
}  // namespace tribors::tools
