// `tribors detect`: recognize the model's object in images; one JSON object per image.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>

#include "core/model/model_view.hpp"
#include "core/recognizer.hpp"
#include "tools/cli/commands.hpp"
#include "tools/cli/result_json.hpp"
#include "tools/cli/search_options.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/loaded_file.hpp"
#include "tools/common/overlay.hpp"
#include "tools/common/steady_clock.hpp"
#include "tools/eval/pose_eval.hpp"
#include "tools/refine/feature_log.hpp"
#include "tools/render/view_options.hpp"
#include "tools/render/view_sampling.hpp"
#include "tools/train/model_builder.hpp"

namespace tribors::tools {
namespace {

struct DetectArgs {
  std::string model, camera, overlay, features, verify_from;
  std::vector<std::string> images;
  SearchArgs search;
  double min_matched = -1, min_explained = -1, max_residual = -1;
};

void DrawOverlay(const std::string& path, const cv::Mat& grey, const Recognizer& rec,
                 const Result& r) {
  const bool match = r.status == Status::kMatch;
  const std::string label = match ? "match " + std::to_string(r.score).substr(0, 4)
                                  : std::string("reject: ") + ToString(r.reason);
  WriteImage(path, DrawRecognitionOverlay(grey, rec.last_segments(), rec.last_visible(), match,
                                          label, rec.region(), rec.binning()));
}

/// The feature-log record of a match (FillFeatureFrame).
FeatureFrame LoggedFrame(const std::string& image, std::uint64_t frame_id, const Result& r,
                         const Recognizer& rec, int* dropped) {
  FeatureFrame f;
  const std::span<const Segment> segments = rec.last_segments();
  std::vector<std::uint32_t> order(segments.size()), index(segments.size());
  FillFeatureFrame(image, frame_id, r, segments, rec.last_matches(), order, index, &f, dropped);
  return f;
}

void RunDetect(const DetectArgs& a) {
  CheckSearchArgs(a.search);
  // The acceptance overrides: -1 (the default) keeps the model's value.
  const auto is_default = [](double v) { return v == -1; };
  if (!is_default(a.min_matched) &&
      !(a.min_matched >= 0 && a.min_matched <= 1000 && a.min_matched == std::floor(a.min_matched)))
    BadOption("--min-matched", a.min_matched, "a whole edge count 0..1000");
  if (!is_default(a.min_explained) && !(a.min_explained >= 0 && a.min_explained <= 1))
    BadOption("--min-explained", a.min_explained, "a share in [0, 1]");
  if (!is_default(a.max_residual) && !(a.max_residual > 0 && a.max_residual <= 1000))
    BadOption("--max-residual", a.max_residual, "pixels in (0, 1000]");
  // Nothing is written over an input (the feature log's open truncates its file).
  std::vector<std::string> inputs = a.images;
  inputs.insert(inputs.end(), {a.model, a.camera, a.verify_from});
  if (const std::string* in = SameFileAsAny(a.features, inputs))
    BadOption("--features", a.features, "a file other than the input " + *in);
  if (const std::string clash = OverlayNameClash(a.overlay, a.images); !clash.empty())
    BadOption("--overlay", a.overlay,
              "a directory where each image gets its own overlay (" + clash + ")");
  // Before any image: a FIFO hung the open (the log, an overlay), and an overlay that could not
  // be written ended the run with the rest of the images unrecognized.
  if (!a.features.empty()) {
    // In the overlay directory, which is made before the log is opened, it need not exist yet.
    const std::string dir = std::filesystem::path(a.features).parent_path().string();
    const bool in_overlay_dir =
        !a.overlay.empty() && ResolvedPath(dir.empty() ? "." : dir) == ResolvedPath(a.overlay);
    if (const std::string why =
            in_overlay_dir ? NotARegularFile(a.features) : OutputFileProblem(a.features);
        !why.empty())
      BadOption("--features", a.features, "a feature log to write (" + why + ")");
  }
  if (!a.overlay.empty()) {
    if (const std::string why = OutputDirProblem(a.overlay); !why.empty())
      BadOption("--overlay", a.overlay, "a directory for the overlays (" + why + ")");
    for (const std::string& image : a.images) {
      const std::string out = OverlayPath(a.overlay, image);
      if (const std::string why = NotARegularFile(out); !why.empty())
        BadOption("--overlay", a.overlay, "a directory for the overlays (" + out + " " + why + ")");
      // The log written as an overlay: a PNG under the log's name, the log lost.
      if (!a.features.empty() &&
          (SameFile(out, a.features) || ResolvedPath(out) == ResolvedPath(a.features)))
        BadOption("--features", a.features, "a file that is not one of the overlays");
    }
  }
  // One frame in the log several times counts several times in refine (--min-frames defeated).
  if (!a.features.empty())
    if (const std::string* again = RepeatedFile(a.images))
      BadOption("images", *again, "each image once with --features (it is given twice)");
  const Camera camera = LoadCalibration(a.camera);
  RecognizerOptions options = WithSearchArgs(RecognizerOptions{}, a.search, camera);
  const LoadedFile file(a.model);
  model::ModelView model;
  std::string error;
  if (!model.Open(file.bytes(), &error)) throw InputError(Where(a.model, 0, error));
  const RecognizerLimits limits = WithSearchArgs({}, a.search);
  options.min_matched = a.min_matched;
  options.min_explained = a.min_explained;
  options.max_residual_px = a.max_residual;
  SteadyClock clock;
  Recognizer rec(model, camera, limits, options, clock);
  // A region that is too small once binned is the command line's (it was exit 3 on the model).
  if (!rec.ok() && rec.error().rfind("region:", 0) == 0)
    BadOption("--region", a.search.region,
              "a region inside the frame (" + rec.error().substr(8) + ")");
  if (!rec.ok())
    throw InputError(Where(a.model, 0, rec.error() + " (calibration " + a.camera + ")"));
  if (!rec.camera_warning().empty())
    std::fprintf(stderr, "tribors: warning: %s: %s (%s)\n", a.model.c_str(),
                 rec.camera_warning().c_str(), a.camera.c_str());
  if (!a.overlay.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.overlay, ec);
    if (!std::filesystem::is_directory(a.overlay))
      throw InputError(Where(a.overlay, 0, "cannot create the overlay directory"));
  }
  std::unique_ptr<FeatureLogWriter> features;
  if (!a.features.empty()) {
    FeatureLogInfo info;
    HashFile(a.model, &info.model_crc, &info.model_bytes);
    info.model_name = std::filesystem::path(a.model).filename().string();
    info.image_width = rec.camera().width();  // the model's frame: binned when the model is
    info.image_height = rec.camera().height();
    features = std::make_unique<FeatureLogWriter>(a.features, info);
  }
  std::map<int, Pose> start_poses;
  if (!a.verify_from.empty())
    for (const PoseRecord& p : ReadPoses(a.verify_from))
      start_poses[p.frame] = p.camera_from_model;
  int dropped_matches = 0;
  bool any_error = false;
  for (std::size_t index = 0; index < a.images.size(); ++index) {
    const std::string& path = a.images[index];
    cv::Mat img;
    try {
      img = ReadGrey(path);
    } catch (const InputError& e) {
      std::printf("%s\n", JsonLine(nlohmann::json{
                                       {"image", path}, {"status", "error"}, {"error", e.what()}})
                              .c_str());
      any_error = true;
      continue;
    }
    if (const std::string size = ImageSizeMismatch(img, camera); !size.empty()) {
      const std::string msg = path + ": " + size;
      std::printf(
          "%s\n",
          JsonLine(nlohmann::json{{"image", path}, {"status", "error"}, {"error", msg}}).c_str());
      any_error = true;
      continue;
    }
    Result r;
    if (a.verify_from.empty()) {
      r = rec.Recognize(View(img));
    } else {
      const auto it = start_poses.find(FrameNumberOf(path));
      if (it == start_poses.end()) {
        const std::string msg = path + ": " + a.verify_from + " has no pose for frame " +
                                std::to_string(FrameNumberOf(path));
        std::printf(
            "%s\n",
            JsonLine(nlohmann::json{{"image", path}, {"status", "error"}, {"error", msg}}).c_str());
        any_error = true;
        continue;
      }
      r = rec.VerifyFrom(View(img), 0, it->second);
    }
    std::printf(
        "%s\n",
        JsonLine(ResultJson(path, r, r.status == Status::kMatch ? model.ObjectName(r.object) : ""))
            .c_str());
    std::fflush(stdout);
    if (features && r.status == Status::kMatch)
      features->Append(LoggedFrame(path, index, r, rec, &dropped_matches));
    if (!a.overlay.empty()) {
      // An overlay that cannot be written (a full disk) is that image's error; the other
      // images are still recognized (the run ended there).
      try {
        DrawOverlay(OverlayPath(a.overlay, path), img, rec, r);
      } catch (const InputError& e) {
        std::fprintf(stderr, "tribors: %s\n", e.what());
        any_error = true;
      }
    }
  }
  if (features) {
    features->Close();
    std::fprintf(stderr, "features: %llu frame%s -> %s",
                 static_cast<unsigned long long>(features->count()),
                 features->count() == 1 ? "" : "s", a.features.c_str());
    if (dropped_matches > 0)
      std::fprintf(stderr, " (%d matches to segments beyond the %d longest not logged)",
                   dropped_matches, kMaxLoggedSegments);
    std::fprintf(stderr, "\n");
  }
  if (any_error) SetExitCode(kExitData);
}

}  // namespace

