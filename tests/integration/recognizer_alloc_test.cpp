// Recognize() allocates nothing, with and without a search region and when it bins frames of a
// larger camera: 200 frames of the real cube sequence (50 blown up 2 x 2) under the allocation
// counter, with a model trained in-process (before counting).
#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "core/model/model_view.hpp"
#include "core/recognizer.hpp"
#include "tests/support/alloc_counter.hpp"
#include "tests/support/cube_model.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/cad/load_cad.hpp"
#include "tools/common/calibration.hpp"
#include "tools/common/image_io.hpp"
#include "tools/common/steady_clock.hpp"
#include "tools/train/model_builder.hpp"
#include "tools/train/trainer.hpp"

namespace tribors::tools {
namespace {

TEST(RecognizerAlloc, TwoHundredRealFramesAllocateNothing) {
  const test::CubeModel m = test::TrainCubeModel(0.65, 80, 8);
  const Camera& cam = m.camera;
  const model::SerializedModel& bytes = m.bytes;
  model::ModelView view;
  std::string error;
  ASSERT_TRUE(view.Open({bytes.data(), bytes.size_bytes}, &error)) << error;
  std::vector<cv::Mat> frames;
  for (int f = 0; f < 200; ++f) {
    char name[64];
    std::snprintf(name, sizeof name, "mbt/cube/image%04d.pgm", f);
    frames.push_back(ReadGrey(test::VispPath(name)));
  }
  SteadyClock clock;
  RecognizerLimits limits;
  limits.time_budget_ms = 0;  // every frame runs its full search: the worst case for allocation
  // Recognizes every frame after a warm-up; returns the matches, with the allocations counted.
  auto run = [&](const RecognizerOptions& options, test::AllocStats* stats,
                 const std::vector<cv::Mat>& images = {}, const Camera* camera = nullptr) {
    const std::vector<cv::Mat>& in = images.empty() ? frames : images;
    Recognizer rec(view, camera ? *camera : cam, limits, options, clock);
    EXPECT_TRUE(rec.ok()) << rec.error();
    rec.Recognize(View(in[0]));  // warm-up
    int matched = 0;
    test::StartCountingAllocations();
    for (const cv::Mat& f : in)
      matched += rec.Recognize(View(f)).status == Status::kMatch;
    *stats = test::StopCountingAllocations();
    return matched;
  };
  test::AllocStats stats;
  const int matched = run({}, &stats);
  EXPECT_EQ(stats.allocations, 0u) << stats.bytes << " bytes";
  EXPECT_GT(matched, 100);  // the frames were really recognized, not rejected early

  // The same with a search region (the right 480 columns, where the cube is in most frames).
  RecognizerOptions in_region;
  in_region.region = {160, 0, 480, 480};
  const int region_matched = run(in_region, &stats);
  EXPECT_EQ(stats.allocations, 0u) << stats.bytes << " bytes";
  EXPECT_GT(region_matched, 50);

  // Frames of a camera twice the model's size, binned by the recognizer (50 frames blown up).
  std::vector<cv::Mat> large;
  for (int f = 0; f < 50; ++f) {
    large.emplace_back();
    cv::resize(frames[static_cast<std::size_t>(f)], large.back(), {}, 2, 2, cv::INTER_NEAREST);
  }
  const Camera twice = cam.Scaled(2);
  const int binned_matched = run({}, &stats, large, &twice);
  EXPECT_EQ(stats.allocations, 0u) << stats.bytes << " bytes";
  EXPECT_GT(binned_matched, 25);
}

}  // namespace
}  // namespace tribors::tools
