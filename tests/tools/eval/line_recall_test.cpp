// The line recall/precision metric on constructed cases with known answers, the Castle-simu
// ground truth (pose convention), and the tribors extractor's recall there as a regression gate.
#include "tools/eval/line_recall.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <numbers>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "core/geometry/camera.hpp"
#include "core/geometry/pose.hpp"
#include "core/lines/segment_detector.hpp"
#include "core/wireframe/visibility.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/common/image_io.hpp"

namespace tribors::tools {
namespace {

constexpr double kTol = 1e-9;
/// Regression gate for the extractor on Castle-simu with default options (see README: measured
/// 0.887; OpenCV's LSD 0.83, FastLineDetector 0.84, EdgeDrawing 0.87 with the same metric).
constexpr double kMinCastleRecall = 0.875;

Segment Seg(double x1, double y1, double x2, double y2) {
  Segment s;
  s.x1 = static_cast<float>(x1), s.y1 = static_cast<float>(y1);
  s.x2 = static_cast<float>(x2), s.y2 = static_cast<float>(y2);
  return s;
}

GtEdge Gt(double x1, double y1, double x2, double y2) {
  return {Eigen::Vector2d(x1, y1), Eigen::Vector2d(x2, y2)};
}

TEST(LineRecall, ExactAndOffsetDetections) {
  const std::vector<GtEdge> gt = {Gt(10, 50, 110, 50)};  // 100 px
  const std::vector<Segment> exact = {Seg(10, 50, 110, 50)};
  LineScore s = ScoreLines(gt, exact);
  EXPECT_NEAR(s.recall(), 1.0, kTol);
  EXPECT_NEAR(s.precision(), 1.0, kTol);
  EXPECT_NEAR(s.gt_length_px, 100.0, kTol);
  // 1.5 px beside the edge counts, 2.5 px does not.
  s = ScoreLines(gt, std::vector<Segment>{Seg(10, 51.5, 110, 51.5)});
  EXPECT_NEAR(s.recall(), 1.0, kTol);
  EXPECT_NEAR(s.precision(), 1.0, kTol);
  s = ScoreLines(gt, std::vector<Segment>{Seg(10, 47.5, 110, 47.5)});
  EXPECT_NEAR(s.recall(), 0.0, kTol);
  EXPECT_NEAR(s.precision(), 0.0, kTol);
}

TEST(LineRecall, AngleTolerance) {
  const std::vector<GtEdge> gt = {Gt(0, 0, 100, 0)};
  auto tilted = [](double deg) {
    const double a = deg * std::numbers::pi / 180.0;
    // Through the middle of the edge, so that the distance alone would still match near it.
    return Seg(50 - 50 * std::cos(a), -50 * std::sin(a), 50 + 50 * std::cos(a), 50 * std::sin(a));
  };
  EXPECT_GT(ScoreLines(gt, std::vector<Segment>{tilted(2.0)}).recall(), 0.99);
  // 5 degrees: samples near the crossing are within 2 px but the angle is off, so none count.
  const LineScore s = ScoreLines(gt, std::vector<Segment>{tilted(5.0)});
  EXPECT_NEAR(s.recall(), 0.0, kTol);
  EXPECT_NEAR(s.precision(), 0.0, kTol);
  // The direction of a segment does not matter (undirected lines).
  EXPECT_NEAR(ScoreLines(gt, std::vector<Segment>{Seg(100, 0, 0, 0)}).recall(), 1.0, kTol);
}

TEST(LineRecall, PartialCoverageShortEdgesAndPrecision) {
  const std::vector<GtEdge> gt = {Gt(0, 0, 100, 0), Gt(0, 20, 8, 20)};  // second: < 10 px
  // Half of the long edge, plus a segment far from everything of the same length.
  const std::vector<Segment> det = {Seg(0, 0, 50, 0), Seg(0, 80, 50, 80)};
  const LineScore s = ScoreLines(gt, det);
  EXPECT_NEAR(s.gt_length_px, 100.0, kTol);  // the 8 px edge does not count for recall
  // Samples at x = 1, 3, ..., 99 (every 2 px); those up to x = 51 are within 2 px of (50, 0).
  EXPECT_NEAR(s.recall(), 26.0 / 50.0, kTol);
  EXPECT_NEAR(s.precision(), 0.5, kTol);
  // A detection on the short edge is a true detection (precision), not recall.
  const LineScore t = ScoreLines(gt, std::vector<Segment>{Seg(0, 20, 8, 20)});
  EXPECT_NEAR(t.precision(), 1.0, kTol);
  EXPECT_NEAR(t.recall(), 0.0, kTol);
  // Point-to-segment distance, not point-to-line: a collinear detection beyond the end of the
  // edge is more than 2 px away from it.
  const LineScore u = ScoreLines(gt, std::vector<Segment>{Seg(103, 0, 150, 0)});
  EXPECT_NEAR(u.recall(), 0.0, kTol);
  // Nothing to find / nothing found.
  EXPECT_NEAR(ScoreLines({}, det).recall(), 1.0, kTol);
  EXPECT_NEAR(ScoreLines(gt, {}).precision(), 1.0, kTol);
  EXPECT_NEAR(PointSegmentDistance({5, 3}, {0, 0}, {10, 0}), 3.0, kTol);
  EXPECT_NEAR(PointSegmentDistance({13, 4}, {0, 0}, {10, 0}), 5.0, kTol);
}

TEST(LineRecall, ImageAuditFindsGroundTruthWithoutAStep) {
  // 120 x 60 frame: grey 100 left of x = 59.5, 106 right of it (a 6-level step), flat elsewhere.
  std::vector<std::uint8_t> px(120 * 60);
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 120; ++x)
      px[static_cast<std::size_t>(y * 120 + x)] = x < 60 ? 100 : 106;
  const ImageView img{px.data(), 120, 60, 120};
  // One edge on the step, one in the flat left part 20 px from it; found: only the real one.
  const std::vector<GtEdge> gt = {Gt(59.5, 5, 59.5, 55), Gt(30, 5, 30, 55)};
  const std::vector<Segment> det = {Seg(59.5, 5, 59.5, 55)};
  const LineScore s = ScoreLines(gt, det, {}, &img);
  EXPECT_NEAR(s.recall(), 0.5, kTol);
  EXPECT_NEAR(s.gt_stepless_px, 50.0, kTol);
  EXPECT_NEAR(s.gt_stepless_matched_px, 0.0, kTol);
  EXPECT_NEAR(s.stepless_share(), 0.5, kTol);
  EXPECT_NEAR(s.recall_where_image_steps(), 1.0, kTol);
  // The step is found up to the distance tolerance away (1.5 px: yes; at 6 px: no).
  const std::vector<GtEdge> near = {Gt(58, 5, 58, 55)}, far = {Gt(54, 5, 54, 55)};
  EXPECT_NEAR(ScoreLines(near, det, {}, &img).gt_stepless_px, 0.0, kTol);
  EXPECT_NEAR(ScoreLines(far, det, {}, &img).gt_stepless_px, 50.0, kTol);
  // A step below min_step_grey counts as none; without an image there is no audit.
  LineMatchParams strict;
  strict.min_step_grey = 7.0;
  EXPECT_NEAR(ScoreLines(gt, det, strict, &img).gt_stepless_px, 100.0, kTol);
  EXPECT_NEAR(ScoreLines(gt, det).gt_stepless_px, 0.0, kTol);
  EXPECT_NEAR(ScoreLines(gt, det).recall_where_image_steps(), 0.5, kTol);
}

TEST(LineRecall, ScoresAddUp) {
  LineScore a{100, 80, 50, 25}, b{100, 60, 50, 50};
  a += b;
  EXPECT_NEAR(a.recall(), 0.7, kTol);
  EXPECT_NEAR(a.precision(), 0.75, kTol);
}

/// Mean gradient magnitude of the image along the ground-truth edges: large when the model
/// projects onto the rendered part.
double EdgeSupport(const cv::Mat& img, const std::vector<GtEdge>& edges) {
  double sum = 0;
  int n = 0;
  for (const GtEdge& e : edges) {
    const double len = (e.b - e.a).norm();
    for (double t = 0; t <= len; t += 2.0) {
      const Eigen::Vector2d p = e.a + (e.b - e.a) * (t / len);
      const int x = static_cast<int>(std::lround(p.x())), y = static_cast<int>(std::lround(p.y()));
      if (x < 2 || y < 2 || x >= img.cols - 2 || y >= img.rows - 2) continue;
      // The largest step within 2 px across, in either direction.
      int best = 0;
      for (int d = -2; d <= 2; ++d) {
        best = std::max(best, std::abs(img.at<uchar>(y + d, x + 1) - img.at<uchar>(y + d, x - 1)));
        best = std::max(best, std::abs(img.at<uchar>(y + 1, x + d) - img.at<uchar>(y - 1, x + d)));
      }
      sum += best;
      ++n;
    }
  }
  return n ? sum / n : 0.0;
}

TEST(CastleSimu, GroundTruthFitsTheImages) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  const std::vector<GtImage> gt = CastleSimuGroundTruth(test::VispPath(""));
  ASSERT_EQ(gt.size(), 40u);
  for (const GtImage& g : gt) {
    ASSERT_GE(g.edges.size(), 8u) << g.image_path;
    const cv::Mat img = ReadGrey(g.image_path);
    EXPECT_EQ(img.cols, 640);
    EXPECT_EQ(img.rows, 480);
    // The projected edges lie on image edges (tens of grey levels); with the inverse pose the
    // model would land elsewhere or behind the camera.
    EXPECT_GT(EdgeSupport(img, g.edges), 25.0) << g.image_path;
    for (const GtEdge& e : g.edges) {
      for (const Eigen::Vector2d& p : {e.a, e.b}) {
        EXPECT_GE(p.x(), -0.5 - 1e-9);
        EXPECT_LE(p.x(), 639.5 + 1e-9);
        EXPECT_GE(p.y(), -0.5 - 1e-9);
        EXPECT_LE(p.y(), 479.5 + 1e-9);
      }
    }
  }
}

