// Recognition end to end on the real ViSP cube sequence with a model trained on renders only.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "core/clock.hpp"
#include "core/model/model_view.hpp"
#include "core/model/model_wireframe.hpp"
#include "core/recognizer.hpp"
#include "tests/support/cube_model.hpp"
#include "tests/support/same_result.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/steady_clock.hpp"
#include "tools/eval/edge_contrast.hpp"
#include "tools/eval/pose_eval.hpp"
#include "tools/render/random.hpp"
#include "tools/render/renderer.hpp"
#include "tools/render/view_sampling.hpp"
#include "tools/train/model_builder.hpp"
#include "tools/train/trainer.hpp"

namespace tribors::tools {
namespace {

/// One cube model (trained once for the suite) and the reference poses of the real sequence.
class RecognizeCube : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_ = new test::CubeModel(test::TrainCubeModel(0.8, 200, 16));
    if (const char* keep = std::getenv("TRIBORS_KEEP_MODEL"))  // for manual profiling runs
      WriteModelFile(keep, BuildModelData(model_->cube, model_->camera, model_->options,
                                          model_->trained, {}, 1));
    truth_ = new std::map<int, Pose>;
    for (const auto& p : ReadPoses(test::DataPath("visp-cube/reference_poses.txt")))
      (*truth_)[p.frame] = p.camera_from_model;
  }
  static void TearDownTestSuite() {
    delete model_;
    delete truth_;
  }
  void SetUp() override {
    std::string error;
    ASSERT_TRUE(view_.Open({model_->bytes.data(), model_->bytes.size_bytes}, &error)) << error;
  }
  std::unique_ptr<Recognizer> MakeRecognizer(
      int max_hypotheses = RecognizerLimits{}.max_hypotheses,
      const RecognizerOptions& options = RecognizerOptions{},
      int stall_hypotheses = RecognizerLimits{}.stall_hypotheses) {
    RecognizerLimits limits;
    limits.time_budget_ms = 0;
    limits.max_hypotheses = max_hypotheses;
    limits.stall_hypotheses = stall_hypotheses;
    auto rec = std::make_unique<Recognizer>(view_, model_->camera, limits, options, clock_);
    EXPECT_TRUE(rec->ok()) << rec->error();
    return rec;
  }
  static cv::Mat Frame(int f) {
    char name[64];
    std::snprintf(name, sizeof name, "mbt/cube/image%04d.pgm", f);
    return ReadGrey(test::VispPath(name));
  }
  /// Pose errors of an estimate against a true pose, modulo the cube's rotations.
  static PoseError Compare(const Pose& estimate, const Pose& truth) {
    const Wireframe& cube = model_->cube;
    const Eigen::Vector3d centre = 0.5 * (cube.BoundsMin() + cube.BoundsMax());
    return ComparePoses(estimate, truth, cube, model_->camera, SymmetryRotations(Symmetry::kCube),
                        centre);
  }
  /// A match within 5 px of `truth` (the grading of `tribors eval`).
  static bool NearTruth(const Result& res, const Pose& truth) {
    return res.status == Status::kMatch &&
           Compare(res.camera_from_model, truth).max_reprojection_px <= 5.0;
  }
  /// The conditions of the recognizer's tight fit (Impl::FitsTightly) on an accepted pose.
  static void ExpectFitsTightly(const Result& a) {
    const RecognizerOptions d;
    EXPECT_GE(a.lines_matched, d.min_evidence_tight_matched);
    EXPECT_LE(a.residual_px, d.fitted_edges_tight_residual_px);
  }
  /// Maximum vertex reprojection error against the reference of a real frame.
  static double Error(const Pose& estimate, int frame) {
    return Compare(estimate, truth_->at(frame)).max_reprojection_px;
  }

  /// Verification from the true pose of each render with the default options and with
  /// `without` (an acceptance route turned off): how many end within 5 px either way. Unless
  /// `only_adds` is false (a setting that is not a route), the route may only add acceptances;
  /// each pose only it accepts is printed and passed to `check`.
  struct RouteCounts {
    int with = 0, without = 0, only_with = 0;
  };
  template <typename Renders, typename Check>
  RouteCounts CompareRoute(const Renders& renders, const RecognizerOptions& without, Check check,
                           bool only_adds = true) {
    auto rec = MakeRecognizer();
    auto without_rec = MakeRecognizer(RecognizerLimits{}.max_hypotheses, without);
    RouteCounts c;
    for (const auto& r : renders) {
      const Result a = rec->VerifyFrom(View(r.image), 0, r.truth);
      const Result b = without_rec->VerifyFrom(View(r.image), 0, r.truth);
      const bool ok_a = NearTruth(a, r.truth);
      const bool ok_b = NearTruth(b, r.truth);
      c.with += ok_a;
      c.without += ok_b;
      if (only_adds) {
        EXPECT_TRUE(ok_a || !ok_b) << "the route only adds acceptances";
      }
      if (ok_a && !ok_b) {
        ++c.only_with;
        std::printf("accepted only through the route: evidence %.2f, residual %.2f px, %d lines\n",
                    a.evidence, a.residual_px, a.lines_matched);
        check(a);
      }
    }
    return c;
  }

  /// CompareRoute() on the 200 renders of the README's suite of `seed` (an occluder each for odd
  /// seeds; defined below SuiteRenders()), the counts printed.
  template <typename Check>
  RouteCounts CompareRouteOnSuite(int seed, const RecognizerOptions& without, Check check);

  static test::CubeModel* model_;
  static std::map<int, Pose>* truth_;
  model::ModelView view_;
  SteadyClock clock_;
};
test::CubeModel* RecognizeCube::model_ = nullptr;
std::map<int, Pose>* RecognizeCube::truth_ = nullptr;

TEST_F(RecognizeCube, RealFramesTrainedOnRendersOnly) {
  auto rec = MakeRecognizer();
  int correct = 0, n = 0;
  for (int f = 0; f <= 185; f += 5) {
    const Result res = rec->Recognize(View(Frame(f)));
    ++n;
    double err = -1;
    if (res.status == Status::kMatch) {
      err = Error(res.camera_from_model, f);
      correct += err <= 5.0;
    }
    std::printf(
        "frame %3d: %s %s score %.2f evidence %.2f lines %d hyp %d err %.1f px, %.1f ms "
        "(segments %d, %.1f ms)\n",
        f, ToString(res.status), ToString(res.reason), res.score, res.evidence, res.lines_matched,
        res.hypotheses, err, res.time_ns * 1e-6, res.segments, res.segments_ns * 1e-6);
  }
  std::printf("correct %d / %d\n", correct, n);
  // Regression gate, a little below the measured share (38 / 38, clang ASan tree 37 / 38; see
  // README for the full sequence).
  EXPECT_GE(correct, n * 95 / 100);
}

