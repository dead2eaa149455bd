// `tribors calibrate IMAGE... --target chessboard|circles --grid COLSxROWS --spacing L -o FILE`:
// the camera's intrinsics from images of a planar target, written as the OpenCV YAML calibration
// that `tribors` and `tribors-cell` read. Prints per image whether the target was found and its
// reprojection error, then the camera, the overall RMS error and one-sigma uncertainties.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tools/calibrate/calibrate.hpp"
#include "tools/cli/commands.hpp"
#include "tools/cli/result_json.hpp"
#include "tools/cli/target_options.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/common/image_io.hpp"
#include "tools/render/view_options.hpp"

namespace tribors::tools {
namespace {

struct CalibrateArgs {
  std::vector<std::string> images;
  std::string target = "chessboard";
  std::string grid;
  double spacing = 0;
  std::string out;
  std::string overlay;
  bool json = false;
  CalibrateOptions options;
};

void RunCalibrate(const CalibrateArgs& a) {
  const Target target = ParseTargetOptions(a.target, a.grid, a.spacing);
  if (const std::string* image = RepeatedFile(a.images))
    BadOption("images", *image, "each image once (a repeated view fakes precision)");
  if (const std::string* in = SameFileAsAny(a.out, a.images))
    BadOption("-o", a.out, "a file other than the input image " + *in);
  if (const std::string why = OutputFileProblem(a.out); !why.empty())
    BadOption("-o", a.out, "a calibration file to write (" + why + ")");
  if (const std::string clash = OverlayNameClash(a.overlay, a.images); !clash.empty())
    BadOption("--overlay", a.overlay,
              "a directory where each image gets its own overlay (" + clash + ")");
  if (!a.overlay.empty())
    if (const std::string why = OutputDirProblem(a.overlay); !why.empty())
      BadOption("--overlay", a.overlay, "a directory for the overlays (" + why + ")");
  const std::string grid = std::to_string(target.cols) + "x" + std::to_string(target.rows);
  std::vector<std::vector<cv::Point2f>> views;
  std::vector<std::size_t> view_image;  // index into a.images
  std::vector<cv::Mat> view_grey;       // with --overlay: the images of the views
  std::vector<bool> found(a.images.size(), false);
  cv::Size size;
  for (std::size_t i = 0; i < a.images.size(); ++i) {
    const std::string& path = a.images[i];
    const cv::Mat grey = ReadGrey(path);
    if (i == 0) size = grey.size();
    if (grey.size() != size)
      throw InputError(Where(path, 0,
                             "image is " + std::to_string(grey.cols) + "x" +
                                 std::to_string(grey.rows) + ", the first image (" + a.images[0] +
                                 ") is " + std::to_string(size.width) + "x" +
                                 std::to_string(size.height) + ": one camera, one image size"));
    std::vector<cv::Point2f> points;
    if (FindTarget(grey, target, &points)) {
      found[i] = true;
      views.push_back(std::move(points));
      view_image.push_back(i);
      if (!a.overlay.empty()) view_grey.push_back(grey);  // for the overlays, not read twice
    }
  }
  if (views.size() < 3)
    throw InputError("the " + grid + " " + TargetKindName(target.kind) + " was found in " +
                     std::to_string(views.size()) + " of " + std::to_string(a.images.size()) +
                     " images; calibration needs it in at least 3 (better 10 or more, tilted "
                     "differently and covering the image corners)");
  const CalibrationFit fit = CalibrateIntrinsics(views, target, size, a.options);
  const Camera& cam = fit.camera;

  std::vector<std::string> suspects;
  for (const std::size_t k : SuspectViews(fit))
    suspects.push_back(a.images[view_image[k]]);
  nlohmann::ordered_json per_image = nlohmann::ordered_json::array();
  std::size_t v = 0;
  for (std::size_t i = 0; i < a.images.size(); ++i) {
    nlohmann::ordered_json row = {{"image", a.images[i]}, {"found", bool(found[i])}};
    if (found[i]) row["rms_px"] = RoundTo(fit.view_rms_px[v++], 1e-4);
    per_image.push_back(row);
  }

  char comment[160];
  std::snprintf(comment, sizeof comment,
                "tribors calibrate: %zu views of a %s %s, RMS reprojection error %.3f px",
                views.size(), grid.c_str(), TargetKindName(target.kind), fit.rms_px);
  SaveCalibration(a.out, cam, comment);

  if (!a.overlay.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.overlay, ec);
    for (std::size_t k = 0; k < views.size(); ++k) {
      const std::string& path = a.images[view_image[k]];
      WriteImage(OverlayPath(a.overlay, path),
                 DrawTargetOverlay(view_grey[k], views[k],
                                   ProjectTarget(target, cam, fit.camera_from_target[k])));
    }
  }

