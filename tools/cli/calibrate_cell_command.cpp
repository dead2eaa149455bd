// `tribors calibrate-cell IMAGE... --camera CALIB.yaml --grid COLSxROWS --spacing L [-o FILE]`:
// the pose of a fixed camera in the cell frame, from images of a chessboard lying at a known
// place in the cell, as the `[cell] camera_to_cell` entry of the tribors-cell configuration (which
// turns every pose the cell sends to the PLC into cell coordinates). The board's frame: origin at
// the inner corner next to its dark corner square, x along its rows of COLS corners, y along its
// columns of ROWS corners, z into the board (calibrate.hpp, OrientChessboard). Where that frame
// lies in the cell: --target-xyz and --target-rpy (default: the board's frame is the cell frame).
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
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

struct CalibrateCellArgs {
  std::vector<std::string> images;
  std::string camera;
  std::string grid;
  double spacing = 0;
  std::string target_xyz = "0,0,0";
  std::string target_rpy = "0,0,0";
  std::string out;
  std::string overlay;
  bool json = false;
};

constexpr double kDeg = std::numbers::pi / 180.0;

/// "A,B,C": three finite numbers within [-limit, limit].
Eigen::Vector3d ParseTriple(const std::string& option, const std::string& value, double limit,
                            const std::string& unit) {
  const std::string expected =
      "three numbers A,B,C within +-" + std::to_string(int(limit)) + " " + unit;
  Eigen::Vector3d v;
  std::size_t from = 0;
  for (int i = 0; i < 3; ++i) {
    const std::size_t comma = value.find(',', from);
    if ((i < 2) != (comma != std::string::npos)) BadOption(option, value, expected);
    const std::string part = value.substr(from, i < 2 ? comma - from : std::string::npos);
    v(i) = ParseNumber(option, value, part, expected);
    if (std::abs(v(i)) > limit) BadOption(option, value, expected);
    from = comma + 1;
  }
  return v;
}

/// The `[cell]` table line, R row-major to 12 decimals (the config wants R orthonormal to 1e-6).
std::string CellLine(const Pose& camera_to_cell) {
  std::string r, t;
  char buf[40];
  for (int i = 0; i < 9; ++i) {
    std::snprintf(buf, sizeof buf, "%s%.12f", i ? ", " : "", camera_to_cell.R(i / 3, i % 3));
    r += buf;
  }
  for (int i = 0; i < 3; ++i) {
    std::snprintf(buf, sizeof buf, "%s%.9f", i ? ", " : "", camera_to_cell.t(i));
    t += buf;
  }
  return "camera_to_cell = { R = [" + r + "], t = [" + t + "] }";
}

nlohmann::ordered_json PoseJson(const Pose& p) {
  nlohmann::ordered_json R = nlohmann::ordered_json::array();
  for (int i = 0; i < 9; ++i)
    R.push_back(p.R(i / 3, i % 3));
  return {{"R", R}, {"t", {p.t.x(), p.t.y(), p.t.z()}}};
}

/// The overlay: found corners, their reprojection at the common pose, and the board's axes
/// (x red, y green, z blue, three squares long) from its origin.
cv::Mat DrawCellOverlay(const cv::Mat& grey, const std::vector<cv::Point2f>& found,
                        const Target& target, const Camera& cam, const Pose& camera_from_target) {
  const Eigen::Vector3d r = camera_from_target.rvec(), t = camera_from_target.t;
  cv::Mat bgr = DrawTargetOverlay(grey, found, ProjectTarget(target, cam, camera_from_target));
  cv::drawFrameAxes(bgr, CameraMatrix(cam), DistortionVector(cam), cv::Vec3d(r.x(), r.y(), r.z()),
                    cv::Vec3d(t.x(), t.y(), t.z()), static_cast<float>(3 * target.spacing), 2);
  return bgr;
}