// A search region (a smart camera's search window) around the cube finds it as the whole frame
// does, from the segments inside the region only, in frame coordinates; a region beside the cube
// finds nothing; a region outside the frame leaves the recognizer unusable, saying why.
TEST_F(RecognizeCube, ASearchRegionAroundTheCubeFindsItAndOneBesideItDoesNot) {
  auto whole = MakeRecognizer();
  const Camera& cam = model_->camera;
  for (int f : {0, 60, 120, 180}) {
    const cv::Mat frame = Frame(f);
    double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
    for (const Eigen::Vector3d& v : model_->cube.vertices) {
      const Eigen::Vector2d p = cam.Project(truth_->at(f).apply(v));
      x0 = std::min(x0, p.x());
      y0 = std::min(y0, p.y());
      x1 = std::max(x1, p.x());
      y1 = std::max(y1, p.y());
    }
    RecognizerOptions around;
    around.region.x = std::max(0, static_cast<int>(x0) - 30);
    around.region.y = std::max(0, static_cast<int>(y0) - 30);
    around.region.width = std::min(cam.width(), static_cast<int>(x1) + 31) - around.region.x;
    around.region.height = std::min(cam.height(), static_cast<int>(y1) + 31) - around.region.y;
    auto rec = MakeRecognizer(RecognizerLimits{}.max_hypotheses, around);
    const Result in = rec->Recognize(View(frame));
    ASSERT_TRUE(NearTruth(in, truth_->at(f))) << "frame " << f << ": " << ToString(in.reason);
    const Result all = whole->Recognize(View(frame));
    EXPECT_LT(in.segments, all.segments) << "frame " << f;
    const SearchRegion& r = around.region;
    for (const Segment& s : rec->last_segments()) {
      for (const auto& [x, y] : {std::pair{s.x1, s.y1}, std::pair{s.x2, s.y2}}) {
        EXPECT_GE(x, r.x - 0.5f);
        EXPECT_LE(x, r.x + r.width - 0.5f);
        EXPECT_GE(y, r.y - 0.5f);
        EXPECT_LE(y, r.y + r.height - 0.5f);
      }
    }
    // 100 x 100 px in the frame corner farthest from the cube.
    RecognizerOptions beside;
    const bool left = x0 + x1 > cam.width(), top = y0 + y1 > cam.height();
    beside.region = {left ? 0 : cam.width() - 100, top ? 0 : cam.height() - 100, 100, 100};
    const Result out =
        MakeRecognizer(RecognizerLimits{}.max_hypotheses, beside)->Recognize(View(frame));
    EXPECT_NE(out.status, Status::kMatch) << "frame " << f;
    std::printf("frame %d: region %dx%d: %d segments (whole frame %d), %.2f ms (%.2f ms)\n", f,
                r.width, r.height, in.segments, all.segments, in.time_ns * 1e-6,
                all.time_ns * 1e-6);
  }
  RecognizerOptions outside;
  outside.region = {600, 0, 100, 480};
  RecognizerLimits limits;
  Recognizer bad(view_, cam, limits, outside, clock_);
  EXPECT_FALSE(bad.ok());
  EXPECT_EQ(bad.error(),
            "region: [600, 0, 100, 480] is not inside the 640x480 frame (expected [x, y, width, "
            "height] with x, y >= 0, width and height >= 16, x + width <= 640, y + height <= "
            "480; [] = the whole frame)");
  EXPECT_EQ(bad.Recognize(View(Frame(0))).status, Status::kFault);
}

// Limits out of range are refused with a reason, before anything is sized from them: a
// search_segments of -1 or 100000 ended the constructor in std::length_error / bad_alloc.
TEST_F(RecognizeCube, LimitsOutOfRangeAreRefusedNotAllocated) {
  const Camera& cam = model_->camera;
  for (const int segments : {-1, 100000, 1 << 30}) {
    RecognizerLimits limits;
    limits.search_segments = segments;
    limits.max_segments = segments;
    Recognizer bad(view_, cam, limits, RecognizerOptions{}, clock_);
    EXPECT_FALSE(bad.ok()) << segments;
    EXPECT_EQ(bad.error(), "max_segments: expected 3..65535") << segments;
    EXPECT_EQ(bad.Recognize(View(Frame(0))).status, Status::kFault);
  }
}

// A frame with more segments than max_segments is searched in what the extractor kept (the first
// found, top of the frame first); when that holds no match the reject says too_many_segments,
// not not_verified (which blamed the part) or timeout. The next frame that fits says otherwise.
TEST_F(RecognizeCube, AFrameOverTheSegmentCapacityIsRejectedAsTooManySegments) {
  RecognizerLimits limits;
  limits.max_segments = 4;
  limits.search_segments = 4;
  Recognizer few(view_, model_->camera, limits, RecognizerOptions{}, clock_);
  ASSERT_TRUE(few.ok()) << few.error();
  const Result over = few.Recognize(View(Frame(0)));
  EXPECT_EQ(over.status, Status::kReject);
  EXPECT_EQ(over.reason, RejectReason::kTooManySegments);
  EXPECT_EQ(over.segments, 4);
  EXPECT_STREQ(ToString(over.reason), "too_many_segments");
  const cv::Mat grey(480, 640, CV_8UC1, cv::Scalar(128));  // no segment at all
  EXPECT_EQ(few.Recognize(View(grey)).reason, RejectReason::kNoSegments);
  // With the default capacity the same frame is a match.
  EXPECT_EQ(MakeRecognizer()->Recognize(View(Frame(0))).status, Status::kMatch);
}

// A grid of square tiles shows a face-on cube in every tile; the search accepted one (with a
// sliver in the gap between tiles, 4-5 lines, score 0.75-0.92). Its segments repeat shifted by
// the grid's pitch: the pose is not accepted, and the frame is a repeated_pattern reject. Without
// the check the same frames were matches.
TEST_F(RecognizeCube, AGridOfSquaresIsARepeatedPatternNotACube) {
  RecognizerOptions without;
  without.reject_repeated = false;
  auto with_rec = MakeRecognizer();
  auto without_rec = MakeRecognizer(RecognizerLimits{}.max_hypotheses, without);
  std::mt19937 rng(43);
  std::normal_distribution<double> noise(0.0, 2.8);
  int rejected = 0, matched_without = 0;
  for (const auto& [tile, pitch] : {std::pair{66, 80}, std::pair{30, 40}}) {
    cv::Mat grid(480, 640, CV_8UC1);
    for (int y = 0; y < 480; ++y)
      for (int x = 0; x < 640; ++x) {
        const bool in = (x % pitch) < tile && (y % pitch) < tile;
        grid.at<std::uint8_t>(y, x) =
            cv::saturate_cast<std::uint8_t>((in ? 220.0 : 40.0) + noise(rng));
      }
    const Result r = with_rec->Recognize(View(grid));
    EXPECT_EQ(r.status, Status::kReject) << tile;
    rejected += r.reason == RejectReason::kRepeatedPattern;
    matched_without += without_rec->Recognize(View(grid)).status == Status::kMatch;
  }
  EXPECT_EQ(rejected, 2);
  EXPECT_EQ(matched_without, 2);  // what the check is for
  EXPECT_STREQ(ToString(RejectReason::kRepeatedPattern), "repeated_pattern");
  // A single part is no pattern: the real frames keep their matches (the whole sequence and the
  // renders are measured in README "Recognition").
  for (int f : {0, 60, 120, 184})
    EXPECT_EQ(with_rec->Recognize(View(Frame(f))).status, Status::kMatch) << f;
}

// A residual limit given in the options applies as given: below the model's floor of 1.5 px it
// rejects poses that fit worse (it was floored at 1.5 px: --max-residual 0.01 accepted 0.79).
TEST_F(RecognizeCube, AnExplicitResidualLimitAppliesBelowTheModelsFloor) {
  const Result base = MakeRecognizer()->Recognize(View(Frame(0)));
  ASSERT_EQ(base.status, Status::kMatch);
  ASSERT_GT(base.residual_px, 0.05f);
  RecognizerOptions strict;
  strict.max_residual_px = 0.5 * base.residual_px;
  const Result tight =
      MakeRecognizer(RecognizerLimits{}.max_hypotheses, strict)->Recognize(View(Frame(0)));
  if (tight.status == Status::kMatch) {
    EXPECT_LE(tight.residual_px, strict.max_residual_px);
  }
  strict.max_residual_px = 0.01;
  EXPECT_NE(
      MakeRecognizer(RecognizerLimits{}.max_hypotheses, strict)->Recognize(View(Frame(0))).status,
      Status::kMatch);
}