TEST(CastleSimu, PoseFilesAreCameraFromModel) {
  // The same projection with the inverse of the matrices does not fit the renders.
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  const std::string dir = test::VispPath("mbt-depth/Castle-simu");
  const Wireframe model = LoadCad(dir + "/Models/chateau.cao");
  Visibility visibility(model);
  const Camera camera(640, 480, 700, 700, 320, 240);
  std::vector<VisiblePiece> pieces(visibility.MaxPieces());
  const std::vector<GtImage> gt = CastleSimuGroundTruth(test::VispPath(""));
  for (int i : {1, 20, 40}) {
    std::ifstream in(dir + "/CameraPose/Camera_" + std::string(i < 10 ? "00" : "0") +
                     std::to_string(i) + ".txt");
    Eigen::Matrix4d m;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c)
        in >> m(r, c);
    ASSERT_TRUE(in) << i;
    Pose as_given;
    as_given.R = m.topLeftCorner<3, 3>();
    as_given.t = m.topRightCorner<3, 1>();
    std::vector<GtEdge> inverse_edges;
    const int n = visibility.Compute(as_given.inverse(), camera, pieces, 0.5);
    for (int k = 0; k < n; ++k) {
      const VisiblePiece& p = pieces[static_cast<std::size_t>(k)];
      const bool inside = p.p0.x() >= 0 && p.p0.x() < 640 && p.p0.y() >= 0 && p.p0.y() < 480 &&
                          p.p1.x() >= 0 && p.p1.x() < 640 && p.p1.y() >= 0 && p.p1.y() < 480;
      if (inside) inverse_edges.push_back({p.p0, p.p1});
    }
    const cv::Mat img = ReadGrey(gt[static_cast<std::size_t>(i - 1)].image_path);
    EXPECT_LT(EdgeSupport(img, inverse_edges),
              0.3 * EdgeSupport(img, gt[static_cast<std::size_t>(i - 1)].edges))
        << i;
  }
}

