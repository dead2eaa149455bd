// Recognizer::TryEveryTriplet (the paper's synthetic-vs-real experiment) on real cube frames:
// one trial per model triplet, verified poses are correct, no cube -> nothing verified, and
// Recognize() gives identical results before and after.
#include <gtest/gtest.h>

#include <cstdio>
#include <map>
#include <opencv2/core.hpp>
#include <vector>

#include "core/model/model_view.hpp"
#include "core/recognizer.hpp"
#include "tests/support/cube_model.hpp"
#include "tests/support/same_result.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/steady_clock.hpp"
#include "tools/eval/pose_eval.hpp"
#include "tools/render/view_sampling.hpp"

namespace tribors::tools {
namespace {

constexpr int kTrialK = 4;
constexpr double kCorrectPx = 5.0;  // `tribors eval`'s default criterion

cv::Mat CubeFrame(int f) {
  char name[64];
  std::snprintf(name, sizeof name, "mbt/cube/image%04d.pgm", f);
  return ReadGrey(test::VispPath(name));
}

class TripletTrials : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { model_ = new test::CubeModel(test::TrainCubeModel(0.8, 80, 8)); }
  static void TearDownTestSuite() {
    delete model_;
    model_ = nullptr;
  }
  void SetUp() override {
    std::string error;
    ASSERT_TRUE(view_.Open({model_->bytes.data(), model_->bytes.size_bytes}, &error)) << error;
    RecognizerLimits limits;
    limits.time_budget_ms = 0;  // deterministic: no result depends on the clock
    rec_ = std::make_unique<Recognizer>(view_, model_->camera, limits, RecognizerOptions{}, clock_);
    ASSERT_TRUE(rec_->ok()) << rec_->error();
  }
  static test::CubeModel* model_;
  model::ModelView view_;
  SteadyClock clock_;
  std::unique_ptr<Recognizer> rec_;
};
test::CubeModel* TripletTrials::model_ = nullptr;

TEST_F(TripletTrials, OneTrialPerTripletVerifiedPosesAreCorrect) {
  std::map<int, Pose> truth;
  for (const auto& p : ReadPoses(test::DataPath("visp-cube/reference_poses.txt")))
    truth[p.frame] = p.camera_from_model;
  const Wireframe& cube = model_->cube;
  const auto syms = SymmetryRotations(Symmetry::kCube);
  const Eigen::Vector3d centre = 0.5 * (cube.BoundsMin() + cube.BoundsMax());

  const std::size_t n = rec_->triplet_count();
  ASSERT_EQ(n, view_.triplets().size());
  ASSERT_GT(n, 0u);
  std::vector<TripletTrial> trials(n);
  std::vector<TrialCandidate> candidates(n * kTrialK);
  int verified_total = 0, correct_total = 0, frames_with_verified = 0;
  for (int f : {0, 45, 90, 135, 180}) {
    const cv::Mat img = CubeFrame(f);
    ASSERT_EQ(rec_->TryEveryTriplet(View(img), kTrialK, trials, candidates), static_cast<int>(n));
    int verified = 0, correct = 0, tried = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const TripletTrial& t = trials[i];
      ASSERT_EQ(t.triplet, i);
      ASSERT_EQ(t.object, 0u);
      const model::ViewClassRecord& vc =
          view_.view_classes()[view_.objects()[0].view_class_begin + t.view_class];
      ASSERT_GE(i, vc.triplet_begin);
      ASSERT_EQ(t.rank, i - vc.triplet_begin);
      ASSERT_GE(t.candidates, 0);
      ASSERT_LE(t.candidates, kTrialK);
      tried += t.candidates > 0;
      int v = 0;
      for (int c = 0; c < kTrialK; ++c) {
        const TrialCandidate& tc = candidates[i * kTrialK + c];
        if (c >= t.candidates) {
          EXPECT_FALSE(tc.verified);
        }
        v += tc.verified;
      }
      EXPECT_EQ(v, t.verified_count);
      EXPECT_EQ(t.verified, t.verified_count > 0);
      if (!t.verified) continue;
      ++verified;
      EXPECT_GT(t.score, 0.f);
      const double err =
          ComparePoses(t.pose, truth.at(f), cube, model_->camera, syms, centre).max_reprojection_px;
      correct += err <= kCorrectPx;
    }
    std::printf("frame %3d: %zu triplets, %d with candidates, %d verified, %d correct\n", f, n,
                tried, verified, correct);
    EXPECT_GT(tried, 0);
    verified_total += verified;
    correct_total += correct;
    frames_with_verified += verified > 0;
  }
  EXPECT_GE(frames_with_verified, 4);  // the cube is recognized on (nearly) every frame
  // Verified poses are the cube's pose (modulo its symmetry), nearly always.
  EXPECT_GT(verified_total, 0);
  EXPECT_GE(correct_total, verified_total * 9 / 10);
}

