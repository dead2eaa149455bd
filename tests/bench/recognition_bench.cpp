// Whole recognition per frame against OpenCV's LSD on the same frames, in the same run.
//
// The real ViSP cube frames 0-185 (640x480): for every frame, interleaved, cv::LineSegmentDetector
// (LSD_REFINE_STD, what OpenCV users reach for) finds lines, and tribors' Recognizer runs the
// whole recognition (segments, triplet search, hypotheses, pose, verification) with no time
// budget. Prints the latency percentiles of both, their ratio, and how many frames were matched
// and correct against the reference poses (max vertex error <= 5 px modulo the cube's rotations).
// The aim: complete recognition in less time than LSD needs just to find lines.
//
// Then the same on frames without the cube, where the search runs to its hypothesis limit (the
// slowest frames of a cell): the 43 640x480 frames of other ViSP scenes (the castle sequence,
// the AprilTag images, the calibration grids), plus the *.pgm frames of --negatives-dir (e.g.
// tools/make-negatives.py's out/negatives). Every match there is a false accept.
//
//   recognition_bench [--model M.trbm] [--reps R] [--frames N] [--batch-triplets B]
//                     [--search-segments S] [--max-hypotheses H] [--start-tilts T]
//                     [--negatives-dir DIR]
//
// Without --model the cube is trained in-process with `tribors train`'s defaults and
// --distance 0.4:0.8 (the README's model).
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "core/model/model_view.hpp"
#include "core/model/model_wireframe.hpp"
#include "core/recognizer.hpp"
#include "tests/support/cube_model.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/loaded_file.hpp"
#include "tools/common/steady_clock.hpp"
#include "tools/eval/pose_eval.hpp"
#include "tools/render/view_sampling.hpp"