TEST(CastleSimu, TriborsRecallGate) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  const std::vector<GtImage> gt = CastleSimuGroundTruth(test::VispPath(""));
  SegmentDetectorOptions options;
  options.max_width = 640;
  options.max_height = 480;
  SegmentDetector detector(options);
  FixedVector<Segment> segments(options.max_segments);
  LineScore total;
  for (const GtImage& g : gt) {
    const cv::Mat img = ReadGrey(g.image_path);
    ASSERT_EQ(detector.Detect(View(img), segments), DetectStatus::kOk) << g.image_path;
    const ImageView view = View(img);
    total += ScoreLines(g.edges, segments.span(), {}, &view);
  }
  RecordProperty("castle_recall", std::to_string(total.recall()));
  RecordProperty("castle_recall_where_image_steps",
                 std::to_string(total.recall_where_image_steps()));
  // About 3% of the ground truth has no step in the image (floor-polygon edges inside the
  // rendered floor; measured 3.1%); where the image steps, the extractor finds >= 90% (0.915).
  EXPECT_GT(total.stepless_share(), 0.02);
  EXPECT_LT(total.stepless_share(), 0.05);
  EXPECT_GE(total.recall_where_image_steps(), 0.90);
  RecordProperty("castle_precision", std::to_string(total.precision()));
  EXPECT_GE(total.recall(), kMinCastleRecall);
  EXPECT_GT(total.precision(), 0.25);  // detections on the ViSP cube are not in the model
}

}  // namespace
}  // namespace tribors::tools
