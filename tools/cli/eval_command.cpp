// `tribors eval`: grade recognition against reference poses; false accepts on negatives;
// latency percentiles; an overlay contact sheet.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "core/model/model_view.hpp"
#include "core/model/model_wireframe.hpp"
#include "core/recognizer.hpp"
#include "tools/cli/commands.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/error.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/mapped_file.hpp"
#include "tools/common/steady_clock.hpp"
#include "tools/eval/pose_eval.hpp"
#include "tools/render/view_options.hpp"
#include "tools/render/view_sampling.hpp"

namespace tribors::tools {
namespace {

struct EvalArgs {
  std::string model, camera, truth, symmetry = "auto", contact_sheet;
  std::vector<std::string> images, negatives;
  double max_reprojection_px = 5.0;
  double budget_ms = RecognizerLimits{}.time_budget_ms;
  bool json = false;
};

struct FrameOutcome {
  std::string image;
  int frame = -1;
  Result result;
  bool has_truth = false, correct = false;
  PoseError error;
  cv::Mat thumb;
};

cv::Mat Thumb(const cv::Mat& grey, const Recognizer& rec, const Result& r, bool correct,
              bool graded) {
  cv::Mat bgr;
  cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
  if (r.status == Status::kMatch)
    for (const VisiblePiece& p : rec.last_visible())
      if (p.kind != EdgeKind::kFlat)
        cv::line(bgr, cv::Point2d(p.p0.x(), p.p0.y()), cv::Point2d(p.p1.x(), p.p1.y()),
                 correct || !graded ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 0, 255), 2,
                 cv::LINE_AA);
  cv::Mat small;
  cv::resize(bgr, small, {bgr.cols / 4, bgr.rows / 4}, 0, 0, cv::INTER_AREA);
  return small;
}

void RunEval(const EvalArgs& a) {
  if (!(a.max_reprojection_px > 0))
    BadOption("--max-error-px", std::to_string(a.max_reprojection_px), "pixels > 0");
  const Camera camera = LoadCalibration(a.camera);
  const MappedFile file(a.model);
  model::ModelView model;
  std::string error;
  if (!model.Open(file.bytes(), &error)) throw InputError(Where(a.model, 0, error));
  std::map<int, Pose> truth;
  if (!a.truth.empty())
    for (const PoseRecord& p : ReadPoses(a.truth))
      truth[p.frame] = p.camera_from_model;
  const Symmetry sym = a.symmetry == "auto"
                           ? (model.objects()[0].symmetry == 1 ? Symmetry::kCube : Symmetry::kNone)
                           : ParseSymmetry(a.symmetry);
  const std::vector<Eigen::Matrix3d> rotations = SymmetryRotations(sym);
  const Wireframe wire = model::ToWireframe(model, 0);
  const Eigen::Vector3d centre = 0.5 * (wire.BoundsMin() + wire.BoundsMax());

  RecognizerLimits limits;
  limits.time_budget_ms = a.budget_ms;
  SteadyClock clock;
  Recognizer rec(model, camera, limits, RecognizerOptions{}, clock);
  if (!rec.ok()) throw InputError(Where(a.model, 0, rec.error()));

  auto run = [&](const std::string& path, bool negative) {
    FrameOutcome f;
    f.image = path;
    const cv::Mat img = ReadGrey(path);
    if (img.cols != camera.width() || img.rows != camera.height())
      throw InputError(Where(path, 0,
                             "image is " + std::to_string(img.cols) + "x" +
                                 std::to_string(img.rows) + ", the calibration expects " +
                                 std::to_string(camera.width()) + "x" +
                                 std::to_string(camera.height())));
    f.result = rec.Recognize(View(img));
    if (!negative) {
      f.frame = FrameNumberOf(path);
      const auto it = truth.find(f.frame);
      if (it != truth.end()) {
        f.has_truth = true;
        if (f.result.status == Status::kMatch) {
          f.error =
              ComparePoses(f.result.camera_from_model, it->second, wire, camera, rotations, centre);
          f.correct = f.error.max_reprojection_px <= a.max_reprojection_px;
        }
      }
    }
    if (!a.contact_sheet.empty()) f.thumb = Thumb(img, rec, f.result, f.correct, f.has_truth);
    return f;
  };
  std::vector<FrameOutcome> pos, neg;
  for (const auto& p : a.images)
    pos.push_back(run(p, false));
  for (const auto& p : a.negatives)
    neg.push_back(run(p, true));

  int graded = 0, correct = 0, matched = 0, false_accepts = 0;
  std::vector<double> times, rot, trans, reproj;
  for (const auto& f : pos) {
    times.push_back(static_cast<double>(f.result.time_ns) * 1e-6);
    matched += f.result.status == Status::kMatch;
    if (!f.has_truth) continue;
    ++graded;
    correct += f.correct;
    if (f.correct) {
      rot.push_back(f.error.rotation_deg);
      trans.push_back(f.error.translation_pct);
      reproj.push_back(f.error.max_reprojection_px);
    }
  }
  for (const auto& f : neg) {
    times.push_back(static_cast<double>(f.result.time_ns) * 1e-6);
    false_accepts += f.result.status == Status::kMatch;
  }
  nlohmann::json out;
  out["model"] = a.model;
  out["frames"] = pos.size();
  out["graded"] = graded;
  out["matched"] = matched;
  out["correct"] = correct;
  out["correct_share"] = graded > 0 ? static_cast<double>(correct) / graded : 0.0;
  out["negatives"] = neg.size();
  out["false_accepts"] = false_accepts;
  out["symmetry"] = sym == Symmetry::kCube ? "cube" : "none";
  out["max_error_px"] = a.max_reprojection_px;
  out["rotation_deg_median"] = Percentile(rot, 50);
  out["translation_pct_median"] = Percentile(trans, 50);
  out["reprojection_px_median"] = Percentile(reproj, 50);
  out["latency_ms"] = {{"p50", Percentile(times, 50)},
                       {"p90", Percentile(times, 90)},
                       {"p99", Percentile(times, 99)},
                       {"max", Percentile(times, 100)}};
  nlohmann::json per = nlohmann::json::array();
  for (const auto& f : pos) {
    nlohmann::json j{{"image", f.image},
                     {"frame", f.frame},
                     {"status", ToString(f.result.status)},
                     {"time_ms", static_cast<double>(f.result.time_ns) * 1e-6}};
    if (f.result.status != Status::kMatch) j["reason"] = ToString(f.result.reason);
    if (f.has_truth) j["correct"] = f.correct;
    if (f.has_truth && f.result.status == Status::kMatch)
      j["max_reprojection_px"] = f.error.max_reprojection_px;
    per.push_back(j);
  }
  out["per_frame"] = per;

  if (!a.contact_sheet.empty()) {
    std::vector<cv::Mat> thumbs;
    for (auto* v : {&pos, &neg})
      for (auto& f : *v)
        thumbs.push_back(f.thumb);
    if (!thumbs.empty()) {
      const int cols = std::min<int>(10, static_cast<int>(thumbs.size()));
      const int rows = (static_cast<int>(thumbs.size()) + cols - 1) / cols;
      cv::Mat sheet(rows * thumbs[0].rows, cols * thumbs[0].cols, CV_8UC3, cv::Scalar(0, 0, 0));
      for (std::size_t i = 0; i < thumbs.size(); ++i)
        thumbs[i].copyTo(sheet(cv::Rect(static_cast<int>(i % cols) * thumbs[0].cols,
                                        static_cast<int>(i / cols) * thumbs[0].rows, thumbs[i].cols,
                                        thumbs[i].rows)));
      WriteImage(a.contact_sheet, sheet);
    }
  }
  if (a.json) {
    std::printf("%s\n", out.dump().c_str());
    return;
  }
  std::printf(
      "model %s, %zu frames (%d graded), symmetry %s, correct = max vertex error <= %.1f px\n",
      a.model.c_str(), pos.size(), graded, out["symmetry"].get<std::string>().c_str(),
      a.max_reprojection_px);
  std::printf("  correct          %d / %d (%.1f%%)   matched %d\n", correct, graded,
              graded > 0 ? 100.0 * correct / graded : 0.0, matched);
  std::printf(
      "  pose error       rotation median %.3f deg, translation median %.3f %%, vertex median %.2f "
      "px\n",
      Percentile(rot, 50), Percentile(trans, 50), Percentile(reproj, 50));
  std::printf("  negatives        %zu, false accepts %d\n", neg.size(), false_accepts);
  std::printf("  latency [ms]     p50 %.2f  p90 %.2f  p99 %.2f  max %.2f\n", Percentile(times, 50),
              Percentile(times, 90), Percentile(times, 99), Percentile(times, 100));
}

}  // namespace

