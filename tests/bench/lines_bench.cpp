// Line segment extractors side by side, in one run:
//   tribors SegmentDetector, cv::ximgproc::FastLineDetector (defaults), cv::LineSegmentDetector
//   (LSD_REFINE_STD) and cv::ximgproc::EdgeDrawing (EDLines, defaults).
// 1. Speed on the real 640x480 ViSP mbt/cube frames (all preloaded): time per frame, ratios.
// 2. Recall/precision on the 40 ViSP Castle-simu renders against the model's visible edges
//    (tools/eval/line_recall.hpp).
//
// Usage: lines_bench [--frames N] [--reps R] [--cv-threads T] [--no-speed] [--no-quality]
// The repetitions are interleaved (each repetition times every detector once), and the median
// repetition is reported, so that load from other processes affects all detectors alike.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/lines/segment_detector.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/common/image_io.hpp"
#include "tools/eval/line_recall.hpp"

namespace {

using tribors::Segment;

struct Detector {
  std::string name;
  /// Detects on `img`; fills `out` only when `keep` (timing runs skip the conversion).
  std::function<std::size_t(const cv::Mat& img, std::vector<Segment>* out)> run;
};

std::vector<Segment> FromVec4f(const std::vector<cv::Vec4f>& v) {
  std::vector<Segment> out;
  out.reserve(v.size());
  for (const auto& l : v) {
    Segment s;
    s.x1 = l[0], s.y1 = l[1], s.x2 = l[2], s.y2 = l[3];
    out.push_back(s);
  }
  return out;
}

std::vector<Detector> MakeDetectors(int max_w, int max_h) {
  std::vector<Detector> d;
  {
    tribors::SegmentDetectorOptions o;
    o.max_width = max_w;
    o.max_height = max_h;
    auto det = std::make_shared<tribors::SegmentDetector>(o);
    auto buf = std::make_shared<tribors::FixedVector<Segment>>(o.max_segments);
    d.push_back({"tribors", [det, buf](const cv::Mat& img, std::vector<Segment>* out) {
                   const tribors::DetectStatus status =
                       det->Detect(tribors::tools::View(img), *buf);
                   if (status == tribors::DetectStatus::kEmptyImage ||
                       status == tribors::DetectStatus::kImageTooLarge)
                     throw std::runtime_error(std::string("tribors detector: ") +
                                              tribors::ToString(status));
                   if (out) out->assign(buf->begin(), buf->end());
                   return buf->size();
                 }});
  }
  {
    auto fld = cv::ximgproc::createFastLineDetector();
    auto lines = std::make_shared<std::vector<cv::Vec4f>>();
    d.push_back({"FastLineDetector", [fld, lines](const cv::Mat& img, std::vector<Segment>* out) {
                   fld->detect(img, *lines);
                   if (out) *out = FromVec4f(*lines);
                   return lines->size();
                 }});
  }
  {
    auto lsd = cv::createLineSegmentDetector(cv::LSD_REFINE_STD);
    auto lines = std::make_shared<std::vector<cv::Vec4f>>();
    d.push_back({"LSD", [lsd, lines](const cv::Mat& img, std::vector<Segment>* out) {
                   lsd->detect(img, *lines);
                   if (out) *out = FromVec4f(*lines);
                   return lines->size();
                 }});
  }
  {
    auto ed = cv::ximgproc::createEdgeDrawing();
    auto lines = std::make_shared<std::vector<cv::Vec4f>>();
    d.push_back({"EDLines", [ed, lines](const cv::Mat& img, std::vector<Segment>* out) {
                   ed->detectEdges(img);
                   ed->detectLines(*lines);
                   if (out) *out = FromVec4f(*lines);
                   return lines->size();
                 }});
  }
  return d;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 218, reps = 7, cv_threads = -1;
  bool speed = true, quality = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> int {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "lines_bench: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return std::atoi(argv[++i]);
    };
    if (a == "--frames") {
      frames = std::clamp(next(), 1, 218);
    } else if (a == "--reps") {
      reps = std::max(1, next());
    } else if (a == "--cv-threads") {
      cv_threads = next();
    } else if (a == "--no-speed") {
      speed = false;
    } else if (a == "--no-quality") {
      quality = false;
    } else {
      std::fprintf(stderr,
                   "usage: lines_bench [--frames N] [--reps R] [--cv-threads T] [--no-speed] "
                   "[--no-quality]\n");
      return 2;
    }
  }
  if (cv_threads >= 0) cv::setNumThreads(cv_threads);
  std::vector<Detector> detectors = MakeDetectors(640, 480);