// Verification started at the reference pose keeps it (within the reference's own accuracy).
TEST_F(RecognizeCube, VerifyFromTheReferencePoseConfirmsIt) {
  auto rec = MakeRecognizer();
  for (int f : {0, 40, 80, 120, 160}) {
    const Result res = rec->VerifyFrom(View(Frame(f)), 0, truth_->at(f));
    ASSERT_EQ(res.status, Status::kMatch) << "frame " << f << ": " << ToString(res.reason);
    EXPECT_EQ(res.hypotheses, 1);
    EXPECT_LE(Error(res.camera_from_model, f), 3.0) << "frame " << f;
    EXPECT_GE(res.evidence, 0.8f) << "frame " << f;
    EXPECT_FALSE(rec->last_matches().empty());
  }
}

// Wrong-but-close hypotheses: the reference pose moved by half a cube edge, or turned by 30
// degrees about the cube's centre. Verification may pull such a start back onto the cube, but
// it must never accept a pose that is off.
TEST_F(RecognizeCube, VerifierNeverAcceptsAWrongButCloseHypothesis) {
  auto rec = MakeRecognizer();
  const Eigen::Vector3d centre = 0.5 * (model_->cube.BoundsMin() + model_->cube.BoundsMax());
  int rejected = 0, tried = 0;
  for (int f : {10, 60, 110, 150}) {
    const cv::Mat img = Frame(f);
    const Pose ref = truth_->at(f);
    std::vector<Pose> starts;
    for (const Eigen::Vector3d& shift : {Eigen::Vector3d(0.042, 0, 0), Eigen::Vector3d(0, 0.042, 0),
                                         Eigen::Vector3d(-0.042, 0.042, 0)}) {
      Pose p = ref;
      p.t += shift;
      starts.push_back(p);
    }
    for (const Eigen::Vector3d& axis : {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0)}) {
      const Eigen::Matrix3d turn = Eigen::AngleAxisd(30 * M_PI / 180, axis).toRotationMatrix();
      Pose p;
      p.R = ref.R * turn;  // about the cube's centre
      p.t = ref.apply(centre) - p.R * centre;
      starts.push_back(p);
    }
    for (const Pose& start : starts) {
      const Result res = rec->VerifyFrom(View(img), 0, start);
      ++tried;
      if (res.status != Status::kMatch) {
        ++rejected;
        EXPECT_EQ(res.reason, RejectReason::kNotVerified);
        continue;
      }
      EXPECT_LE(Error(res.camera_from_model, f), 5.0) << "frame " << f << ": accepted a wrong pose";
    }
  }
  std::printf("%d of %d wrong starts rejected, the others refined back onto the cube\n", rejected,
              tried);
}

// The starts of `tribors eval --wrong-starts` (moved by a quarter to a whole cube, turned 20-30
// deg) on every fourth real frame: a few converge to a wrong pose that passes (mostly face-on
// views, whose tilt the slivers of the side faces barely fix), far fewer than a looser
// acceptance lets through. Counting edges found only by their steps from an evidence of 0.8
// (as 977c39d did) accepts about twice as many wrong poses.
TEST_F(RecognizeCube, FewWrongButCloseStartsPassVerification) {
  RecognizerOptions loose;
  loose.fitted_edges_evidence = 0.8;
  auto rec = MakeRecognizer();
  auto loose_rec = MakeRecognizer(RecognizerLimits{}.max_hypotheses, loose);
  const Wireframe& cube = model_->cube;
  const Eigen::Vector3d centre = 0.5 * (cube.BoundsMin() + cube.BoundsMax());
  const double size = (cube.BoundsMax() - cube.BoundsMin()).maxCoeff();
  int tried = 0, back = 0, wrong = 0, loose_wrong = 0;
  for (int f = 0; f <= 185; f += 4) {
    const cv::Mat img = Frame(f);
    for (const WrongStart& s : WrongStarts(truth_->at(f), centre, size)) {
      ++tried;
      const Result r = rec->VerifyFrom(View(img), 0, s.pose);
      if (r.status == Status::kMatch) {
        const double err = Error(r.camera_from_model, f);
        back += err <= 5.0;
        wrong += err > 5.0;
        if (err > 5.0)
          std::printf("frame %d, start %s: accepted %.1f px off (evidence %.2f, %d lines)\n", f,
                      s.name, err, r.evidence, r.lines_matched);
      }
      const Result l = loose_rec->VerifyFrom(View(img), 0, s.pose);
      loose_wrong += l.status == Status::kMatch && Error(l.camera_from_model, f) > 5.0;
    }
  }
  std::printf(
      "%d wrong starts: %d refined back onto the cube, %d accepted wrong; %d with "
      "fitted_edges_evidence 0.8\n",
      tried, back, wrong, loose_wrong);
  EXPECT_GT(back, 0);
  EXPECT_LE(wrong, tried * 15 / 1000);        // measured 8 of 1,034 (16 before evidence_trim_px)
  EXPECT_GT(loose_wrong, wrong + wrong / 2);  // measured 18 (32 before evidence_trim_px)
}

// A calibration target (mire-2, every 5th frame of 101-251, resized to 640x480; of every 5th
// frame of all 501, only 166 and 171 were accepted without the margin) with many hypotheses: its
// dot grid gives poses whose edges find steps (evidence about 0.7) and whose lines run on past
// the vertices (continuation about 0.5), each within its own limit. The margin between the two
// (min_evidence_margin) rejects them; without it some are accepted.
TEST_F(RecognizeCube, APatternWithWeakEvidenceAndLinesGoingOnIsNoMatch) {
  RecognizerOptions no_margin;
  no_margin.min_evidence_margin = 0;
  auto rec = MakeRecognizer(1024);
  auto no_margin_rec = MakeRecognizer(1024, no_margin);
  int accepted = 0, accepted_without = 0, frames = 0;
  for (int f = 101; f <= 251; f += 5) {
    char name[64];
    std::snprintf(name, sizeof name, "mire-2/image.%04d.pgm", f);
    cv::Mat frame;
    cv::resize(ReadGrey(test::VispPath(name)), frame, cv::Size(640, 480), 0, 0, cv::INTER_LINEAR);
    ++frames;
    const Result a = rec->Recognize(View(frame));
    const Result b = no_margin_rec->Recognize(View(frame));
    accepted += a.status == Status::kMatch;
    accepted_without += b.status == Status::kMatch;
    if (b.status == Status::kMatch)
      std::printf("%s: accepted without the margin, evidence %.2f, continuation %.2f\n", name,
                  b.evidence, b.continuation);
  }
  std::printf("%d calibration-target frames: %d accepted, %d without the margin\n", frames,
              accepted, accepted_without);
  EXPECT_EQ(accepted, 0);
  EXPECT_GT(accepted_without, 0);
}