void AddEvalCommand(CLI::App& app) {
  auto a = std::make_shared<EvalArgs>();
  CLI::App* cmd = app.add_subcommand(
      "eval", "Grade recognition against reference poses; false accepts; latency");
  cmd->add_option("--model", a->model, "model file (.trbm)")->required();
  cmd->add_option("--camera", a->camera, "camera calibration (OpenCV YAML)")->required();
  cmd->add_option("--truth", a->truth,
                  "reference poses: `frame tx ty tz rx ry rz` lines (camera-from-model)");
  cmd->add_option("images", a->images,
                  "images; the frame number is the last number in the file name")
      ->required();
  cmd->add_option("--negatives", a->negatives,
                  "images without the object (every match is a false accept)");
  cmd->add_option("--symmetry", a->symmetry,
                  "grade modulo symmetries: auto (from the model), none, cube");
  cmd->add_option("--max-error-px", a->max_reprojection_px,
                  "correct: max vertex reprojection error [px]");
  cmd->add_option("--budget-ms", a->budget_ms, "time budget per image [ms] (0 = none)");
  cmd->add_option("--contact-sheet", a->contact_sheet, "write an overlay contact sheet (PNG)");
  cmd->add_flag("--json", a->json, "one JSON object");
  cmd->callback([a]() {
    if (a->symmetry != "auto") ParseSymmetry(a->symmetry);
    RunEval(*a);
  });
}

}  // namespace tribors::tools