  if (speed) {
    std::vector<cv::Mat> imgs;
    for (int i = 0; i < frames; ++i) {
      char rel[64];
      std::snprintf(rel, sizeof(rel), "mbt/cube/image%04d.pgm", i);
      imgs.push_back(tribors::tools::ReadGrey(tribors::test::VispPath(rel)));
    }
    std::vector<std::vector<double>> ms(detectors.size());
    std::vector<std::size_t> counts(detectors.size(), 0);
    // Warm-up.
    for (std::size_t d = 0; d < detectors.size(); ++d)
      for (int i = 0; i < std::min(frames, 10); ++i)
        detectors[d].run(imgs[i], nullptr);
    for (int r = 0; r < reps; ++r) {
      for (std::size_t d = 0; d < detectors.size(); ++d) {
        std::size_t n = 0;
        const auto t0 = std::chrono::steady_clock::now();
        for (const cv::Mat& img : imgs)
          n += detectors[d].run(img, nullptr);
        const auto t1 = std::chrono::steady_clock::now();
        ms[d].push_back(std::chrono::duration<double, std::milli>(t1 - t0).count() /
                        static_cast<double>(imgs.size()));
        counts[d] = n;
      }
    }
    std::vector<double> med(detectors.size()), best(detectors.size());
    for (std::size_t d = 0; d < detectors.size(); ++d) {
      med[d] = Median(ms[d]);
      best[d] = *std::min_element(ms[d].begin(), ms[d].end());
    }
    std::printf(
        "Speed: %d ViSP mbt/cube frames (640x480, real camera), %d interleaved repetitions,"
        " OpenCV threads %d\n\n",
        frames, reps, cv::getNumThreads());
    std::printf(
        "| detector | ms/frame (median) | ms/frame (best) | segments/frame | time / FLD | "
        "time / LSD |\n");
    std::printf("|---|---:|---:|---:|---:|---:|\n");
    for (std::size_t d = 0; d < detectors.size(); ++d)
      std::printf("| %s | %.3f | %.3f | %.1f | %.2f | %.3f |\n", detectors[d].name.c_str(), med[d],
                  best[d], static_cast<double>(counts[d]) / frames, med[d] / med[1],
                  med[d] / med[2]);
    std::printf("\n");
  }

  if (quality) {
    const auto gt = tribors::tools::CastleSimuGroundTruth(tribors::test::VispPath(""));
    std::vector<cv::Mat> imgs;
    for (const auto& g : gt)
      imgs.push_back(tribors::tools::ReadGrey(g.image_path));
    std::printf(
        "Quality: %zu ViSP Castle-simu renders, visible model edges (>= 10 px) as ground "
        "truth; a sample matches within 2 px and 3 degrees\n\n",
        gt.size());
    std::printf(
        "| detector | recall | recall where the image steps | precision | segments/image "
        "|\n|---|---:|---:|---:|---:|\n");
    // Every detector's segments of each image together: what the four find between them.
    std::vector<std::vector<Segment>> all(gt.size());
    tribors::tools::LineScore total;
    auto row = [&](const std::string& name, const tribors::tools::LineScore& score, std::size_t n) {
      std::printf("| %s | %.3f | %.3f | %.3f | %.1f |\n", name.c_str(), score.recall(),
                  score.recall_where_image_steps(), score.precision(),
                  static_cast<double>(n) / static_cast<double>(gt.size()));
    };
    for (Detector& det : detectors) {
      total = {};
      std::size_t n = 0;
      std::vector<Segment> segs;
      for (std::size_t i = 0; i < gt.size(); ++i) {
        det.run(imgs[i], &segs);
        n += segs.size();
        all[i].insert(all[i].end(), segs.begin(), segs.end());
        const tribors::ImageView view = tribors::tools::View(imgs[i]);
        total += tribors::tools::ScoreLines(gt[i].edges, segs, {}, &view);
      }
      row(det.name, total, n);
    }
    total = {};
    std::size_t n_all = 0;
    for (std::size_t i = 0; i < gt.size(); ++i) {
      n_all += all[i].size();
      const tribors::ImageView view = tribors::tools::View(imgs[i]);
      total += tribors::tools::ScoreLines(gt[i].edges, all[i], {}, &view);
    }
    row("all four together", total, n_all);
    std::printf(
        "\nGround truth without an image step: %.1f%% of its length (no grey-level step of 2 or "
        "more across the edge within 2 px: model edges that are not in the rendered scene); "
        "\"recall where the image steps\" leaves that length out.\n",
        100.0 * total.stepless_share());
    std::printf(
        "\n(Precision counts all detections, including those on the ViSP cube and the "
        "floor walls of the scene, which are not part of the chateau model.)\n");
  }
  return 0;
}
