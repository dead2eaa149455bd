// `tribors lines`: line segments of grey images, as JSON lines or text, with optional overlays.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "core/lines/segment_detector.hpp"
#include "tools/cli/commands.hpp"
#include "tools/cli/result_json.hpp"
#include "tools/common/error.hpp"
#include "tools/common/file_checks.hpp"
#include "tools/common/image_io.hpp"
#include "tools/render/view_options.hpp"

namespace tribors::tools {

namespace {

struct LinesArgs {
  std::vector<std::string> images;
  bool json = false;
  std::string overlay;
  float min_length_px = 10.0f;
};

/// `dir/name.png` -> `dir/name<index>.png` (the index goes before the extension).
std::string IndexedPath(const std::string& path, std::size_t index) {
  const std::filesystem::path p(path);
  std::filesystem::path out = p.parent_path() / (p.stem().string() + std::to_string(index));
  out += p.extension();
  return out.string();
}

cv::Mat DrawOverlay(const cv::Mat& grey, const FixedVector<Segment>& segments) {
  cv::Mat bgr;
  cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
  // Sub-pixel drawing: OpenCV takes fixed-point coordinates with `shift` fractional bits.
  constexpr int kShift = 4;
  constexpr double kScale = 1 << kShift;
  auto pt = [](float x, float y) {
    return cv::Point(static_cast<int>(std::lround(x * kScale)),
                     static_cast<int>(std::lround(y * kScale)));
  };
  for (const Segment& s : segments) {
    // Red where the brighter side is on the left of (x1,y1)->(x2,y2), green otherwise.
    const cv::Scalar colour = s.polarity > 0 ? cv::Scalar(40, 40, 255) : cv::Scalar(40, 220, 40);
    cv::line(bgr, pt(s.x1, s.y1), pt(s.x2, s.y2), colour, 1, cv::LINE_AA, kShift);
    cv::circle(bgr, pt(s.x1, s.y1), 1 << kShift, cv::Scalar(255, 160, 0), 1, cv::LINE_AA, kShift);
    cv::circle(bgr, pt(s.x2, s.y2), 1 << kShift, cv::Scalar(255, 160, 0), 1, cv::LINE_AA, kShift);
  }
  return bgr;
}

double Round3(double v) {
  return std::round(v * 1000.0) / 1000.0;
}

void RunLines(const LinesArgs& args) {
  for (std::size_t i = 0; i < args.images.size() && !args.overlay.empty(); ++i) {
    const std::string out = args.images.size() == 1 ? args.overlay : IndexedPath(args.overlay, i);
    if (const std::string* in = SameFileAsAny(out, args.images))
      BadOption("--overlay", args.overlay, "a file other than the input image " + *in);
    // Before the first image: a FIFO hung the write, a missing directory or a name no image
    // format fits failed after the first result was printed.
    if (const std::string why = OutputFileProblem(out); !why.empty())
      BadOption("--overlay", args.overlay, "an image file to write (" + out + ": " + why + ")");
    if (!HasExtension(out, {".png", ".jpg", ".jpeg", ".pgm", ".ppm", ".bmp"}))
      BadOption("--overlay", args.overlay, "a .png, .jpg, .ppm or .bmp file to write");
  }
  std::unique_ptr<SegmentDetector> detector;
  std::unique_ptr<FixedVector<Segment>> segments;
  SegmentDetectorOptions options;
  options.min_length_px = args.min_length_px;
  std::string why;
  // A bad command line (exit 2), with the value: NaN passed CLI11's range and was exit 3.
  if (!options.IsValid(&why)) BadOption("--min-length", args.min_length_px, "pixels in [2, 10000]");
  for (std::size_t i = 0; i < args.images.size(); ++i) {
    const std::string& path = args.images[i];
    const cv::Mat grey = ReadGrey(path);
    // The detector is sized once for the largest frame so far (tools may allocate).
    if (!detector || grey.cols > options.max_width || grey.rows > options.max_height) {
      options.max_width = std::max(options.max_width, grey.cols);
      options.max_height = std::max(options.max_height, grey.rows);
      if (!options.IsValid(&why)) throw InputError(Where(path, 0, "image too large: " + why));
      detector = std::make_unique<SegmentDetector>(options);
      segments = std::make_unique<FixedVector<Segment>>(options.max_segments);
    }
    const auto t0 = std::chrono::steady_clock::now();
    const DetectStatus status = detector->Detect(View(grey), *segments);
    const auto t1 = std::chrono::steady_clock::now();
    const double ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    if (status == DetectStatus::kTooManySegments) {
      std::fprintf(stderr, "tribors: %s: more than %d segments, the rest were dropped\n",
                   path.c_str(), options.max_segments);
    } else if (status != DetectStatus::kOk) {
      throw InputError(Where(path, 0, std::string("cannot extract lines: ") + ToString(status)));
    }
    if (args.json) {
      nlohmann::json segs = nlohmann::json::array();
      for (const Segment& s : *segments)
        segs.push_back({Round3(s.x1), Round3(s.y1), Round3(s.x2), Round3(s.y2)});
      const nlohmann::json obj = {{"image", path}, {"segments", segs}, {"time_ms", Round3(ms)}};
      std::printf("%s\n", JsonLine(obj).c_str());
    } else {
      std::printf("%s: %zu segments in %.2f ms (%dx%d)\n", path.c_str(), segments->size(), ms,
                  grey.cols, grey.rows);
    }
    std::fflush(stdout);
    if (!args.overlay.empty()) {
      const std::string out = args.images.size() == 1 ? args.overlay : IndexedPath(args.overlay, i);
      WriteImage(out, DrawOverlay(grey, *segments));
    }
  }
}

}  // namespace

void AddLinesCommand(CLI::App& app) {
  auto args = std::make_shared<LinesArgs>();
  CLI::App* cmd = app.add_subcommand(
      "lines", "Extract straight line segments from grey images (the run-time extractor)");
  cmd->add_option("images", args->images, "Image files (PGM, PNG, JPEG, ...; colour is made grey)")
      ->required();
  cmd->add_flag("--json", args->json,
                "One JSON object per image and line: {\"image\", \"segments\": [[x1, y1, x2, y2], "
                "...] in pixels (centre of the top-left pixel = (0, 0)), \"time_ms\"}");
  cmd->add_option("--overlay", args->overlay,
                  "Write the image with its segments drawn (red: brighter on the left of "
                  "(x1,y1)->(x2,y2), green: on the right); with several images the index is "
                  "appended before the extension (overlay0.png, overlay1.png, ...)");
  cmd->add_option("--min-length", args->min_length_px,
                  "Shortest segment reported [px] (default 10)")
      ->check(CLI::Range(2.0f, 10000.0f));
  cmd->callback([args]() { RunLines(*args); });
}

}  // namespace tribors::tools
