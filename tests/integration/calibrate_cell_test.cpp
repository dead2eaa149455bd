// `tribors calibrate-cell` end to end, in-process: synthetic images of a chessboard lying at a
// known place in the cell give a `[cell]` table that tribors-cell's own config parser reads, and
// with it the cell reports a part's pose in cell coordinates; bad options and unusable images
// give one-line errors. (The board's numbering and the pose fit: calibrate_test.) Under
// tests/integration, not tests/firmware: it runs no threads of ours (OpenCV's TBB workers in the
// chessboard detector are all it starts), so the ThreadSanitizer run of the cell's tests
// (tools/run-tsan.sh) has nothing to check in it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "firmware/cell.hpp"
#include "firmware/cell_config.hpp"
#include "tests/support/run_subcommand.hpp"
#include "tests/support/target_render.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/cli/commands.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools {
namespace {

constexpr double kDeg = std::numbers::pi / 180;

/// Runs `tribors calibrate-cell ARGS` in-process; "" on success, else the error message. *out
/// gets what it printed, *warnings what went to stderr.
std::string RunCalibrateCell(const std::string& args, std::string* out = nullptr,
                             std::string* warnings = nullptr) {
  std::string printed, stderr_text;
  const std::string err = test::RunSubcommand(AddCalibrateCellCommand, "calibrate-cell " + args,
                                              &printed, &stderr_text);
  if (out) *out = printed;
  if (warnings) *warnings = stderr_text;
  return err;
}

Eigen::Matrix3d Rpy(double rx, double ry, double rz) {
  return (Eigen::AngleAxisd(rz * kDeg, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(ry * kDeg, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rx * kDeg, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

/// The scene: a 9x6 board of 25 mm squares seen tilted 30 degrees from 0.55 m; in the cell its
/// origin lies at (400, -100, 20) mm, its frame turned by rpy (180, 0, 90) (z up, x along the
/// cell's y).
struct Scene {
  Target target{TargetKind::kChessboard, 9, 6, 0.025};
  Pose camera_from_target = test::TargetView(target, 30, 8, -20, {0.02, 0.01, 0.55});
  Pose cell_from_target{Rpy(180, 0, 90), {0.4, -0.1, 0.02}};
  std::string dir = test::TempDir() + "/calibrate_cell";
  std::string camera = dir + "/camera.yaml";
  std::vector<std::string> images;

  Scene() {
    std::filesystem::create_directories(dir);
    SaveCalibration(camera, test::TrueCamera());
    static const std::vector<Eigen::Vector3d> rays = test::PixelRays(test::TrueCamera());
    for (int i = 0; i < 3; ++i) {
      images.push_back(dir + "/board" + std::to_string(i) + ".pgm");
      cv::imwrite(images.back(), test::RenderPlane(rays, camera_from_target,
                                                   test::TargetPattern(target), 200 + i));
    }
  }
  [[nodiscard]] std::string Images() const {
    std::string s;
    for (const std::string& i : images)
      s += i + " ";
    return s;
  }
};

const Scene& TheScene() {
  static const Scene scene;
  return scene;
}

TEST(CalibrateCellCli, TheTableItWritesPutsTheCellsPosesInCellCoordinates) {
  const Scene& s = TheScene();
  const std::string out = s.dir + "/cell.toml", overlays = s.dir + "/overlays";
  std::filesystem::remove_all(overlays);
  std::string printed, warnings;
  ASSERT_EQ(RunCalibrateCell(s.Images() + "--camera " + s.camera +
                                 " --grid 9x6 --spacing 0.025 --target-xyz 0.4,-0.1,0.02 "
                                 "--target-rpy 180,0,90 --json -o " +
                                 out + " --overlay " + overlays,
                             &printed, &warnings),
            "");
  EXPECT_EQ(warnings, "");
  const auto j = nlohmann::json::parse(printed);
  EXPECT_EQ(j["views"], 3);
  EXPECT_LT(j["rms_px"].get<double>(), 0.15);
  EXPECT_TRUE(j["moved_images"].empty());
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(j["images"][i]["used"], true);
    EXPECT_TRUE(std::filesystem::exists(overlays + "/board" + std::to_string(i) + ".png")) << i;
  }

  // The file: a comment, then a [cell] table that tribors-cell's parser takes as it is.
  std::ifstream f(out);
  std::stringstream text;
  text << f.rdbuf();
  EXPECT_EQ(text.str().rfind("# tribors calibrate-cell: 3 image(s) of a 9x6 chessboard", 0), 0u)
      << text.str();
  EXPECT_NE(text.str().find(j["config_line"].get<std::string>()), std::string::npos);
  const std::string config = std::string("[camera]\nuri = \"v4l2:/dev/video0\"\n[calibration]\n") +
                             "file = \"cam.yaml\"\n[model]\nfiles = [\"a.trbm\"]\n" + text.str();
  cell::CellConfig c;
  std::string error;
  ASSERT_TRUE(cell::ParseCellConfig(config, "cell.toml", "/cfg", &c, &error)) << error;

  // The camera's own pose in the cell.
  const Pose want = s.cell_from_target * s.camera_from_target.inverse();
  Eigen::Matrix3d R;
  for (int i = 0; i < 9; ++i)
    R(i / 3, i % 3) = c.camera_to_cell_R[static_cast<std::size_t>(i)];
  const Eigen::Vector3d t(c.camera_to_cell_t[0], c.camera_to_cell_t[1], c.camera_to_cell_t[2]);
  std::printf("camera in the cell: off by %.3f mm, %.4f deg\n", 1000 * (t - want.t).norm(),
              RotationAngle(R, want.R) / kDeg);
  EXPECT_LT((t - want.t).norm(), 0.0005);
  EXPECT_LT(RotationAngle(R, want.R) / kDeg, 0.05);

  // A part lying in the cell at (450, -50, 20) mm, turned by rpy (180, 0, 120), as the camera
  // sees it; the cell reports it where it lies.
  const Pose cell_from_part{Rpy(180, 0, 120), {0.45, -0.05, 0.02}};
  const Pose camera_from_part =
      s.camera_from_target * s.cell_from_target.inverse() * cell_from_part;
  double pr[9], pt[3];
  for (int i = 0; i < 9; ++i)
    pr[i] = camera_from_part.R(i / 3, i % 3);
  for (int i = 0; i < 3; ++i)
    pt[i] = camera_from_part.t(i);
  const cell::CellPose p = cell::ToCellPose(c.camera_to_cell_R, c.camera_to_cell_t, pr, pt);
  std::printf("part in the cell: %.3f %.3f %.3f mm, %.3f %.3f %.3f deg\n", p.x_mm, p.y_mm, p.z_mm,
              p.rx_deg, p.ry_deg, p.rz_deg);
  EXPECT_NEAR(p.x_mm, 450, 0.5);
  EXPECT_NEAR(p.y_mm, -50, 0.5);
  EXPECT_NEAR(p.z_mm, 20, 0.5);
  EXPECT_NEAR(std::abs(p.rx_deg), 180, 0.05);  // +-180 are one angle
  EXPECT_NEAR(p.ry_deg, 0, 0.05);
  EXPECT_NEAR(p.rz_deg, 120, 0.05);

  // The text report names the camera's place and prints the same table line.
  ASSERT_EQ(RunCalibrateCell(s.Images() + "--camera " + s.camera +
                                 " --grid 9x6 --spacing 0.025 --target-xyz 0.4,-0.1,0.02 "
                                 "--target-rpy 180,0,90",
                             &printed),
            "");
  EXPECT_NE(printed.find("3 of 3 images used"), std::string::npos) << printed;
  EXPECT_NE(printed.find("camera in the cell: x "), std::string::npos) << printed;
  EXPECT_NE(printed.find("[cell]\n" + j["config_line"].get<std::string>()), std::string::npos)
      << printed;
}

TEST(CalibrateCellCli, BadOptionsAndUnusableImagesGiveOneLineErrors) {
  const Scene& s = TheScene();
  const std::string cam = " --camera " + s.camera;
  const std::string ok = cam + " --grid 9x6 --spacing 0.025";
  const std::string cube = test::VispPath("mbt/cube/image0000.pgm");
  const std::pair<std::string, std::string> cases[] = {
      {s.Images() + cam + " --grid 9x6 --spacing 0", "--spacing"},
      {s.Images() + cam + " --grid 9 --spacing 0.025", "--grid"},
      {s.Images() + ok + " --target-xyz 1,2", "--target-xyz: expected three numbers"},
      {s.Images() + ok + " --target-xyz 1,2,3,4", "'1,2,3,4'"},
      {s.Images() + ok + " --target-xyz 1,x,3", "'1,x,3'"},
      {s.Images() + ok + " --target-rpy 0,0,400", "--target-rpy"},
      {s.Images() + " --camera /nonexistent.yaml --grid 9x6 --spacing 0.025", "/nonexistent.yaml"},
      {"/nonexistent.pgm" + ok, "/nonexistent.pgm"},
      // The right images, the wrong grid: found in none.
      {s.Images() + cam + " --grid 7x6 --spacing 0.025", "no 7x6 chessboard found"},
      // A board that looks the same after a half turn.
      {s.Images() + cam + " --grid 8x6 --spacing 0.025", "--grid: expected cols + rows odd"},
      {s.Images() + ok + " -o /nonexistent/dir/cell.toml", "/nonexistent/dir/cell.toml"},
      {s.Images() + cube + ok, ""},  // an image without the board is left out
  };
  for (const auto& [args, expected] : cases) {
    std::string printed;
    const std::string err = RunCalibrateCell(args, &printed);
    if (expected.empty()) {
      EXPECT_EQ(err, "") << args;
      EXPECT_NE(printed.find(cube + ": not used: no 9x6 chessboard found"), std::string::npos)
          << printed;
      continue;
    }
    EXPECT_NE(err.find(expected), std::string::npos) << args << " -> " << err;
    EXPECT_EQ(err.find('\n'), std::string::npos) << err;
  }
  // An image of another size than the calibration.
  const std::string small = s.dir + "/small.pgm";
  cv::imwrite(small, cv::Mat(240, 320, CV_8UC1, cv::Scalar(128)));
  const std::string err = RunCalibrateCell(s.Images() + small + ok);
  EXPECT_NE(err.find(small + ": image is 320x240, the calibration"), std::string::npos) << err;

  // The board pushed 3 mm between the images: a warning naming the image that moved.
  static const std::vector<Eigen::Vector3d> rays = test::PixelRays(test::TrueCamera());
  Pose pushed = s.camera_from_target;
  pushed.t += pushed.R * Eigen::Vector3d(0.003, 0, 0);
  const std::string moved = s.dir + "/moved.pgm";
  cv::imwrite(moved, test::RenderPlane(rays, pushed, test::TargetPattern(s.target), 300));
  std::string warnings;
  ASSERT_EQ(RunCalibrateCell(s.Images() + moved + ok, nullptr, &warnings), "");
  EXPECT_NE(warnings.find(moved + " disagrees with the other images"), std::string::npos)
      << warnings;
  EXPECT_EQ(warnings.find(s.images[0]), std::string::npos) << warnings;
}

}  // namespace
}  // namespace tribors::tools