  const Distortion& d = cam.distortion();
  if (a.json) {
    nlohmann::ordered_json j = {
        {"target", TargetKindName(target.kind)},
        {"grid", {target.cols, target.rows}},
        {"spacing", target.spacing},
        {"images", per_image},
        {"views", views.size()},
        {"camera",
         {{"width", cam.width()},
          {"height", cam.height()},
          {"fx", cam.fx()},
          {"fy", cam.fy()},
          {"cx", cam.cx()},
          {"cy", cam.cy()},
          {"distortion", {d.k1, d.k2, d.p1, d.p2, d.k3}}}},
        {"sigma",
         {{"fx", fit.sigma[0]},
          {"fy", fit.sigma[1]},
          {"cx", fit.sigma[2]},
          {"cy", fit.sigma[3]},
          {"distortion", {fit.sigma[4], fit.sigma[5], fit.sigma[6], fit.sigma[7], fit.sigma[8]}}}},
        {"rms_px", RoundTo(fit.rms_px, 1e-4)},
        {"suspect_images", suspects},
        {"output", a.out}};
    std::printf("%s\n", JsonLine(j).c_str());
  } else {
    for (const auto& row : per_image) {
      const std::string image = row["image"];
      if (row["found"])
        std::printf("%s: found, RMS %.3f px\n", image.c_str(), row["rms_px"].get<double>());
      else
        std::printf("%s: no %s %s found\n", image.c_str(), grid.c_str(),
                    TargetKindName(target.kind));
    }
    std::printf("%zu of %zu images used; RMS reprojection error %.3f px\n", views.size(),
                a.images.size(), fit.rms_px);
    std::printf("fx %.2f +- %.2f  fy %.2f +- %.2f  cx %.2f +- %.2f  cy %.2f +- %.2f px\n", cam.fx(),
                fit.sigma[0], cam.fy(), fit.sigma[1], cam.cx(), fit.sigma[2], cam.cy(),
                fit.sigma[3]);
    std::printf("k1 %.5f  k2 %.5f  p1 %.6f  p2 %.6f  k3 %.5f\n", d.k1, d.k2, d.p1, d.p2, d.k3);
    std::printf("written to %s\n", a.out.c_str());
  }
  std::fflush(stdout);
  for (const std::string& s : suspects)
    std::fprintf(stderr,
                 "tribors: warning: %s: its reprojection error is over %.0f x the median view's "
                 "(the target moved, blurred or was mis-detected): calibrate without it\n",
                 s.c_str(), kSuspectViewFactor);
  if (fit.rms_px > kHighRmsPx)
    std::fprintf(stderr,
                 "tribors: warning: RMS reprojection error %.2f px is high (above %.1f px): check "
                 "--grid and --spacing and the per-image errors\n",
                 fit.rms_px, kHighRmsPx);
}

}  // namespace

void AddCalibrateCommand(CLI::App& app) {
  auto args = std::make_shared<CalibrateArgs>();
  CLI::App* cmd = app.add_subcommand(
      "calibrate",
      "Camera intrinsics from images of a chessboard or circle grid, written as an OpenCV YAML "
      "calibration");
  cmd->add_option("images", args->images, "grey images of the target, one camera, one size")
      ->required();
  cmd->add_option("--target", args->target,
                  "chessboard (--grid counts inner corners) or circles (a symmetric grid of dark "
                  "circles on a light ground)")
      ->capture_default_str();
  cmd->add_option("--grid", args->grid, "COLSxROWS: points per row x rows, e.g. 9x6")->required();
  cmd->add_option("--spacing", args->spacing,
                  "distance between neighbouring points (chessboard: square size; circles: centre "
                  "distance), in the unit the poses should use (m)")
      ->required();
  cmd->add_option("-o,--output", args->out, "calibration file to write (.yaml)")->required();
  cmd->add_option("--overlay", args->overlay,
                  "directory for overlays: the found points (green) and their reprojection "
                  "(red), one PNG per image used");
  cmd->add_flag("--json", args->json, "one JSON object instead of the text report");
  cmd->add_flag("--fit-k3", args->options.fit_k3,
                "also fit the third radial coefficient (wide-angle lenses, many views)");
  cmd->add_flag("--fix-aspect", args->options.fix_aspect, "fx = fy (square pixels)");
  cmd->add_flag("--zero-tangential", args->options.zero_tangential,
                "no tangential distortion (p1 = p2 = 0)");
  cmd->callback([args]() { RunCalibrate(*args); });
}

}  // namespace tribors::tools