// Real frames of other scenes. The AprilTag benchmark's checkerboard floor outlines cube-like
// hexagons (lines that run on past the would-be vertices), the calibration grid and the castle
// scenes hold squares and boxes. Many hypotheses, no time limit: still no match.
TEST_F(RecognizeCube, NoMatchOnFramesWithoutTheCube) {
  auto rec = MakeRecognizer(512);
  const std::vector<std::string> negatives = {"AprilTag/benchmark/640x480/tag36_11_640x480.png",
                                              "AprilTag/AprilTag.pgm",
                                              "calibration/grid36-01.pgm",
                                              "calibration/grid36-03.pgm",
                                              "mbt-depth/castel/castel/image_0000.pgm",
                                              "mbt-depth/castel/castel/image_0005.pgm",
                                              "mbt-depth/castel/castel/image_0015.pgm",
                                              "mbt-depth/castel/castel/image_0025.pgm"};
  // Frames of other sizes, resized to the camera's 640x480: a calibration target (mire), line
  // and ellipse tracking scenes, a painting, and the drawing of a circle whose best hypothesis
  // came nearest to acceptance among 180 negatives (evidence 0.64 < min_evidence 0.7).
  const std::vector<std::string> resized = {"mire-2/image.0001.pgm", "mire-2/image.0251.pgm",
                                            "line/image.0001.pgm",   "ellipse-1/image.0001.pgm",
                                            "Klimt/Klimt.pgm",       "circle/circle.pgm"};
  std::vector<std::pair<std::string, cv::Mat>> frames;
  for (const std::string& name : negatives)
    frames.emplace_back(name, ReadGrey(test::VispPath(name)));
  for (const std::string& name : resized) {
    cv::Mat frame;
    cv::resize(ReadGrey(test::VispPath(name)), frame, cv::Size(640, 480), 0, 0, cv::INTER_LINEAR);
    frames.emplace_back(name + " (resized)", frame);
  }
  for (const auto& [name, frame] : frames) {
    const Result res = rec->Recognize(View(frame));
    EXPECT_EQ(res.status, Status::kReject) << name << ": score " << res.score << " evidence "
                                           << res.evidence << " continuation " << res.continuation;
    EXPECT_TRUE(rec->last_matches().empty());
  }
}

// Other model triplets (the cube's symmetric corner views, neighbouring classes) often give an
// image triplet the same initial pose. Such a repeat is skipped and does not count: on frames
// without the cube the search still verifies max_hypotheses different starts.
TEST_F(RecognizeCube, RepeatedStartsAreSkippedAndNotCounted) {
  RecognizerOptions no_skip;
  no_skip.duplicate_start_deg = 0;
  auto rec = MakeRecognizer();
  auto no_skip_rec = MakeRecognizer(RecognizerLimits{}.max_hypotheses, no_skip);
  int skipped = 0, frames = 0;
  for (const char* name : {"calibration/grid36-01.pgm", "mbt-depth/castel/castel/image_0000.pgm",
                           "mbt-depth/castel/castel/image_0015.pgm", "AprilTag/AprilTag.pgm"}) {
    const cv::Mat frame = ReadGrey(test::VispPath(name));
    const Result a = rec->Recognize(View(frame));
    const Result b = no_skip_rec->Recognize(View(frame));
    EXPECT_EQ(a.status, Status::kReject) << name;
    EXPECT_EQ(b.duplicate_starts, 0) << name;
    if (a.reason == RejectReason::kNotVerified &&
        b.hypotheses == RecognizerLimits{}.max_hypotheses) {
      EXPECT_EQ(a.hypotheses, RecognizerLimits{}.max_hypotheses) << name;
    }
    std::printf("%s: %d hypotheses verified, %d repeated starts skipped\n", name, a.hypotheses,
                a.duplicate_starts);
    skipped += a.duplicate_starts;
    ++frames;
  }
  EXPECT_GT(skipped, frames);  // repeats are common, not a rarity
}

// Renders with known answers: random views of the cube over the whole sphere at 0.45-0.75 m,
// textured faces, random lights, a cluttered background and, on every second render, an
// occluder over part of the cube's outline.
struct Render {
  cv::Mat image;
  Pose truth;
  bool occluded = false;
};

/// Textured cube renders with clutter from `views` between `min_m` and `max_m` [m]; the scene of
/// render i has the seed seed_of(i) and occluders_of(i) occluders.
template <typename SeedOf, typename OccludersOf>
std::vector<Render> RendersOf(const Wireframe& cube, const Camera& camera, int views,
                              std::uint64_t view_seed, double min_m, double max_m, SeedOf seed_of,
                              OccludersOf occluders_of) {
  Renderer renderer(cube, camera);
  ViewRange range;
  range.centre = 0.5 * (cube.BoundsMin() + cube.BoundsMax());
  range.distance_min_m = min_m;
  range.distance_max_m = max_m;
  std::vector<Render> out;
  for (const Pose& view : SampleViews(range, views, view_seed)) {
    SceneParams scene;
    scene.seed = seed_of(out.size());
    scene.texture = true;
    scene.clutter = true;
    scene.occluders = occluders_of(out.size());
    out.push_back({renderer.Render(view, scene).clone(), view, scene.occluders > 0});
  }
  return out;
}

std::vector<Render> CubeRenders(const Wireframe& cube, const Camera& camera) {
  return RendersOf(
      cube, camera, 40, 21, 0.45, 0.75, [](std::size_t i) { return 1000 + i; },
      [](std::size_t i) { return static_cast<int>(i % 2); });
}

/// The renders of `tribors render CUBE --views N --distance 0.4:0.8 --clutter --texture --seed S
/// [--occluders 1]` (the README's render suites), image for image.
std::vector<Render> SuiteRenders(const Wireframe& cube, const Camera& camera, int views,
                                 std::uint64_t seed, int occluders) {
  return RendersOf(
      cube, camera, views, MixSeed(seed, ~0ull), 0.4, 0.8,
      [seed](std::size_t i) { return MixSeed(seed, i); },
      [occluders](std::size_t) { return occluders; });
}

// A clutter quadrilateral fits a cube seen face-on perfectly (evidence 1, all 4 of its edges):
// it does not end the search (RecognizerOptions::confident_min_matched), and the cube elsewhere
// in the frame, showing two faces, wins on the segment length and the edges it explains
// (AcceptedPoseScore). Held-out render S20/134 of the README's suites, where the quadrilateral
// is the first hypothesis.
TEST_F(RecognizeCube, AClutterSquareDoesNotEndTheSearchBeforeTheCube) {
  const Render r = SuiteRenders(model_->cube, model_->camera, 200, 20, 0)[134];
  RecognizerOptions early;
  early.confident_min_matched = 0;
  const Result a = MakeRecognizer()->Recognize(View(r.image));
  const Result b =
      MakeRecognizer(RecognizerLimits{}.max_hypotheses, early)->Recognize(View(r.image));
  auto error = [&](const Result& x) {
    return x.status == Status::kMatch ? Compare(x.camera_from_model, r.truth).max_reprojection_px
                                      : -1.0;
  };
  std::printf(
      "%d lines, %d hypotheses, error %.1f px; with confident_min_matched 0: %d lines, %d "
      "hypotheses, error %.1f px\n",
      a.lines_matched, a.hypotheses, error(a), b.lines_matched, b.hypotheses, error(b));
  EXPECT_EQ(b.hypotheses, 1) << "the scene: the quadrilateral is the first hypothesis";
  EXPECT_EQ(b.lines_matched, 4);
  EXPECT_GT(error(b), 50.0);
  ASSERT_EQ(a.status, Status::kMatch);
  EXPECT_GT(a.hypotheses, 1);
  EXPECT_GT(a.lines_matched, 4);
  EXPECT_LE(error(a), 5.0);
}