TEST_F(TripletTrials, NoCubeNothingVerified) {
  const std::size_t n = rec_->triplet_count();
  std::vector<TripletTrial> trials(n);
  const cv::Mat black(model_->camera.height(), model_->camera.width(), CV_8UC1, cv::Scalar(0));
  ASSERT_EQ(rec_->TryEveryTriplet(View(black), kTrialK, trials), static_cast<int>(n));
  for (const TripletTrial& t : trials) {
    EXPECT_EQ(t.candidates, 0);
    EXPECT_FALSE(t.verified);
  }
  // Real scenes without the cube: the castle model (boxes, clutter) and a sheet of AprilTags
  // (many squares). (Not Castle-simu: its renders show a ViSP cube beside the castle.)
  for (const char* name : {"mbt-depth/castel/castel/image_0000.pgm",
                           "mbt-depth/castel/castel/image_0020.pgm", "AprilTag/AprilTag.pgm"}) {
    const cv::Mat img = ReadGrey(test::VispPath(name));
    ASSERT_EQ(rec_->TryEveryTriplet(View(img), kTrialK, trials), static_cast<int>(n)) << name;
    int verified = 0, tried = 0;
    for (const TripletTrial& t : trials) {
      verified += t.verified;
      tried += t.candidates > 0;
    }
    std::printf("%s: %d triplets with candidates, %d verified\n", name, tried, verified);
    EXPECT_GT(tried, 0) << name;  // hypotheses were tried, and none verified
    EXPECT_EQ(verified, 0) << name;
  }
}

TEST_F(TripletTrials, InvalidArgumentsWriteNothing) {
  const std::size_t n = rec_->triplet_count();
  std::vector<TripletTrial> trials(n);
  const cv::Mat img = CubeFrame(0);
  EXPECT_EQ(rec_->TryEveryTriplet(View(img), 0, trials), -1);
  EXPECT_EQ(rec_->TryEveryTriplet(View(img), Recognizer::kMaxTrialCandidates + 1, trials), -1);
  EXPECT_EQ(rec_->TryEveryTriplet(View(img), kTrialK, std::span(trials.data(), n - 1)), -1);
  const cv::Mat small(100, 100, CV_8UC1, cv::Scalar(0));
  EXPECT_EQ(rec_->TryEveryTriplet(View(small), kTrialK, trials), -1);
}

TEST_F(TripletTrials, RecognizeIsUnchanged) {
  const std::vector<int> frames{0, 30, 60, 100, 150, 185};
  std::vector<cv::Mat> images;
  for (int f : frames)
    images.push_back(CubeFrame(f));
  std::vector<Result> before;
  std::vector<std::vector<EdgeMatch>> before_matches;
  for (const cv::Mat& img : images) {
    before.push_back(rec_->Recognize(View(img)));
    const auto m = rec_->last_matches();
    before_matches.emplace_back(m.begin(), m.end());
  }
  int matched = 0;
  for (const Result& r : before)
    matched += r.status == Status::kMatch;
  EXPECT_GE(matched, 4);
  std::vector<TripletTrial> trials(rec_->triplet_count());
  for (std::size_t i = 0; i < images.size(); ++i) {
    ASSERT_GT(rec_->TryEveryTriplet(View(images[i]), kTrialK, trials), 0);
    EXPECT_TRUE(rec_->last_matches().empty());
    EXPECT_TRUE(rec_->last_visible().empty());
    // Interleaved: trials on this frame, then recognition of the same frame.
    const Result again = rec_->Recognize(View(images[i]));
    test::ExpectSameResult(before[i], again, frames[i]);
    const auto m = rec_->last_matches();
    ASSERT_EQ(m.size(), before_matches[i].size());
    for (std::size_t j = 0; j < m.size(); ++j) {
      EXPECT_EQ(m[j].edge, before_matches[i][j].edge);
      EXPECT_EQ(m[j].segment, before_matches[i][j].segment);
    }
  }
  // And the whole sequence again, after all the trials.
  for (std::size_t i = 0; i < images.size(); ++i)
    test::ExpectSameResult(before[i], rec_->Recognize(View(images[i])), frames[i]);
}

}  // namespace
}  // namespace tribors::tools
