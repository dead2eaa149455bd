// The wrong-but-close starts of `tribors eval --wrong-starts` are wrong (more than the 5 px of a
// correct pose, modulo the cube's symmetries) and close (the object still in view nearby).
#include "tools/eval/pose_eval.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include "tests/support/test_paths.hpp"

namespace tribors::tools {
namespace {

Wireframe Cube(double s) {
  Wireframe w;
  for (int i = 0; i < 8; ++i)
    w.vertices.emplace_back(i & 1 ? -s : 0.0, i & 2 ? s : 0.0, i & 4 ? s : 0.0);
  return w;
}

TEST(WrongStarts, AreWrongButCloseOnTheRealSequence) {
  const double size = 0.084;  // the ViSP cube's edge
  const Wireframe cube = Cube(size);
  const Eigen::Vector3d centre(-size / 2, size / 2, size / 2);
  const Camera camera(640, 480, 547.7367575, 542.0744058, 338.7036994, 234.5083345);
  const std::vector<Eigen::Matrix3d> symmetries = SymmetryRotations(Symmetry::kCube);
  std::ifstream in(test::DataPath("visp-cube/reference_poses.txt"));
  ASSERT_TRUE(in) << "reference poses";
  std::string line;
  int poses = 0;
  double least = 1e9, most = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    int frame = 0;
    Eigen::Vector3d t, r;
    ASSERT_TRUE(s >> frame >> t.x() >> t.y() >> t.z() >> r.x() >> r.y() >> r.z()) << line;
    if (frame % 10 != 0) continue;
    ++poses;
    const Pose ref = Pose::FromRvecT(r, t);
    const std::vector<WrongStart> starts = WrongStarts(ref, centre, size);
    ASSERT_EQ(starts.size(), 22u);
    std::set<std::string> names;
    for (const WrongStart& w : starts) {
      names.insert(w.name);
      const double err =
          ComparePoses(w.pose, ref, cube, camera, symmetries, centre).max_reprojection_px;
      EXPECT_GT(err, 5.0) << "frame " << frame << ", start " << w.name;
      EXPECT_LT(err, 120.0) << "frame " << frame << ", start " << w.name;
      least = std::min(least, err);
      most = std::max(most, err);
    }
    EXPECT_EQ(names.size(), starts.size());
  }
  EXPECT_GE(poses, 20);
  std::printf("%d reference poses: the starts are %.1f..%.1f px off\n", poses, least, most);
}

TEST(WrongStarts, TurnAboutTheCentre) {
  const Eigen::Vector3d centre(-0.042, 0.042, 0.042);
  const Pose ref = Pose::FromRvecT({0.3, -2.0, 1.9}, {0.01, -0.02, 0.6});
  for (const WrongStart& w : WrongStarts(ref, centre, 0.084)) {
    const std::string name = w.name;
    if (name[0] == 'r')  // turns keep the centre where it was
      EXPECT_LT((w.pose.apply(centre) - ref.apply(centre)).norm(), 1e-12) << name;
    else  // moves keep the orientation
      EXPECT_LT((w.pose.R - ref.R).norm(), 1e-12) << name;
  }
}

}  // namespace
}  // namespace tribors::tools