void RunCalibrateCell(const CalibrateCellArgs& a) {
  const Target target = ParseTargetOptions("chessboard", a.grid, a.spacing);
  std::vector<std::string> inputs = a.images;
  inputs.push_back(a.camera);
  if (const std::string* in = SameFileAsAny(a.out, inputs))
    BadOption("-o", a.out, "a file other than the input " + *in);
  if (!a.out.empty())
    if (const std::string why = OutputFileProblem(a.out); !why.empty())
      BadOption("-o", a.out, "a file to write (" + why + ")");
  if (const std::string clash = OverlayNameClash(a.overlay, a.images); !clash.empty())
    BadOption("--overlay", a.overlay,
              "a directory where each image gets its own overlay (" + clash + ")");
  if (const std::string* image = RepeatedFile(a.images))
    BadOption("images", *image, "each image once (a repeated view fakes precision)");
  if (!a.overlay.empty())
    if (const std::string why = OutputDirProblem(a.overlay); !why.empty())
      BadOption("--overlay", a.overlay, "a directory for the overlays (" + why + ")");
  if ((target.cols + target.rows) % 2 == 0)
    BadOption("--grid", a.grid,
              "cols + rows odd (e.g. 9x6): a board with cols + rows even looks the same after a "
              "half turn, so where its origin is cannot be told");
  const Eigen::Vector3d xyz = ParseTriple("--target-xyz", a.target_xyz, 100, "m");
  const Eigen::Vector3d rpy = ParseTriple("--target-rpy", a.target_rpy, 360, "deg");
  const Pose cell_from_target{RotationFromRpyDeg(rpy), xyz};
  const Camera cam = LoadCalibration(a.camera);
  const std::string grid = std::to_string(target.cols) + "x" + std::to_string(target.rows);

  struct Row {
    std::string image;
    bool used = false;
    std::string reason;  // why it is not used
    std::size_t view = 0;
  };
  std::vector<Row> rows;
  std::vector<std::vector<cv::Point2f>> views;
  std::vector<cv::Mat> view_grey;  // with --overlay
  for (const std::string& path : a.images) {
    const cv::Mat grey = ReadGrey(path);
    if (const std::string size = ImageSizeMismatch(grey, cam); !size.empty())
      throw InputError(Where(path, 0, size + " (" + a.camera + ")"));
    Row row;
    row.image = path;
    std::vector<cv::Point2f> points;
    if (!FindTarget(grey, target, &points)) {
      row.reason = "no " + grid + " chessboard found";
    } else if (!OrientChessboard(grey, target, &points, &row.reason)) {
      // row.reason says why
    } else {
      row.used = true;
      row.view = views.size();
      views.push_back(std::move(points));
      if (!a.overlay.empty()) view_grey.push_back(grey);
    }
    rows.push_back(row);
  }
  if (views.empty())  // the images option is required: rows is not empty
    throw InputError("no image gives the " + grid + " chessboard's pose (" + a.images.front() +
                     ": " + rows.front().reason + ")");
  const TargetFit fit = LocateTarget(views, target, cam);
  const Pose camera_to_cell = cell_from_target * fit.camera_from_target.inverse();
  const Eigen::Vector3d cam_rpy = RpyDegFromRotation(camera_to_cell.R);
  const Eigen::Vector3d cam_mm = camera_to_cell.t * 1000.0;
  // The noise sigmas of the camera's position, turned into the cell's axes.
  const Eigen::Vector3d sigma_mm =
      (cell_from_target.R * fit.camera_position_covariance * cell_from_target.R.transpose())
          .diagonal()
          .cwiseMax(0)
          .cwiseSqrt() *
      1000.0;
  std::vector<std::string> moved;
  for (const std::size_t v : fit.moved_views)
    for (const Row& row : rows)
      if (row.used && row.view == v) moved.push_back(row.image);
  const double distance = fit.camera_from_target.t.norm();
  // The cell's config takes camera_to_cell.t within 100 m: farther, --spacing is most likely
  // not in metres (25 for 25 mm squares put the camera 368 m away).
  if (!(camera_to_cell.t.norm() <= 100.0) || !(distance <= 100.0))
    throw InputError("the board comes out " + std::to_string(distance) +
                     " m from the camera, the camera " + std::to_string(camera_to_cell.t.norm()) +
                     " m from the cell's origin (at most 100 m): is --spacing in metres (0.025 "
                     "for 25 mm squares)?");
  const double tilt_deg = std::acos(std::clamp(fit.camera_from_target.R(2, 2), -1.0, 1.0)) / kDeg;

  char comment[400];
  std::snprintf(comment, sizeof comment,
                "# tribors calibrate-cell: %zu image(s) of a %s chessboard (spacing %g), RMS "
                "reprojection error %.3f px, its origin %.0f mm from the camera\n"
                "# camera position sigma %.2f %.2f %.2f mm, rotation sigma %.3f deg (image noise "
                "only)\n",
                views.size(), grid.c_str(), target.spacing, fit.rms_px, distance * 1000,
                sigma_mm.x(), sigma_mm.y(), sigma_mm.z(), fit.sigma_rotation_deg);
  const std::string line = CellLine(camera_to_cell);
  if (!a.out.empty()) {
    std::ofstream f(a.out);
    f << comment << "[cell]\n" << line << "\n";
    f.close();
    if (!f) throw InputError(Where(a.out, 0, "cannot write the file"));
  }
  if (!a.overlay.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.overlay, ec);
    for (const Row& row : rows)
      if (row.used)
        WriteImage(OverlayPath(a.overlay, row.image),
                   DrawCellOverlay(view_grey[row.view], views[row.view], target, cam,
                                   fit.camera_from_target));
  }

  if (a.json) {
    nlohmann::ordered_json images = nlohmann::ordered_json::array();
    for (const Row& row : rows) {
      nlohmann::ordered_json j = {{"image", row.image}, {"used", row.used}};
      if (row.used) {
        j["rms_px"] = RoundTo(fit.view_rms_px[row.view], 1e-4);
        j["own_rms_px"] = RoundTo(fit.view_own_rms_px[row.view], 1e-4);
        const cv::Point2f o = views[row.view].front();
        j["origin_px"] = {RoundTo(o.x, 0.01), RoundTo(o.y, 0.01)};
      } else {
        j["reason"] = row.reason;
      }
      images.push_back(j);
    }
    nlohmann::ordered_json c = PoseJson(camera_to_cell);
    c["rpy_deg"] = {cam_rpy.x(), cam_rpy.y(), cam_rpy.z()};
    const nlohmann::ordered_json j = {
        {"grid", {target.cols, target.rows}},
        {"spacing", target.spacing},
        {"images", images},
        {"views", views.size()},
        {"rms_px", RoundTo(fit.rms_px, 1e-4)},
        {"camera_from_target", PoseJson(fit.camera_from_target)},
        {"camera_to_cell", c},
        {"sigma",
         {{"camera_position_mm", {sigma_mm.x(), sigma_mm.y(), sigma_mm.z()}},
          {"rotation_deg", fit.sigma_rotation_deg}}},
        {"origin_distance_m", distance},
        {"board_tilt_deg", tilt_deg},
        {"moved_images", moved},
        {"config_line", line},
        {"output", a.out}};
    std::printf("%s\n", JsonLine(j).c_str());
  } else {
    for (const Row& row : rows) {
      if (!row.used) {
        std::printf("%s: not used: %s\n", row.image.c_str(), row.reason.c_str());
        continue;
      }
      const cv::Point2f o = views[row.view].front();
      std::printf("%s: RMS %.3f px (%.3f px at its own pose), origin at (%.1f, %.1f) px\n",
                  row.image.c_str(), fit.view_rms_px[row.view], fit.view_own_rms_px[row.view], o.x,
                  o.y);
    }
    std::printf(
        "%zu of %zu images used; RMS reprojection error %.3f px; the board's origin %.1f mm from "
        "the camera, tilted %.1f deg from face-on\n",
        views.size(), a.images.size(), fit.rms_px, distance * 1000, tilt_deg);
    std::printf(
        "camera in the cell: x %.2f y %.2f z %.2f mm (sigma %.2f %.2f %.2f), rx %.3f ry "
        "%.3f rz %.3f deg (sigma %.3f)\n",
        cam_mm.x(), cam_mm.y(), cam_mm.z(), sigma_mm.x(), sigma_mm.y(), sigma_mm.z(), cam_rpy.x(),
        cam_rpy.y(), cam_rpy.z(), fit.sigma_rotation_deg);
    std::printf("[cell]\n%s\n", line.c_str());
    if (!a.out.empty()) std::printf("written to %s\n", a.out.c_str());
  }
  std::fflush(stdout);
  for (const std::string& s : moved)
    std::fprintf(stderr,
                 "tribors: warning: %s disagrees with the other images: the board or the camera "
                 "moved between them; use images of one placement\n",
                 s.c_str());
  if (fit.rms_px > kHighRmsPx)
    std::fprintf(stderr,
                 "tribors: warning: RMS reprojection error %.2f px is high (above %.1f px): check "
                 "--grid, --spacing and the camera calibration\n",
                 fit.rms_px, kHighRmsPx);
}

}  // namespace