// Result::edge_contrast is the grey step across the match's weakest visible edge: on renders
// without an occluder it follows the step the renderer's scene (before blur and noise) gives
// that edge, measured the way the ground truth of `tribors render` measures it, and on the real
// frames, whose every edge steps by 5 grey levels or more at the reference pose, it stays above
// 4 (README, "Recognition").
TEST_F(RecognizeCube, EdgeContrastIsTheStepAcrossTheWeakestVisibleEdge) {
  const Wireframe& cube = model_->cube;
  Renderer renderer(cube, model_->camera);
  ViewRange range;
  range.centre = 0.5 * (cube.BoundsMin() + cube.BoundsMax());
  range.distance_min_m = 0.45;
  range.distance_max_m = 0.75;
  auto rec = MakeRecognizer();
  std::vector<double> differences;
  double lowest = 1e9, highest = 0;
  std::size_t i = 0;
  for (const Pose& view : SampleViews(range, 30, 57)) {
    SceneParams scene;
    scene.seed = 5700 + i++;
    scene.texture = true;
    scene.clutter = true;
    const cv::Mat image = renderer.Render(view, scene).clone();
    cv::Mat clean;
    renderer.SceneImage().convertTo(clean, CV_8UC1);
    const Result res = rec->Recognize(View(image));
    if (!NearTruth(res, view)) continue;
    // The edges as the verifier counts them (10 px or more, not on a longer one), on the scene.
    const std::vector<double> steps = VisibleEdgeContrasts(clean, cube, view, model_->camera);
    ASSERT_FALSE(steps.empty());
    const double weakest = *std::min_element(steps.begin(), steps.end());
    differences.push_back(std::abs(res.edge_contrast - weakest));
    lowest = std::min(lowest, weakest);
    highest = std::max(highest, weakest);
  }
  const double median = Percentile(differences, 50), p80 = Percentile(differences, 80);
  std::printf(
      "%zu correct matches, weakest edges %.1f-%.1f grey levels; |edge_contrast - scene| "
      "median %.2f, 80th percentile %.2f\n",
      differences.size(), lowest, highest, median, p80);
  ASSERT_GE(differences.size(), 25u);
  EXPECT_GT(highest - lowest, 10.0) << "the scenes span a range of contrasts";
  EXPECT_LE(median, 1.5);
  EXPECT_LE(p80, 3.0);
  for (int f = 0; f <= 185; f += 15) {
    const Result res = rec->Recognize(View(Frame(f)));
    ASSERT_EQ(res.status, Status::kMatch) << "frame " << f;
    EXPECT_GE(res.edge_contrast, 4.0F) << "frame " << f;
    EXPECT_LE(res.edge_contrast, 255.0F) << "frame " << f;
  }
  const cv::Mat blank(model_->camera.height(), model_->camera.width(), CV_8UC1, cv::Scalar(90));
  EXPECT_EQ(rec->Recognize(View(blank)).edge_contrast, 0.0F);  // a reject carries none
}

template <typename Check>
RecognizeCube::RouteCounts RecognizeCube::CompareRouteOnSuite(int seed,
                                                              const RecognizerOptions& without,
                                                              Check check) {
  const RouteCounts c =
      CompareRoute(SuiteRenders(model_->cube, model_->camera, 200, seed, seed % 2), without, check);
  std::printf("true poses of the 200 renders of seed %d accepted within 5 px: %d, %d without\n",
              seed, c.with, c.without);
  return c;
}

TEST_F(RecognizeCube, RendersWithClutterAndOccludersHaveKnownAnswers) {
  auto rec = MakeRecognizer();
  const std::vector<Render> renders = CubeRenders(model_->cube, model_->camera);
  int correct = 0, correct_occluded = 0, occluded = 0;
  std::vector<double> rotation;
  for (const Render& r : renders) {
    occluded += r.occluded;
    const Result res = rec->Recognize(View(r.image));
    if (res.status != Status::kMatch) continue;
    const PoseError e = Compare(res.camera_from_model, r.truth);
    if (e.max_reprojection_px > 5.0) continue;
    ++correct;
    correct_occluded += r.occluded;
    rotation.push_back(e.rotation_deg);
  }
  const double median_rotation = Percentile(rotation, 50);
  std::printf(
      "renders: %d / %zu correct (%d / %d with an occluder), median rotation error %.2f deg\n",
      correct, renders.size(), correct_occluded, occluded, median_rotation);
  // Regression gates below the measured 39 / 40 (38 before stop 25) and 20 / 20 (README: the
  // 100-render suites).
  EXPECT_GE(correct, 35);
  EXPECT_GE(correct_occluded, 17);
  EXPECT_LE(median_rotation, 0.5);  // the target; measured 0.19 deg (0.30 before
                                    // evidence_trim_px, 0.42 before the final refinement round)
}

// Verifying the first batch's first hypothesis before searching the whole batch is only a
// shortcut: every result (pose bit for bit, hypotheses tried, reason) equals the whole batch's.
TEST_F(RecognizeCube, FirstHypothesisFirstGivesTheWholeBatchResult) {
  RecognizerOptions whole_batch;
  whole_batch.first_hypothesis_first = false;
  auto fast = MakeRecognizer();
  auto slow = MakeRecognizer(RecognizerLimits{}.max_hypotheses, whole_batch);
  std::vector<cv::Mat> frames;
  for (int f = 0; f <= 185; f += 3)
    frames.push_back(Frame(f));
  for (const Render& r : CubeRenders(model_->cube, model_->camera))
    frames.push_back(r.image);
  int matches = 0, one_hypothesis = 0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Result a = fast->Recognize(View(frames[i]));
    const Result b = slow->Recognize(View(frames[i]));
    test::ExpectSameResult(a, b, static_cast<int>(i));
    matches += a.status == Status::kMatch;
    one_hypothesis += a.status == Status::kMatch && a.hypotheses == 1;
  }
  std::printf("%zu frames: %d matches, %d of them at the first hypothesis\n", frames.size(),
              matches, one_hypothesis);
  // The shortcut is taken only for matches at the first hypothesis: measured 46 of 101 with this
  // small test model (241 of 386 frames with the demo model).
  EXPECT_GE(3 * one_hypothesis, matches);
}

/// Searches of 40 renders with a stricter and a looser early-stop setting (`what` names it): the
/// stricter one never verifies fewer hypotheses, and some searches that the looser one ended at
/// its first pose go on. `first_pose` checks a strict search that ended at its first hypothesis.
template <typename Check>
void ExpectStricterEarlyStopGoesOn(const char* what, Recognizer& strict, Recognizer& loose,
                                   const RecognizerOptions& strict_options,
                                   const std::vector<Render>& renders, Check first_pose) {
  int strict_hypotheses = 0, loose_hypotheses = 0, went_on = 0;
  for (std::size_t i = 0; i < renders.size(); ++i) {
    const Result a = strict.Recognize(View(renders[i].image));
    const Result b = loose.Recognize(View(renders[i].image));
    if (a.status == Status::kMatch && a.hypotheses == 1) {
      EXPECT_GE(a.score, strict_options.confident_score) << "render " << i;
      first_pose(a);
    }
    EXPECT_GE(a.hypotheses, b.hypotheses) << "render " << i;
    strict_hypotheses += a.hypotheses;
    loose_hypotheses += b.hypotheses;
    went_on += b.status == Status::kMatch && b.hypotheses == 1 && a.hypotheses > 1;
  }
  std::printf("%s: %d hypotheses verified, %d with the looser setting; %d searches went on\n", what,
              strict_hypotheses, loose_hypotheses, went_on);
  EXPECT_GT(went_on, 0) << what;
  EXPECT_GT(strict_hypotheses, loose_hypotheses) << what;
}

// A verified pose ends the search only when it explains the segments and finds the steps along
// its edges (RecognizerOptions::confident_evidence): one that explains enough segment length but
// misses steps (a clutter square taken for a face, a sliver on the wrong side) lets the search
// go on. A stricter threshold never ends a search sooner, and without a time budget a search
// that stopped at its first hypothesis stopped on a pose that meets it.
TEST_F(RecognizeCube, OnlyAPoseWithStrongEvidenceEndsTheSearch) {
  RecognizerOptions strict, loose;
  strict.confident_evidence = 0.95;
  loose.confident_evidence = 0;
  ExpectStricterEarlyStopGoesOn("confident_evidence 0.95 against 0",
                                *MakeRecognizer(RecognizerLimits{}.max_hypotheses, strict),
                                *MakeRecognizer(RecognizerLimits{}.max_hypotheses, loose), strict,
                                CubeRenders(model_->cube, model_->camera), [&](const Result& a) {
                                  EXPECT_GE(a.evidence, strict.confident_evidence);
                                });
}

