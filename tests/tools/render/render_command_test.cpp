// `tribors render` in-process: option validation (one line naming option and value) and the files
// it writes.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "tests/support/run_subcommand.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/cli/commands.hpp"
#include "tools/common/error.hpp"
#include "tools/render/view_sampling.hpp"

namespace tribors::tools {
namespace {

const std::string kCube = test::VispPath("mbt/cube.cao");
const std::string kCamera = test::DataPath("visp-cube/camera.yaml");

/// Runs `tribors render ARGS`; returns "" on success, else the error message.
std::string Render(const std::string& args) {
  return test::RunSubcommand(AddRenderCommand, "render " + args);
}

std::string Out(const std::string& name) {
  return test::TempDir() + "/" + name;
}

TEST(RenderCommandTest, BadOptionsGiveOneLineNamingOptionAndValue) {
  const std::string base = kCube + " --camera " + kCamera + " -o " + Out("bad");
  const std::pair<const char*, const char*> cases[] = {
      {" --views 2 --distance 0.5:0.2", "0.5:0.2"},
      {" --views 2 --distance 0:0.2", "--distance"},
      {" --views 2 --azimuth 30:10", "--azimuth"},
      {" --views 2 --elevation 0:95", "0:95"},
      {" --views 2 --roll x:1", "x:1"},
      {" --views 0", "--views"},
      {"", "--views"},
      {" --views 2 --poses p.txt", "--poses"},
      {" --views 2 --format jpg", "jpg"},
      {" --views 2 --lights 0", "--lights"},
      {" --views 2 --aa 2", "--aa"},
      {" --views 2 --noise -3", "--noise"},
      {" --views 2 --blur 50", "--blur"},
      {" --views 2 --scale -1", "--scale"},
      {" --views 2 --threads 0", "--threads"},
      {" --views 2 --up q", "'q'"},
      {" --views 2 --sampling grid", "grid"},
  };
  for (const auto& [args, names] : cases) {
    const std::string err = Render(base + args);
    EXPECT_NE(err.find(names), std::string::npos) << args << " -> " << err;
    EXPECT_EQ(err.find('\n'), std::string::npos) << err;
  }
  EXPECT_NE(Render(kCube + " --camera /nonexistent.yaml -o " + Out("bad") + " --views 2")
                .find("/nonexistent.yaml"),
            std::string::npos);
  EXPECT_NE(Render("/nonexistent.cao --camera " + kCamera + " -o " + Out("bad") + " --views 2")
                .find("/nonexistent.cao"),
            std::string::npos);
  std::ofstream(Out("bad_poses.txt")) << "0 0 0.5 0 0 0\n0 0 0.5 0 0\n";
  EXPECT_NE(Render(kCube + " --camera " + kCamera + " -o " + Out("bad") + " --poses " +
                   Out("bad_poses.txt"))
                .find(Out("bad_poses.txt") + ":2:"),
            std::string::npos);
}

TEST(RenderCommandTest, WritesImagesGroundTruthAndPosesDeterministically) {
  const std::string a = Out("run_a"), b = Out("run_b");
  const std::string common = kCube + " --camera " + kCamera + " --views 3 --seed 9 --clutter" +
                             " --azimuth 0:90 --elevation 20:60 --format pgm";
  ASSERT_EQ(Render(common + " -o " + a), "");
  ASSERT_EQ(Render(common + " -o " + b + " --threads 2"), "");
  for (int i = 0; i < 3; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "render_%05d", i);
    const cv::Mat ia = cv::imread(a + "/" + name + ".pgm", cv::IMREAD_UNCHANGED);
    const cv::Mat ib = cv::imread(b + "/" + name + ".pgm", cv::IMREAD_UNCHANGED);
    ASSERT_EQ(ia.type(), CV_8UC1);
    ASSERT_EQ(ia.size(), cv::Size(640, 480));
    EXPECT_EQ(cv::norm(ia, ib, cv::NORM_INF), 0) << name;  // threads do not change images
    std::ifstream f(a + "/" + name + ".json");
    const auto gt = nlohmann::json::parse(f);
    EXPECT_EQ(gt["image"], std::string(name) + ".pgm");
    ASSERT_EQ(gt["pose"]["R"].size(), 9u);
    ASSERT_EQ(gt["pose"]["t"].size(), 3u);
    EXPECT_EQ(gt["camera"]["width"], 640);
    EXPECT_NEAR(gt["camera"]["fx"].get<double>(), 547.7367575, 1e-9);
    ASSERT_GE(gt["edges"].size(), 6u);  // a cube shows 6..9 edges
    EXPECT_LE(gt["edges"].size(), 9u);
    for (const auto& e : gt["edges"]) {
      const std::string kind = e["kind"];
      EXPECT_TRUE(kind == "silhouette" || kind == "crease") << kind;
      // The scene's grey step across the piece (null only for a piece too short to measure).
      if (e["contrast"].is_null()) {
        EXPECT_LT(std::hypot(e["p1"][0].get<double>() - e["p0"][0].get<double>(),
                             e["p1"][1].get<double>() - e["p0"][1].get<double>()),
                  7.0);
      } else {
        EXPECT_GE(e["contrast"].get<double>(), 0.0);
        EXPECT_LE(e["contrast"].get<double>(), 255.0);
      }
      EXPECT_TRUE(e["coincident"].is_boolean()) << e;
      for (const char* p : {"p0", "p1"}) {
        EXPECT_GT(e[p][0].get<double>(), 0);
        EXPECT_LT(e[p][0].get<double>(), 640);
      }
    }
  }
  const auto poses = ReadPoses(a + "/poses.txt");
  ASSERT_EQ(poses.size(), 3u);
  std::ifstream f(a + "/render_00001.json");
  const auto gt = nlohmann::json::parse(f);
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(gt["pose"]["t"][k].get<double>(), poses[1].camera_from_model.t[k], 1e-12);
  // The views respect the ranges around the cube's centre.
  const ViewAngles v =
      ViewOfPose(poses[2].camera_from_model, {-0.042, 0.042, 0.042}, Eigen::Vector3d::UnitZ());
  EXPECT_GE(v.azimuth_deg, -1e-6);
  EXPECT_LE(v.azimuth_deg, 90 + 1e-6);
  EXPECT_GE(v.elevation_deg, 20 - 1e-6);
  EXPECT_LE(v.elevation_deg, 60 + 1e-6);
  // Rendering the written poses again gives the same images (seeded by index, not by pose; the
  // rotation comes back through its rvec, so a rare sample on an edge may flip).
  const std::string c = Out("run_c");
  ASSERT_EQ(Render(kCube + " --camera " + kCamera + " --seed 9 --clutter --format pgm -o " + c +
                   " --poses " + a + "/poses.txt"),
            "");
  const cv::Mat ia = cv::imread(a + "/render_00002.pgm", cv::IMREAD_UNCHANGED);
  const cv::Mat ic = cv::imread(c + "/render_00002.pgm", cv::IMREAD_UNCHANGED);
  EXPECT_LT(cv::countNonZero(ia != ic), 20);
}

double Length(const nlohmann::json& e) {
  return std::hypot(e["p1"][0].get<double>() - e["p0"][0].get<double>(),
                    e["p1"][1].get<double>() - e["p0"][1].get<double>());
}

/// Distance of point `x` ([x, y]) to the line through piece q.
double DistanceToLine(const nlohmann::json& x, const nlohmann::json& q) {
  const double qx = q["p0"][0], qy = q["p0"][1];
  const double ux = (q["p1"][0].get<double>() - qx) / Length(q);
  const double uy = (q["p1"][1].get<double>() - qy) / Length(q);
  return std::abs((x[0].get<double>() - qx) * uy - (x[1].get<double>() - qy) * ux);
}

/// The views' pieces: how many are marked coincident, and whether each marked one lies within
/// 3 px (the verifier's coincident_px) of a longer piece of another edge.
int CountCoincident(const std::string& dir, int views) {
  int marked = 0;
  for (int i = 0; i < views; ++i) {
    char name[40];
    std::snprintf(name, sizeof name, "/render_%05d.json", i);
    std::ifstream f(dir + name);
    const auto gt = nlohmann::json::parse(f);
    for (const auto& p : gt["edges"]) {
      if (!p["coincident"].get<bool>()) continue;
      ++marked;
      bool on_longer = false;
      for (const auto& q : gt["edges"])
        on_longer |= q["edge"] != p["edge"] && Length(q) > Length(p) &&
                     DistanceToLine(p["p0"], q) <= 3.0 && DistanceToLine(p["p1"], q) <= 3.0;
      EXPECT_TRUE(on_longer) << name << ": edge " << p["edge"] << " marked without a longer one";
    }
  }
  return marked;
}

TEST(RenderCommandTest, MarksThePiecesTheVerifierFoldsIntoALongerOne) {
  // Nearly frontal, just above the top face's plane: the top face is a sliver about 1 px high,
  // its far edge on the near one; one face seen edge-on shows one image edge.
  const std::string flat = Out("coincident_flat"), open = Out("coincident_open");
  const std::string common =
      kCube + " --camera " + kCamera + " --views 4 --seed 3 --format pgm" + " --distance 0.5:0.5";
  ASSERT_EQ(Render(common + " --azimuth 0:0.5 --elevation 5.2:6 -o " + flat), "");
  EXPECT_EQ(CountCoincident(flat, 4), 4);  // the sliver's far edge in each view
  // Three faces in full view: no piece lies on another.
  ASSERT_EQ(Render(common + " --azimuth 30:60 --elevation 25:45 -o " + open), "");
  EXPECT_EQ(CountCoincident(open, 4), 0);
}

}  // namespace
}  // namespace tribors::tools
