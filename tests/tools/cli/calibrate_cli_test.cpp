// `tribors calibrate` as a command, in-process: the file it writes, its JSON and overlays, and
// one-line errors for bad options and unusable image sets (the fit itself: calibrate_test).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/support/run_subcommand.hpp"
#include "tests/support/test_paths.hpp"
#include "tests/support/visp_grid.hpp"
#include "tools/calibrate/calibrate.hpp"
#include "tools/cli/commands.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/error.hpp"

namespace tribors::tools {
namespace {

constexpr int kW = 640, kH = 480;

/// Runs `tribors calibrate ARGS` in-process; "" on success, else the error message. *out gets
/// what it printed.
std::string RunCalibrate(const std::string& args, std::string* out = nullptr) {
  std::string printed, warnings;
  const std::string err =
      test::RunSubcommand(AddCalibrateCommand, "calibrate " + args, &printed, &warnings);
  if (out) *out = printed;
  return err;
}

TEST(CalibrateCli, TheVispCircleGridImagesGiveALoadableFileJsonAndOverlays) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  const CalibrationFit fit = test::VispGridFit();
  ASSERT_EQ(fit.view_rms_px.size(), 4u);

  // The command writes a calibration file that loads, with a comment naming what it came from.
  const std::string out = test::TempDir() + "/grid36.yaml";
  ASSERT_EQ(
      RunCalibrate(test::VispGrid(1) + " " + test::VispGrid(2) + " " + test::VispGrid(3) + " " +
                   test::VispGrid(4) + " --target circles --grid 6x6 --spacing 0.03 -o " + out),
      "");
  const Camera loaded = LoadCalibration(out);
  EXPECT_NEAR(loaded.fx(), fit.camera.fx(), 1e-9);
  EXPECT_NEAR(loaded.cy(), fit.camera.cy(), 1e-9);
  EXPECT_NEAR(loaded.distortion().k2, fit.camera.distortion().k2, 1e-12);
  std::ifstream f(out);
  std::stringstream text;
  text << f.rdbuf();
  EXPECT_NE(text.str().find("# tribors calibrate: 4 views of a 6x6 circles"), std::string::npos)
      << text.str();

  // --json: the per-image errors and the camera; --overlay: one PNG per image used.
  const std::string overlays = test::TempDir() + "/grid36_overlays";
  std::filesystem::remove_all(overlays);
  std::string printed;
  ASSERT_EQ(
      RunCalibrate(test::VispGrid(1) + " " + test::VispGrid(2) + " " + test::VispGrid(3) + " " +
                       test::VispGrid(4) + " " + test::VispPath("mbt/cube/image0000.pgm") +
                       " --target circles --grid 6x6 --spacing 0.03 --json --overlay " + overlays +
                       " -o " + out,
                   &printed),
      "");
  const auto j = nlohmann::json::parse(printed);
  EXPECT_EQ(j["views"], 4);
  ASSERT_EQ(j["images"].size(), 5u);
  EXPECT_EQ(j["images"][4]["found"], false);  // the cube frame has no grid
  EXPECT_FALSE(j["images"][4].contains("rms_px"));
  for (int i = 0; i < 4; ++i)
    EXPECT_NEAR(j["images"][i]["rms_px"].get<double>(), fit.view_rms_px[i], 1e-3);
  EXPECT_NEAR(j["camera"]["fx"].get<double>(), fit.camera.fx(), 1e-9);
  EXPECT_NEAR(j["sigma"]["cx"].get<double>(), fit.sigma[2], 1e-9);
  EXPECT_NEAR(j["rms_px"].get<double>(), fit.rms_px, 1e-3);
  EXPECT_TRUE(j["suspect_images"].empty());
  for (int i = 1; i <= 4; ++i) {
    const cv::Mat o = cv::imread(overlays + "/grid36-0" + std::to_string(i) + ".png");
    EXPECT_EQ(o.size(), cv::Size(kW, kH)) << i;
  }
  EXPECT_FALSE(std::filesystem::exists(overlays + "/image0000.png"));
}

TEST(CalibrateCli, BadOptionsAndUnusableImagesGiveOneLineErrors) {
  const std::string out = " -o " + test::TempDir() + "/bad.yaml";
  const std::string ok = " --target circles --grid 6x6 --spacing 0.03" + out;
  const std::string g = test::VispGrid(1) + " " + test::VispGrid(2) + " " + test::VispGrid(3);
  const std::pair<std::string, std::string> cases[] = {
      {g + " --target checkerboard --grid 6x6 --spacing 0.03" + out, "checkerboard"},
      {g + " --target circles --grid 6 --spacing 0.03" + out, "--grid"},
      {g + " --target circles --grid 6x --spacing 0.03" + out, "'6x'"},
      {g + " --target circles --grid 6x6x2 --spacing 0.03" + out, "'6x6x2'"},
      {g + " --target circles --grid 2x6 --spacing 0.03" + out, "'2x6'"},
      {g + " --target circles --grid 6x65 --spacing 0.03" + out, "'6x65'"},
      {g + " --target circles --grid 6x6 --spacing 0" + out, "--spacing"},
      {g + " --target circles --grid 6x6 --spacing -0.03" + out, "--spacing"},
      {g + " /nonexistent.pgm" + ok, "/nonexistent.pgm"},
      // The right images, the wrong grid: found in none of them.
      {g + " --target circles --grid 7x6 --spacing 0.03" + out, "found in 0 of 3 images"},
      // Two views are not enough.
      {test::VispGrid(1) + " " + test::VispGrid(2) + ok, "found in 2 of 2 images"},
      {g + " " + test::VispPath("mbt/cube/image0000.pgm") + ok, ""},  // a fourth without: fine
  };
  for (const auto& [args, expected] : cases) {
    const std::string err = RunCalibrate(args);
    if (expected.empty()) {
      EXPECT_EQ(err, "") << args;
      continue;
    }
    EXPECT_NE(err.find(expected), std::string::npos) << args << " -> " << err;
    EXPECT_EQ(err.find('\n'), std::string::npos) << err;
  }
  // Images of another size than the first.
  const std::string small = test::TempDir() + "/small.pgm";
  cv::imwrite(small, cv::Mat(240, 320, CV_8UC1, cv::Scalar(128)));
  const std::string err = RunCalibrate(g + " " + small + ok);
  EXPECT_NE(err.find(small + ": image is 320x240, the first image"), std::string::npos) << err;
  // An unwritable output.
  EXPECT_NE(
      RunCalibrate(g + " --target circles --grid 6x6 --spacing 0.03 -o /nonexistent/dir/c.yaml")
          .find("/nonexistent/dir/c.yaml"),
      std::string::npos);
}

}  // namespace
}  // namespace tribors::tools