// A pose that explains its few matched edges well but leaves others without a segment (one face
// of the cube taken for a frontal view, a side face made a sliver) does not end the search.
TEST_F(RecognizeCube, OnlyAPoseThatMatchesMostOfItsEdgesEndsTheSearch) {
  RecognizerOptions strict, loose;
  strict.confident_matched_share = 1;
  loose.confident_matched_share = 0;
  ExpectStricterEarlyStopGoesOn("confident_matched_share 1 against 0",
                                *MakeRecognizer(RecognizerLimits{}.max_hypotheses, strict),
                                *MakeRecognizer(RecognizerLimits{}.max_hypotheses, loose), strict,
                                CubeRenders(model_->cube, model_->camera), [](const Result&) {});
}

// Once a pose is accepted, a search that finds no better one in stall_hypotheses further
// hypotheses ends: the same hypotheses in the same order up to there, so the same status on every
// frame and never more hypotheses; frames whose best pose is accepted but not confident no longer
// run to max_hypotheses, and about as many are correct.
TEST_F(RecognizeCube, ASearchWithoutABetterPoseEndsAfterStallHypotheses) {
  auto stalled = MakeRecognizer();
  auto full = MakeRecognizer(RecognizerLimits{}.max_hypotheses, RecognizerOptions{}, 0);
  int shorter = 0, stalled_hypotheses = 0, full_hypotheses = 0, stalled_correct = 0,
      full_correct = 0;
  for (int f = 0; f <= 185; f += 2) {
    const cv::Mat img = Frame(f);
    const Result a = stalled->Recognize(View(img));
    const Result b = full->Recognize(View(img));
    SCOPED_TRACE("frame " + std::to_string(f));
    EXPECT_EQ(a.status, b.status);
    EXPECT_LE(a.hypotheses, b.hypotheses);
    shorter += a.hypotheses < b.hypotheses;
    stalled_hypotheses += a.hypotheses;
    full_hypotheses += b.hypotheses;
    stalled_correct += a.status == Status::kMatch && Error(a.camera_from_model, f) <= 5.0;
    full_correct += b.status == Status::kMatch && Error(b.camera_from_model, f) <= 5.0;
  }
  std::printf(
      "stall_hypotheses %d: %d hypotheses, %d correct; off: %d hypotheses, %d correct; %d "
      "searches shorter\n",
      RecognizerLimits{}.stall_hypotheses, stalled_hypotheses, stalled_correct, full_hypotheses,
      full_correct, shorter);
  EXPECT_GT(shorter, 0);
  EXPECT_LT(stalled_hypotheses, full_hypotheses);
  EXPECT_GE(stalled_correct, full_correct - 2);  // measured 93 / 93 (clang ASan tree: 90 / 91)
}

// Limits out of range: the recognizer is not built, and says which limit.
TEST_F(RecognizeCube, StallHypothesesOutOfRangeIsAnError) {
  RecognizerLimits limits;
  limits.stall_hypotheses = -1;
  const Recognizer rec(view_, model_->camera, limits, RecognizerOptions{}, clock_);
  EXPECT_FALSE(rec.ok());
  EXPECT_NE(rec.error().find("stall_hypotheses"), std::string::npos) << rec.error();
}

TEST_F(RecognizeCube, StartTiltRingsOutOfRangeIsAnError) {
  for (const int rings : {-1, RecognizerOptions::kMaxStartTiltRings + 1}) {
    RecognizerOptions options;
    options.start_tilt_rings = rings;
    const Recognizer rec(view_, model_->camera, RecognizerLimits{}, options, clock_);
    EXPECT_FALSE(rec.ok());
    EXPECT_EQ(rec.error(), "start_tilt_rings: " + std::to_string(rings) + " (expected 0..8)");
  }
}

/// A clock that stands still for its first `still` readings, then jumps a second ahead at every
/// reading: the time budget runs out at a chosen point of the search.
class JumpClock final : public Clock {
 public:
  explicit JumpClock(int still) : still_(still) {}
  std::int64_t NowNs() override { return calls_++ < still_ ? 0 : (calls_ - still_) * 1000000000LL; }

 private:
  int still_;
  std::int64_t calls_ = 0;
};

// A time budget that runs out ends the search with the reason `timeout`, wherever it runs out; a
// pose verified and accepted before that is still the answer (never `not_verified` or
// `no_hypothesis` for a frame the unlimited search matches).
TEST_F(RecognizeCube, TimeBudgetEndsTheSearchWithTimeout) {
  RecognizerLimits limits;
  limits.time_budget_ms = 25;
  const int frames[] = {0, 60, 136};
  for (const int f : frames) {
    const cv::Mat img = Frame(f);
    const Result unlimited = MakeRecognizer()->Recognize(View(img));
    ASSERT_EQ(unlimited.status, Status::kMatch) << "frame " << f;
    int timeouts = 0, matches = 0;
    for (int still = 0; still <= 4096; still = still < 24 ? still + 1 : 2 * still) {
      JumpClock clock(still);
      Recognizer rec(view_, model_->camera, limits, RecognizerOptions{}, clock);
      ASSERT_TRUE(rec.ok()) << rec.error();
      const Result res = rec.Recognize(View(img));
      SCOPED_TRACE("frame " + std::to_string(f) + ", still " + std::to_string(still));
      if (res.status == Status::kMatch) {
        ++matches;
        EXPECT_GE(res.hypotheses, 1);
      } else {
        ++timeouts;
        EXPECT_EQ(res.reason, RejectReason::kTimeout);
        EXPECT_EQ(res.status, Status::kReject);
      }
      if (still == 0) {
        EXPECT_EQ(res.reason, RejectReason::kTimeout);  // out before any search
      }
    }
    std::printf("frame %d: %d budgets matched, %d timed out\n", f, matches, timeouts);
    EXPECT_GT(matches, 0);
  }
}

// The verifier accepts the true pose of renders where an edge has almost no contrast (random
// face albedo against a cluttered background of the same grey): the evidence threshold leaves
// room for such edges (with min_evidence 0.8, 5 of these 40 true poses were rejected until
// stop 25; with the lower step threshold of stop 25, 1).
TEST_F(RecognizeCube, VerifierAcceptsTheTruePoseOfRendersWithFaintEdges) {
  auto rec = MakeRecognizer();
  int accepted = 0, correct = 0, total = 0;
  const std::vector<Render> renders = CubeRenders(model_->cube, model_->camera);
  for (const Render& r : renders) {
    ++total;
    const Result res = rec->VerifyFrom(View(r.image), 0, r.truth);
    if (res.status != Status::kMatch) {
      std::printf("render %d: true pose rejected, evidence %.2f, score %.2f\n", total - 1,
                  res.evidence, res.score);
      continue;
    }
    ++accepted;
    correct += Compare(res.camera_from_model, r.truth).max_reprojection_px <= 5.0;
  }
  std::printf("true poses accepted: %d / %d, %d of them within 5 px after refinement\n", accepted,
              total, correct);
  EXPECT_GE(correct, 36);  // measured 38 (37 before stop 25)

  // Stricter evidence rejects some of them: the test tells the settings apart. Before stop 25 a
  // sample supported an edge from a step of half the frame's edge threshold (now 0.35), and
  // before 904fee1 the evidence needed was 0.8.
  RecognizerOptions strict;
  strict.evidence_step = 0.5;
  strict.min_evidence = 0.8;
  strict.min_evidence_tight = 0.8;  // and no route with less
  auto strict_rec = MakeRecognizer(RecognizerLimits{}.max_hypotheses, strict);
  int strict_accepted = 0;
  for (const Render& r : renders)
    strict_accepted += strict_rec->VerifyFrom(View(r.image), 0, r.truth).status == Status::kMatch;
  std::printf("with steps of 0.5 x the edge threshold and min_evidence 0.8: %d / %d\n",
              strict_accepted, total);
  EXPECT_LT(strict_accepted, accepted);  // measured 37 and 39
}