void AddCalibrateCellCommand(CLI::App& app) {
  auto args = std::make_shared<CalibrateCellArgs>();
  CLI::App* cmd = app.add_subcommand(
      "calibrate-cell",
      "The camera's pose in the cell from images of a chessboard lying at a known place, as the "
      "[cell] camera_to_cell entry of the tribors-cell configuration");
  cmd->add_option("images", args->images,
                  "grey images of the chessboard, from the fixed camera, neither moved between "
                  "them")
      ->required();
  cmd->add_option("--camera", args->camera, "the camera's calibration (OpenCV YAML)")->required();
  cmd->add_option("--grid", args->grid,
                  "COLSxROWS inner corners, cols + rows odd (e.g. 9x6): x runs along the rows of "
                  "COLS corners")
      ->required();
  cmd->add_option("--spacing", args->spacing, "square size, in metres")->required();
  cmd->add_option("--target-xyz", args->target_xyz,
                  "X,Y,Z: where the board's origin lies in the cell frame [m]")
      ->capture_default_str();
  cmd->add_option("--target-rpy", args->target_rpy,
                  "RX,RY,RZ: the board frame's rotation in the cell frame [deg], R = Rz Ry Rx "
                  "(180,0,0 turns the board's z, which points into it, up)")
      ->capture_default_str();
  cmd->add_option(
      "-o,--output", args->out,
      "write the [cell] table (after two comment lines) to this file, to paste into the "
      "cell configuration");
  cmd->add_option("--overlay", args->overlay,
                  "directory for overlays: corners found (green), reprojected (red) and the "
                  "board's axes (x red, y green, z blue), one PNG per image used");
  cmd->add_flag("--json", args->json, "one JSON object instead of the text report");
  cmd->callback([args]() { RunCalibrateCell(*args); });
}

}  // namespace tribors::tools