namespace {

using WallClock = std::chrono::steady_clock;

double Ms(WallClock::duration d) {
  return std::chrono::duration<double, std::milli>(d).count();
}

int Usage() {
  std::fprintf(
      stderr,
      "usage: recognition_bench [--model M.trbm] [--reps R] [--frames N] [--batch-triplets B] "
      "[--search-segments S] [--max-hypotheses H] [--start-tilts T] [--negatives-dir DIR]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace tribors;
  std::string model_path, negatives_dir;
  int reps = 3, frames = 186, batch = RecognizerLimits{}.batch_triplets;
  int search_segments = RecognizerLimits{}.search_segments;
  int max_hypotheses = RecognizerLimits{}.max_hypotheses;
  RecognizerOptions options;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return Usage();
    if (a == "--model") {
      model_path = argv[++i];
    } else if (a == "--reps") {
      reps = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--frames") {
      frames = std::clamp(std::atoi(argv[++i]), 1, 186);
    } else if (a == "--batch-triplets") {
      batch = std::clamp(std::atoi(argv[++i]), 1, 1000);
    } else if (a == "--search-segments") {
      search_segments = std::clamp(std::atoi(argv[++i]), 3, 1024);
    } else if (a == "--max-hypotheses") {
      max_hypotheses = std::clamp(std::atoi(argv[++i]), 1, 100000);
    } else if (a == "--start-tilts") {
      options.start_tilt_rings =
          std::clamp(std::atoi(argv[++i]), 0, RecognizerOptions::kMaxStartTiltRings);
    } else if (a == "--negatives-dir") {
      negatives_dir = argv[++i];
    } else {
      return Usage();
    }
  }
  cv::setNumThreads(1);  // one thread each, as the cell runs recognition

  model::SerializedModel trained;
  std::unique_ptr<tools::LoadedFile> file;
  std::span<const unsigned char> bytes;
  if (model_path.empty()) {
    const tools::TrainOptions defaults;
    std::printf("training the cube (defaults, 0.4..0.8 m) ...\n");
    test::CubeModel m =
        test::TrainCubeModel(0.8, defaults.classes.views, defaults.renders_per_class);
    trained = std::move(m.bytes);
    bytes = {trained.data(), trained.size_bytes};
  } else {
    file = std::make_unique<tools::LoadedFile>(model_path);
    bytes = file->bytes();
  }
  model::ModelView model;
  std::string error;
  if (!model.Open(bytes, &error)) {
    std::fprintf(stderr, "recognition_bench: %s: %s\n", model_path.c_str(), error.c_str());
    return 3;
  }
  const Camera camera = tools::LoadCalibration(test::DataPath("visp-cube/camera.yaml"));
  RecognizerLimits limits;
  limits.time_budget_ms = 0;
  limits.batch_triplets = batch;
  limits.search_segments = search_segments;
  limits.max_hypotheses = max_hypotheses;
  tools::SteadyClock clock;
  Recognizer rec(model, camera, limits, options, clock);
  if (!rec.ok()) {
    std::fprintf(stderr, "recognition_bench: %s\n", rec.error().c_str());
    return 3;
  }
  std::map<int, Pose> truth;
  for (const auto& p : tools::ReadPoses(test::DataPath("visp-cube/reference_poses.txt")))
    truth[p.frame] = p.camera_from_model;
  const Wireframe cube = model::ToWireframe(model, 0);
  const Eigen::Vector3d centre = 0.5 * (cube.BoundsMin() + cube.BoundsMax());
  const auto syms = tools::SymmetryRotations(tools::Symmetry::kCube);

  std::vector<cv::Mat> imgs;
  for (int f = 0; f < frames; ++f) {
    char name[64];
    std::snprintf(name, sizeof name, "mbt/cube/image%04d.pgm", f);
    imgs.push_back(tools::ReadGrey(test::VispPath(name)));
  }
  auto lsd = cv::createLineSegmentDetector(cv::LSD_REFINE_STD);
  std::vector<cv::Vec4f> lines;
  struct Times {
    std::vector<double> rec, seg, lsd;
  };
  // Interleaved per frame: LSD, then the whole recognition; `on_result` sees the first
  // repetition's results.
  auto run = [&](const std::vector<cv::Mat>& set, Times* t, auto&& on_result) {
    for (int r = 0; r < reps; ++r) {
      for (std::size_t f = 0; f < set.size(); ++f) {
        const auto l0 = WallClock::now();
        lsd->detect(set[f], lines);
        t->lsd.push_back(Ms(WallClock::now() - l0));
        const Result res = rec.Recognize(tools::View(set[f]));
        t->rec.push_back(static_cast<double>(res.time_ns) * 1e-6);
        t->seg.push_back(static_cast<double>(res.segments_ns) * 1e-6);
        if (r == 0) on_result(static_cast<int>(f), res);
      }
    }
  };
  auto pct = [](const std::vector<double>& v, double p) { return tools::Percentile(v, p); };
  auto table = [&](const Times& t) {
    std::printf("%-34s %8s %8s %8s %8s\n", "", "p50 ms", "p90 ms", "p99 ms", "max ms");
    std::printf("%-34s %8.2f %8.2f %8.2f %8.2f\n", "tribors recognition (whole)", pct(t.rec, 50),
                pct(t.rec, 90), pct(t.rec, 99), pct(t.rec, 100));
    std::printf("%-34s %8.2f %8.2f %8.2f %8.2f\n", "  of which line segments", pct(t.seg, 50),
                pct(t.seg, 90), pct(t.seg, 99), pct(t.seg, 100));
    std::printf("%-34s %8.2f %8.2f %8.2f %8.2f\n", "OpenCV LSD (lines only, baseline)",
                pct(t.lsd, 50), pct(t.lsd, 90), pct(t.lsd, 99), pct(t.lsd, 100));
    std::printf("ratio recognition / LSD: p50 %.3f, p99 %.3f\n", pct(t.rec, 50) / pct(t.lsd, 50),
                pct(t.rec, 99) / pct(t.lsd, 99));
  };

  Times cube_times;
  int matched = 0, correct = 0;
  run(imgs, &cube_times, [&](int f, const Result& res) {
    if (res.status != Status::kMatch) return;
    ++matched;
    const auto it = truth.find(f);
    if (it != truth.end())
      correct += tools::ComparePoses(res.camera_from_model, it->second, cube, camera, syms, centre)
                     .max_reprojection_px <= 5.0;
  });
  std::printf("%d frames x %d repetitions, one thread each, interleaved per frame\n", frames, reps);
  table(cube_times);
  std::printf("matched %d / %d, correct %d (max vertex error <= 5 px)\n", matched, frames, correct);
  const bool ok = pct(cube_times.rec, 50) <= 10.0 && pct(cube_times.rec, 99) <= 25.0;
  std::printf("targets (p50 <= 10 ms, p99 <= 25 ms): %s\n", ok ? "met" : "NOT met");

  // Frames of other scenes in visp-images-data, then those of --negatives-dir: directory, file
  // name prefix, extension.
  std::vector<std::string> negative_paths;
  auto list = [&](const std::string& dir, const std::string& prefix, const std::string& ext) {
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
      if (e.path().extension() == ext && e.path().filename().string().rfind(prefix, 0) == 0)
        negative_paths.push_back(e.path().string());
    }
    return ec;
  };
  list(test::VispPath("mbt-depth/castel/castel"), "image_", ".pgm");
  list(test::VispPath("AprilTag"), "AprilTag", ".pgm");
  list(test::VispPath("AprilTag/benchmark/640x480"), "", ".png");
  list(test::VispPath("calibration"), "grid36-0", ".pgm");
  if (!negatives_dir.empty()) {
    if (const std::error_code ec = list(negatives_dir, "", ".pgm")) {
      std::fprintf(stderr, "recognition_bench: --negatives-dir %s: %s\n", negatives_dir.c_str(),
                   ec.message().c_str());
      return 2;
    }
  }
  std::sort(negative_paths.begin(), negative_paths.end());
  std::vector<cv::Mat> negatives;
  for (const auto& path : negative_paths) {
    cv::Mat img = tools::ReadGrey(path);
    if (img.cols == camera.width() && img.rows == camera.height()) {
      negatives.push_back(img);
    } else {
      std::fprintf(stderr, "recognition_bench: %s: %dx%d, expected the camera's %dx%d: skipped\n",
                   path.c_str(), img.cols, img.rows, camera.width(), camera.height());
    }
  }
  Times neg_times;
  int false_accepts = 0, negative_hypotheses = 0;
  run(negatives, &neg_times, [&](int, const Result& res) {
    false_accepts += res.status == Status::kMatch;
    negative_hypotheses += res.hypotheses;
  });
  std::printf("\n%zu frames without the cube x %d repetitions (every match a false accept)\n",
              negatives.size(), reps);
  table(neg_times);
  std::printf("false accepts %d / %zu, hypotheses verified per frame %.1f (mean)\n", false_accepts,
              negatives.size(),
              negatives.empty() ? 0.0
                                : static_cast<double>(negative_hypotheses) /
                                      static_cast<double>(negatives.size()));
  return 0;
}