// A sample along a predicted edge supports it when the grey level steps across the edge by at
// least RecognizerOptions::evidence_step x the frame's edge threshold. A faint edge (a face a few
// grey levels from the clutter behind it, blurred) steps by less than half that threshold at
// most of its samples; at 0.35 x (0.5 until stop 25) more true poses of the seed-17 suite (200
// views, an occluder each, faint edges common) verify. Over the sixteen held-out and fresh suites
// (3,200 renders) with four models, 94 more were correct, with no false accept
// (docs/recognition-history.md).
TEST_F(RecognizeCube, AStepThresholdBelowHalfTheEdgeThresholdVerifiesMoreFaintTruePoses) {
  RecognizerOptions half;
  half.evidence_step = 0.5;
  const RouteCounts c = CompareRoute(
      SuiteRenders(model_->cube, model_->camera, 200, 17, 1), half, [](const Result&) {}, false);
  std::printf("true poses of 200 renders verified within 5 px: %d, %d with steps of 0.5 x\n",
              c.with, c.without);
  EXPECT_GT(c.with, c.without);  // measured 193 against 190
}

// Real frames 160-184: the cube nearly face-on from 0.7 m, the crease between two faces with
// almost no contrast, so the extractor misses edges there. Edges whose grey-level steps carry a
// fitted line count toward the matched share when the evidence is strong
// (RecognizerOptions::fitted_edges_evidence); with segments alone fewer reference poses pass.
TEST_F(RecognizeCube, EdgesFoundByTheirStepsCountWhenTheEvidenceIsStrong) {
  RecognizerOptions segments_only;
  segments_only.fitted_edges_evidence = 2;
  segments_only.fitted_edges_tight_evidence = 2;
  auto rec = MakeRecognizer();
  auto segments_rec = MakeRecognizer(RecognizerLimits{}.max_hypotheses, segments_only);
  int accepted = 0, correct = 0, segments_accepted = 0, total = 0;
  for (int f = 160; f <= 184; ++f) {
    const cv::Mat img = Frame(f);
    ++total;
    const Result res = rec->VerifyFrom(View(img), 0, truth_->at(f));
    if (res.status == Status::kMatch) {
      ++accepted;
      correct += Error(res.camera_from_model, f) <= 5.0;
    }
    segments_accepted +=
        segments_rec->VerifyFrom(View(img), 0, truth_->at(f)).status == Status::kMatch;
  }
  std::printf(
      "reference poses accepted: %d / %d (%d within 5 px after refinement), with edges matched "
      "to segments only: %d\n",
      accepted, total, correct, segments_accepted);
  EXPECT_LT(segments_accepted, accepted);  // measured 22 and 25 (21 and 24 before stop 25)
  EXPECT_GE(correct, total - 2);           // measured 25 (the references have their own error)
  EXPECT_GE(correct, accepted - 1);
}

/// The R12 suite, rendered once for the tests that use it.
const std::vector<Render>& R12Renders(const Wireframe& cube, const Camera& camera) {
  static const std::vector<Render> renders = SuiteRenders(cube, camera, 200, 12, 0);
  return renders;
}

// Renders whose faces meet the background at nearly its grey (the R12 suite: seed 12, 200
// views): some true poses show only 5 of 9 edges as segments, the other edges as steps at an
// evidence of 0.81-0.84, below fitted_edges_evidence. Their segments fit the pose within 0.6 px,
// so the fitted edges count (fitted_edges_tight_*); without that route fewer true poses pass.
// (That the route lets no more wrong-but-close poses through on the textured real cube than an
// evidence of 0.8 alone would is FewWrongButCloseStartsPassVerification's gate.)
TEST_F(RecognizeCube, FaintEdgesCountWhenThePoseFitsItsSegmentsTightly) {
  RecognizerOptions no_tight;
  no_tight.fitted_edges_tight_evidence = 2;
  const RouteCounts c =
      CompareRoute(R12Renders(model_->cube, model_->camera), no_tight, [](const Result& a) {
        const RecognizerOptions d;
        EXPECT_GE(a.evidence, d.fitted_edges_tight_evidence);
        EXPECT_LE(a.residual_px, d.fitted_edges_tight_residual_px);
      });
  std::printf("true poses of 200 renders accepted within 5 px: %d, %d without the tight route\n",
              c.with, c.without);
  EXPECT_GE(c.only_with, 1);  // measured 2 (195 against 193)
}

// A face seen almost edge-on shows as a sliver a few px wide: MarkCoincident folds the sliver's
// outer edge (a silhouette) into the longer face edge beside it, and one image edge shows where
// the two lie. When the crease between the faces has little step, that image edge is the
// silhouette; tied to the kept crease, its segment (and the line fitted to its steps) pulls the
// true pose by the sliver's width until it fails. Tied to the nearer of the two
// (RecognizerOptions::coincident_partner_px), more true poses of R12 verify, and none fewer.
TEST_F(RecognizeCube, ASliverSegmentIsTiedToTheNearerOfTheFoldedEdges) {
  RecognizerOptions kept_edge_only;
  kept_edge_only.coincident_partner_px = 0;
  const RouteCounts c =
      CompareRoute(R12Renders(model_->cube, model_->camera), kept_edge_only, [](const Result&) {});
  std::printf("true poses of 200 renders verified within 5 px: %d, %d tied to the kept edge\n",
              c.with, c.without);
  EXPECT_GE(c.only_with, 1);  // measured 2 (195 against 193)
}

// An occluder over edges of the part takes their steps off the true pose's evidence. A pose
// with segments on more edges than a flat quadrilateral shows (min_evidence_tight_matched) that
// fit it tightly needs only min_evidence_tight: the seed-21 suite (200 views, an occluder each)
// has true poses accepted only that way. (The RO suite, seed 11 with 100 views, had one until
// the lower step threshold of stop 25 raised its evidence above min_evidence.)
TEST_F(RecognizeCube, OccludedPosesWithManyTightEdgesNeedLessEvidence) {
  RecognizerOptions no_tight;
  no_tight.min_evidence_tight = 1;
  const RouteCounts c = CompareRouteOnSuite(21, no_tight, [](const Result& a) {
    const RecognizerOptions d;
    EXPECT_GE(a.evidence, d.min_evidence_tight);
    EXPECT_LT(a.evidence, d.min_evidence);
    ExpectFitsTightly(a);
  });
  EXPECT_GE(c.only_with, 1);  // measured 2 (192 against 190)
}

// Faces at nearly the background's grey again (held-out suite S17, an occluder each): true poses
// with 5 of 9 edges as segments, fitting them within 0.6 px at an evidence of 0.7 or more, lack
// a 6th for min_matched_share; such poses need only min_matched_share_tight.
TEST_F(RecognizeCube, TightPosesWithFiveSegmentsNeedHalfTheirEdges) {
  RecognizerOptions no_tight;
  no_tight.min_matched_share_tight = 1;
  const RouteCounts c = CompareRouteOnSuite(17, no_tight, [](const Result& a) {
    ExpectFitsTightly(a);
    EXPECT_GE(a.evidence, RecognizerOptions{}.min_evidence);
  });
  EXPECT_GE(c.only_with, 1);  // measured 1 (194 against 193)
}