void AddDetectCommand(CLI::App& app) {
  auto a = std::make_shared<DetectArgs>();
  CLI::App* cmd = app.add_subcommand(
      "detect", "Find the model's object in images: pose or reject, one JSON line each");
  cmd->add_option("--model", a->model, "model file (.trbm) from `tribors train`")->required();
  cmd->add_option("--camera", a->camera, "camera calibration (OpenCV YAML)")->required();
  cmd->add_option("images", a->images, "grey images (PGM/PNG/...)")->required();
  cmd->add_option("--overlay", a->overlay, "directory for overlays with the found wireframe");
  cmd->add_option("--features", a->features,
                  "feature log (.trfl) of the matched frames, for `tribors refine`; frame id = "
                  "the image's index in the argument list");
  cmd->add_option("--verify-from", a->verify_from,
                  "instead of searching, verify the pose of each image's frame number in this "
                  "poses file (`frame tx ty tz rx ry rz`; checks reference poses, debugging)");
  AddSearchOptions(cmd, &a->search);
  cmd->add_option("--min-matched", a->min_matched,
                  "accept: matched edges at least (default: from the model)");
  cmd->add_option("--min-explained", a->min_explained,
                  "accept: visible edge length explained (default: model)");
  cmd->add_option("--max-residual", a->max_residual,
                  "accept: RMS residual [px] at most (default: model)");
  cmd->callback([a]() { RunDetect(*a); });
}

}  // namespace tribors::tools
