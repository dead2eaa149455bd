// View sphere sampling and the poses file.
#include "tools/render/view_sampling.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <stdexcept>

#include "tests/support/test_paths.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools {
namespace {

constexpr double kAngleTolDeg = 1e-6;
constexpr double kDeg = std::numbers::pi / 180;

ViewRange Patch() {
  ViewRange r;
  r.azimuth_min_deg = 30;
  r.azimuth_max_deg = 120;
  r.elevation_min_deg = 10;
  r.elevation_max_deg = 60;
  r.roll_min_deg = -20;
  r.roll_max_deg = 20;
  r.distance_min_m = 0.4;
  r.distance_max_m = 0.8;
  r.centre = {0.01, -0.02, 0.03};
  r.up = {0, 1, 0};
  return r;
}

TEST(ViewSamplingTest, ViewPoseLooksAtTheCentreAndInvertsExactly) {
  const Eigen::Vector3d centre(0.1, 0.2, -0.1), up(0, 0, 2);
  for (double el : {-90.0, -45.0, 0.0, 30.0, 89.9, 90.0}) {
    for (double az : {-170.0, 0.0, 45.0, 180.0}) {
      const ViewAngles v{az, el, 25.0, 0.7};
      const Pose p = ViewPose(centre, up, v);
      EXPECT_NEAR((p.R.transpose() * p.R - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
      EXPECT_NEAR(p.R.determinant(), 1, 1e-12);
      const Eigen::Vector3d c = p.apply(centre);  // on the optical axis, at the distance
      EXPECT_NEAR(c.x(), 0, 1e-12);
      EXPECT_NEAR(c.y(), 0, 1e-12);
      EXPECT_NEAR(c.z(), 0.7, 1e-12);
      const ViewAngles back = ViewOfPose(p, centre, up);
      EXPECT_NEAR(back.elevation_deg, el, kAngleTolDeg);
      EXPECT_NEAR(back.distance_m, 0.7, 1e-12);
      if (std::abs(el) < 90) {
        EXPECT_NEAR(std::remainder(back.azimuth_deg - az, 360.0), 0, kAngleTolDeg)
            << az << " " << el;
        EXPECT_NEAR(back.roll_deg, 25, kAngleTolDeg);
      }
    }
  }
  // Before the roll, `up` points up in the image; a positive roll turns it towards +x.
  const Pose p0 = ViewPose(centre, up, {0, 20, 0, 1});
  const Eigen::Vector3d up_cam = p0.R * up.normalized();
  EXPECT_LT(up_cam.y(), -0.9);
  EXPECT_NEAR(up_cam.x(), 0, 1e-12);
  const Pose p1 = ViewPose(centre, up, {0, 20, 30, 1});
  EXPECT_GT((p1.R * up.normalized()).x(), 0.4);
}

TEST(ViewSamplingTest, RandomViewsStayInsideAndCoverTheRanges) {
  const ViewRange r = Patch();
  constexpr int kN = 4000;
  const std::vector<Pose> poses = SampleViews(r, kN, 11);
  ASSERT_EQ(poses.size(), static_cast<std::size_t>(kN));
  double az_lo = 1e9, az_hi = -1e9, el_lo = 1e9, el_hi = -1e9, ro_lo = 1e9, ro_hi = -1e9;
  double d_lo = 1e9, d_hi = -1e9, az_sum = 0, sin_el_sum = 0, roll_sum = 0, d_sum = 0;
  for (const Pose& p : poses) {
    const ViewAngles v = ViewOfPose(p, r.centre, r.up);
    az_lo = std::min(az_lo, v.azimuth_deg), az_hi = std::max(az_hi, v.azimuth_deg);
    el_lo = std::min(el_lo, v.elevation_deg), el_hi = std::max(el_hi, v.elevation_deg);
    ro_lo = std::min(ro_lo, v.roll_deg), ro_hi = std::max(ro_hi, v.roll_deg);
    d_lo = std::min(d_lo, v.distance_m), d_hi = std::max(d_hi, v.distance_m);
    az_sum += v.azimuth_deg;
    sin_el_sum += std::sin(v.elevation_deg * kDeg);
    roll_sum += v.roll_deg;
    d_sum += v.distance_m;
  }
  // Inside the ranges...
  EXPECT_GE(az_lo, 30 - kAngleTolDeg);
  EXPECT_LE(az_hi, 120 + kAngleTolDeg);
  EXPECT_GE(el_lo, 10 - kAngleTolDeg);
  EXPECT_LE(el_hi, 60 + kAngleTolDeg);
  EXPECT_GE(ro_lo, -20 - kAngleTolDeg);
  EXPECT_LE(ro_hi, 20 + kAngleTolDeg);
  EXPECT_GE(d_lo, 0.4 - 1e-12);
  EXPECT_LE(d_hi, 0.8 + 1e-12);
  // ...reaching their ends (1% of the span)...
  EXPECT_LT(az_lo, 30 + 0.9);
  EXPECT_GT(az_hi, 120 - 0.9);
  EXPECT_LT(el_lo, 10 + 0.5);
  EXPECT_GT(el_hi, 60 - 0.5);
  EXPECT_LT(ro_lo, -20 + 0.4);
  EXPECT_GT(ro_hi, 20 - 0.4);
  EXPECT_LT(d_lo, 0.4 + 0.004);
  EXPECT_GT(d_hi, 0.8 - 0.004);
  // ...with the means of area-uniform sampling (about 4 standard errors).
  EXPECT_NEAR(az_sum / kN, 75, 1.7);
  EXPECT_NEAR(sin_el_sum / kN, (std::sin(10 * kDeg) + std::sin(60 * kDeg)) / 2, 0.01);
  EXPECT_NEAR(roll_sum / kN, 0, 0.75);
  EXPECT_NEAR(d_sum / kN, 0.6, 0.008);
}

TEST(ViewSamplingTest, RandomViewsAreDeterministicForASeed) {
  const auto a = SampleViews(Patch(), 20, 5), b = SampleViews(Patch(), 20, 5);
  const auto c = SampleViews(Patch(), 20, 6);
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(a[i].R, b[i].R);
    EXPECT_EQ(a[i].t, b[i].t);
  }
  EXPECT_NE(a[0].t, c[0].t);
}

TEST(ViewSamplingTest, FibonacciViewsCoverTheWholeSphereEvenly) {
  ViewRange r;
  r.distance_min_m = r.distance_max_m = 1.0;
  constexpr int kN = 500;
  const auto poses = FibonacciViews(r, kN);
  std::vector<Eigen::Vector3d> dirs;
  for (const Pose& p : poses)
    dirs.push_back(p.inverse().t.normalized());
  // Every direction of a dense probe set has a lattice view within 7 degrees (500 equal-area
  // cells are about 9 degrees wide).
  double worst = 0;
  for (int i = 0; i < 2000; ++i) {
    const double z = 1 - 2 * (i + 0.5) / 2000, phi = i * 2.399963;
    const Eigen::Vector3d q(std::sqrt(1 - z * z) * std::cos(phi),
                            std::sqrt(1 - z * z) * std::sin(phi), z);
    double best = 1e9;
    for (const auto& d : dirs)
      best = std::min(best, std::acos(std::clamp(q.dot(d), -1.0, 1.0)));
    worst = std::max(worst, best);
  }
  EXPECT_LT(worst / kDeg, 7.0);
  // Equal area: half of the views in each hemisphere, roll and distance at the middle.
  const auto up = std::count_if(dirs.begin(), dirs.end(), [](const auto& d) { return d.z() > 0; });
  EXPECT_EQ(up, kN / 2);
  const ViewAngles v = ViewOfPose(poses[7], r.centre, r.up);
  EXPECT_NEAR(v.roll_deg, 0, kAngleTolDeg);
  EXPECT_NEAR(v.distance_m, 1.0, 1e-12);
  // On a patch the lattice stays inside it.
  for (const Pose& p : FibonacciViews(Patch(), 300)) {
    const ViewAngles a = ViewOfPose(p, Patch().centre, Patch().up);
    EXPECT_GE(a.azimuth_deg, 30 - kAngleTolDeg);
    EXPECT_LE(a.azimuth_deg, 120 + kAngleTolDeg);
    EXPECT_GE(a.elevation_deg, 10 - kAngleTolDeg);
    EXPECT_LE(a.elevation_deg, 60 + kAngleTolDeg);
  }
}

TEST(ViewSamplingTest, InvalidRangesAreRejectedByName) {
  std::string why;
  ViewRange r = Patch();
  r.elevation_max_deg = 95;
  EXPECT_FALSE(r.IsValid(&why));
  EXPECT_NE(why.find("elevation"), std::string::npos);
  r = Patch();
  r.distance_min_m = 0;
  EXPECT_FALSE(r.IsValid(&why));
  EXPECT_NE(why.find("distance"), std::string::npos);
  r = Patch();
  r.azimuth_min_deg = 200;
  EXPECT_FALSE(r.IsValid(&why));
  EXPECT_NE(why.find("azimuth"), std::string::npos);
  EXPECT_THROW(SampleViews(r, 3, 1), std::invalid_argument);
  EXPECT_THROW(FibonacciViews(r, 3), std::invalid_argument);
}

TEST(ViewSamplingTest, DefaultDistanceRangeFramesTheModel) {
  const Camera cam(640, 480, 700, 700, 320, 240);
  const auto [near_m, far_m] = DefaultDistanceRange(cam, 0.1);
  EXPECT_NEAR(2 * 0.1 * 700 / near_m, 0.70 * 480, 1e-9);  // sphere diameter in pixels
  EXPECT_NEAR(2 * 0.1 * 700 / far_m, 0.40 * 480, 1e-9);
}

std::string WriteFile(const std::string& name, const std::string& text) {
  const std::string path = test::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(PosesFileTest, RoundTripIsExact) {
  std::vector<PoseRecord> records;
  const auto views = SampleViews(Patch(), 25, 3);
  for (int i = 0; i < 25; ++i)
    records.push_back({100 + 2 * i, views[i]});
  records.push_back({7, Pose::FromRvecT({0, 0, 0}, {0.1, 0.2, 0.3})});  // identity rotation
  const std::string path = test::TempDir() + "/poses.txt";
  WritePoses(path, records);
  const auto back = ReadPoses(path);
  ASSERT_EQ(back.size(), records.size());
  for (std::size_t i = 0; i < records.size(); ++i) {
    EXPECT_EQ(back[i].frame, records[i].frame);
    EXPECT_EQ(back[i].camera_from_model.t, records[i].camera_from_model.t);  // shortest repr.
    EXPECT_LT((back[i].camera_from_model.R - records[i].camera_from_model.R).norm(), 1e-12);
  }
}

TEST(PosesFileTest, ReadsTheReferencePosesWithFramesAndLinesWithoutThem) {
  const auto ref = ReadPoses(test::DataPath("visp-cube/reference_poses.txt"));
  ASSERT_EQ(ref.size(), 218u);
  EXPECT_EQ(ref.front().frame, 0);
  EXPECT_EQ(ref.back().frame, 217);
  EXPECT_NEAR(ref[0].camera_from_model.t.z(), 0.511004, 1e-12);
  const Eigen::Vector3d rvec(2.085531, 1.134392, -0.466252);
  EXPECT_LT((ref[0].camera_from_model.R - Pose::FromRvecT(rvec, {}).R).norm(), 1e-12);
  const std::string path = WriteFile("plain.txt",
                                     "# no frame numbers\n"
                                     "0 0 1 0 0 0\n"
                                     "\n"
                                     "  0.1 0.2 1.5   0 3.14159 0  # trailing comment\n");
  const auto plain = ReadPoses(path);
  ASSERT_EQ(plain.size(), 2u);
  EXPECT_EQ(plain[0].frame, 0);
  EXPECT_EQ(plain[1].frame, 1);
  EXPECT_EQ(plain[1].camera_from_model.t, Eigen::Vector3d(0.1, 0.2, 1.5));
}

TEST(PosesFileTest, MalformedLinesAreRejectedWithFileAndLine) {
  struct Case {
    const char* text;
    int line;
    const char* says;
  };
  const Case cases[] = {
      {"0 0 1 0 0 0\n0 0 1 0 0\n", 2, "got 5"},
      {"# c\n\n1 0 0 1 0 0 0 9\n", 3, "got 8"},
      {"0 0 abc 0 0 0\n", 1, "'abc'"},
      {"0 0 1 0 nan 0\n", 1, "'nan'"},
      {"-1 0 0 1 0 0 0\n", 1, "frame number '-1'"},
      {"1.5 0 0 1 0 0 0\n", 1, "frame number '1.5'"},
      {"0 0 1e999 0 0 0\n", 1, "'1e999'"},
      {"0 0 1 1e200 1e200 0\n", 1, "rotation vector '1e200 1e200 0': expected a finite angle"},
      {"4 0 0 1 0 0 0\n5 0 0 1 0 0 0\n\n4 0 0 2 0 0 0\n", 4, "frame 4 again (first at line 1)"},
      // One form per file: a 7-field line after 6-field ones, and a pose that lost its rz
      // among numbered ones (it was read as frame-less, tx = the frame number).
      {"0 0 1 0 0 0\n0 0 0 1 0 0 0\n", 2, "expected 6 fields as at line 1"},
      {"0 0 0 1 0 0 0\n1 0.02 0.1 0.51 2.08 1.13\n", 2,
       "expected 7 fields as at line 1 (`frame tx ty tz rx ry rz`), got 6: a missing or extra "
       "number?"},
      {"0 0 0 0 0 0 0\n", 1, "tz '0': expected > 0 (the model's origin in front of the camera)"},
      {"0 0 -0.5 0 0 0\n", 1, "tz '-0.5': expected > 0"},
      {"0 1e300 1e300 1e300 0 0 0\n", 1, "expected at most 1e6 (CAD units)"},
  };
  int k = 0;
  for (const Case& c : cases) {
    const std::string path = WriteFile("bad" + std::to_string(k++) + ".txt", c.text);
    try {
      ReadPoses(path);
      ADD_FAILURE() << "accepted: " << c.text;
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind(path + ":" + std::to_string(c.line) + ": ", 0), 0u) << what;
      EXPECT_NE(what.find(c.says), std::string::npos) << what;
      EXPECT_EQ(what.find('\n'), std::string::npos);
    }
  }
  const std::string empty = WriteFile("empty.txt", "# nothing\n\n");
  EXPECT_THROW(ReadPoses(empty), InputError);
  try {
    ReadPoses("/nonexistent/poses.txt");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/poses.txt"), std::string::npos);
  }
}

}  // namespace
}  // namespace tribors::tools