// A verified pose is accepted only within the model's trained distance range (0.4-0.8 m here)
// widened by RecognizerOptions::distance_margin: true poses just beyond it (0.82-0.86 m) still
// verify with the default 0.1, those well beyond it (0.95-0.99 m) only with a wider margin.
TEST_F(RecognizeCube, PosesBeyondTheTrainedDistancesAreNotAccepted) {
  auto rec = MakeRecognizer();
  RecognizerOptions wide;
  wide.distance_margin = 0.3;
  auto wide_rec = MakeRecognizer(RecognizerLimits{}.max_hypotheses, wide);
  auto count = [&](Recognizer& r, const std::vector<Render>& renders) {
    int correct = 0;
    for (const Render& x : renders)
      correct += NearTruth(r.VerifyFrom(View(x.image), 0, x.truth), x.truth);
    return correct;
  };
  const auto seed = [](std::size_t i) { return 3000 + i; };
  const auto none = [](std::size_t) { return 0; };
  const std::vector<Render> near =
      RendersOf(model_->cube, model_->camera, 12, 31, 0.82, 0.86, seed, none);
  const std::vector<Render> far =
      RendersOf(model_->cube, model_->camera, 12, 32, 0.95, 0.99, seed, none);
  const int near_default = count(*rec, near), near_wide = count(*wide_rec, near);
  const int far_default = count(*rec, far), far_wide = count(*wide_rec, far);
  std::printf(
      "true poses verified at 0.82-0.86 m: %d / 12 (margin 0.3: %d); at 0.95-0.99 m: "
      "%d / 12 (margin 0.3: %d)\n",
      near_default, near_wide, far_default, far_wide);
  EXPECT_EQ(near_default, near_wide);
  EXPECT_GE(near_default, 8);  // measured 10
  EXPECT_EQ(far_default, 0);
  EXPECT_GE(far_wide, 8);  // measured 11
}

// A flat square (here a black square cut out of a drawn disc) looks like a face-on cube whose
// edges against the black lack steps: with an evidence of 0.45 enough, the search accepts it
// with at most 4 lines. The route with less evidence needs 5, so it stays a reject.
TEST_F(RecognizeCube, ADrawnSquareNeverTakesTheRouteWithLessEvidence) {
  cv::Mat frame;
  cv::resize(ReadGrey(test::VispPath("circle/circle.pgm")), frame, cv::Size(640, 480), 0, 0,
             cv::INTER_LINEAR);
  RecognizerOptions loose;
  loose.min_evidence = 0.45;
  loose.min_evidence_tight = 0.45;
  const Result a = MakeRecognizer(RecognizerLimits{}.max_hypotheses, loose)->Recognize(View(frame));
  ASSERT_EQ(a.status, Status::kMatch) << "with little evidence required the square is taken";
  std::printf("with min_evidence 0.45: evidence %.2f, %d lines, residual %.2f px\n", a.evidence,
              a.lines_matched, a.residual_px);
  EXPECT_LT(a.lines_matched, RecognizerOptions{}.min_evidence_tight_matched);
  EXPECT_LT(a.evidence, RecognizerOptions{}.min_evidence);
  EXPECT_EQ(MakeRecognizer()->Recognize(View(frame)).status, Status::kReject);
}

// Face-on views: one face within a few degrees of frontal, the two side faces it tilts towards
// showing as slivers a few pixels wide, which carry the tilt: a pose that settles on the exactly
// frontal view misses the hidden back vertices by several pixels.
/// 24 textured, cluttered renders with one face 2.5-5 degrees from frontal (the side faces as
/// slivers).
std::vector<Render> FaceOnRenders(const Wireframe& cube, const Camera& camera) {
  const Eigen::Vector3d centre = 0.5 * (cube.BoundsMin() + cube.BoundsMax());
  Renderer renderer(cube, camera);
  std::vector<Render> renders;
  for (int i = 0; i < 24; ++i) {
    // Tilts of 2.5-5 degrees in both directions, deterministic.
    const double tilt_a = (i % 2 ? 1 : -1) * (2.5 + 2.5 * ((i * 7) % 11) / 10.0);
    const double tilt_e = (i % 3 ? 1 : -1) * (2.5 + 2.5 * ((i * 5) % 7) / 6.0);
    ViewAngles view;
    view.azimuth_deg = 90.0 * (i % 4) + tilt_a;
    view.elevation_deg = tilt_e;
    view.roll_deg = -170.0 + 15.0 * i;
    view.distance_m = 0.45 + 0.01 * i;
    const Pose pose = ViewPose(centre, Eigen::Vector3d::UnitZ(), view);
    SceneParams scene;
    scene.seed = 5000 + i;
    scene.texture = true;
    scene.clutter = true;
    renders.push_back({renderer.Render(pose, scene).clone(), pose, false});
  }
  return renders;
}

TEST_F(RecognizeCube, FaceOnViewsWithSliversOfTheSideFaces) {
  const std::vector<Render> renders = FaceOnRenders(model_->cube, model_->camera);
  auto rec = MakeRecognizer();
  int correct = 0;
  std::vector<double> errors;
  for (const Render& r : renders) {
    const Result res = rec->Recognize(View(r.image));
    if (res.status != Status::kMatch) continue;
    const double e = Compare(res.camera_from_model, r.truth).max_reprojection_px;
    errors.push_back(e);
    correct += e <= 5.0;
  }
  std::printf("face-on renders: %d / %zu correct, median error %.2f px\n", correct, renders.size(),
              Percentile(errors, 50));
  EXPECT_GE(correct, 18);                  // measured 21
  EXPECT_LE(Percentile(errors, 50), 2.0);  // measured 1.0
}

// Result::vertex_sigma_px, the pose's 1-sigma vertex uncertainty from its covariance: it is
// larger for face-on views (the tilt fixed by perspective only) than for views of two or three
// faces, and the error of the poses it reports for renders is of its order.
TEST_F(RecognizeCube, VertexSigmaIsLargerFaceOnAndOfTheOrderOfTheError) {
  auto rec = MakeRecognizer();
  auto sigmas = [&](const std::vector<Render>& renders, std::vector<double>* ratio) {
    std::vector<double> s;
    for (const Render& r : renders) {
      const Result res = rec->Recognize(View(r.image));
      if (res.status != Status::kMatch) continue;
      EXPECT_GT(res.vertex_sigma_px, 0.0f);
      EXPECT_TRUE(std::isfinite(res.vertex_sigma_px));
      s.push_back(res.vertex_sigma_px);
      const double e = Compare(res.camera_from_model, r.truth).max_reprojection_px;
      if (ratio && e <= 5.0) ratio->push_back(e / res.vertex_sigma_px);
    }
    return s;
  };
  std::vector<double> ratio;
  const std::vector<double> general = sigmas(CubeRenders(model_->cube, model_->camera), &ratio);
  const std::vector<double> face_on = sigmas(FaceOnRenders(model_->cube, model_->camera), nullptr);
  const double g50 = Percentile(general, 50), f50 = Percentile(face_on, 50);
  const double r50 = Percentile(ratio, 50), r90 = Percentile(ratio, 90);
  std::printf(
      "vertex sigma median: %.2f px over %zu renders, %.2f px over %zu face-on ones; "
      "error / sigma median %.2f, 90th percentile %.2f\n",
      g50, general.size(), f50, face_on.size(), r50, r90);
  EXPECT_GT(f50, 1.5 * g50);
  EXPECT_GT(r50, 0.2);
  EXPECT_LT(r50, 2.0);
  EXPECT_LT(r90, 4.0);
}

}  // namespace
}  // namespace tribors::tools
