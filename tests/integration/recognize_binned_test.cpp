// A model trained for a camera binned by k recognizes that camera's full frames (Recognizer bins
// them first, RecognitionBinning()). The real cube frames blown up k x k, each pixel a block, bin
// back to themselves, so their results must be those of the frames: the same pose (to rounding:
// the large camera's centre comes back to 1e-13 px), matches and segments, with residual and vertex
// sigma in the large frame's pixels (k x), and a search region given in those pixels.
#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "core/model/model_view.hpp"
#include "core/recognizer.hpp"
#include "tests/support/cube_model.hpp"
#include "tests/support/same_result.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/steady_clock.hpp"

namespace tribors::tools {
namespace {

class RecognizeBinned : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_ = new test::CubeModel(test::TrainCubeModel(0.65, 80, 8));
    view_ = new model::ModelView;
    std::string error;
    ASSERT_TRUE(view_->Open({model_->bytes.data(), model_->bytes.size_bytes}, &error)) << error;
  }
  static void TearDownTestSuite() {
    delete view_;
    delete model_;
  }
  static test::CubeModel* model_;
  static model::ModelView* view_;
  SteadyClock clock_;
};
test::CubeModel* RecognizeBinned::model_ = nullptr;
model::ModelView* RecognizeBinned::view_ = nullptr;

cv::Mat Frame(int f) {
  char name[64];
  std::snprintf(name, sizeof name, "mbt/cube/image%04d.pgm", f);
  return ReadGrey(test::VispPath(name));
}

/// Recognizes `frame` with `small` and its k x k blow-up with `large`; expects the same result.
void ExpectSameResult(Recognizer& small, Recognizer& large, const cv::Mat& frame, int f, int k,
                      int* matched) {
  cv::Mat up;
  cv::resize(frame, up, {}, k, k, cv::INTER_NEAREST);
  const Result a = small.Recognize(View(frame));
  const Result b = large.Recognize(View(up));
  test::ExpectSameResult(a, b, f, k, 1e-6);
  ASSERT_EQ(small.last_segments().size(), large.last_segments().size());
  for (std::size_t i = 0; i < small.last_segments().size(); ++i)
    EXPECT_EQ(small.last_segments()[i].x1, large.last_segments()[i].x1);
  *matched += a.status == Status::kMatch;
}

TEST_F(RecognizeBinned, FramesBlownUpByTwoAndThreeGiveTheFramesResults) {
  const Camera& cam = model_->camera;
  RecognizerLimits limits;
  limits.time_budget_ms = 0;
  for (int k : {2, 3}) {
    const Camera big = cam.Scaled(k);
    Recognizer small(*view_, cam, limits, {}, clock_), large(*view_, big, limits, {}, clock_);
    ASSERT_TRUE(large.ok()) << large.error();
    EXPECT_EQ(large.binning(), k);
    EXPECT_EQ(small.binning(), 1);
    EXPECT_EQ(large.camera().width(), cam.width());
    EXPECT_EQ(large.camera().height(), cam.height());
    EXPECT_NEAR(large.camera().cx(), cam.cx(), 1e-9);
    int matched = 0;
    for (int f = 0; f < 186; f += 9)
      ExpectSameResult(small, large, Frame(f), f, k, &matched);
    std::printf("binning %d: %d of 21 frames matched, each as at 640x480\n", k, matched);
    EXPECT_GE(matched, 15);  // 17 with this small model
  }
}

TEST_F(RecognizeBinned, SearchRegionIsInTheFramesPixels) {
  const Camera& cam = model_->camera;
  RecognizerLimits limits;
  limits.time_budget_ms = 0;
  RecognizerOptions small_o, large_o;
  small_o.region = {160, 0, 480, 480};
  large_o.region = {320, 0, 960, 960};
  Recognizer small(*view_, cam, limits, small_o, clock_);
  Recognizer large(*view_, cam.Scaled(2), limits, large_o, clock_);
  ASSERT_TRUE(large.ok()) << large.error();
  EXPECT_EQ(large.region().x, 320);  // reported as given
  EXPECT_EQ(large.region().width, 960);
  int matched = 0;
  for (int f : {0, 60, 120, 180})
    ExpectSameResult(small, large, Frame(f), f, 2, &matched);
  EXPECT_GE(matched, 3);

  // A region whose blocks fall below the smallest region is refused, naming both sizes.
  RecognizerOptions tiny;
  tiny.region = {1, 0, 32, 20};
  Recognizer r(*view_, cam.Scaled(2), limits, tiny, clock_);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.error(),
            "region: [1, 0, 32, 20] is 15x10 px after binning by 2 (expected at least 16 x 16)");
}

TEST_F(RecognizeBinned, CalibrationsThatAreNoBinningOfTheModelAreRefused) {
  const Camera& cam = model_->camera;
  EXPECT_EQ(RecognitionBinning(*view_, 640, 480), 1);
  EXPECT_EQ(RecognitionBinning(*view_, 1280, 960), 2);
  EXPECT_EQ(RecognitionBinning(*view_, 1281, 961), 2);  // whole blocks: the last column is left
  EXPECT_EQ(RecognitionBinning(*view_, 2560, 1920), 4);
  EXPECT_EQ(RecognitionBinning(*view_, 3200, 2400), 0);  // 5 is more than kMaxBinning
  EXPECT_EQ(RecognitionBinning(*view_, 1280, 480), 0);   // not the same factor on both sides
  EXPECT_EQ(RecognitionBinning(*view_, 320, 240), 0);
  RecognizerLimits limits;
  Recognizer r(*view_, Camera(1000, 750, 850, 850, 499.5, 374.5), limits, {}, clock_);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.binning(), 0);
  EXPECT_EQ(r.error(),
            "camera: image size 1000x750 differs from the model's 640x480 (nor is it 2 to 4 times "
            "it, for binning)");
  // A frame of the model's size given to a recognizer that bins is the wrong size.
  Recognizer large(*view_, cam.Scaled(2), limits, {}, clock_);
  ASSERT_TRUE(large.ok());
  EXPECT_EQ(large.Recognize(View(Frame(0))).reason, RejectReason::kImageSize);
}

}  // namespace
}  // namespace tribors::tools
