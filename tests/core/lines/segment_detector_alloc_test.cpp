// SegmentDetector::Detect() allocates nothing: 100 calls on real camera frames (ViSP mbt/cube,
// 640x480), plus the overflow and refusal paths, with the global allocator counted.
#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/core.hpp>
#include <vector>

#include "core/lines/segment_detector.hpp"
#include "tests/support/alloc_counter.hpp"
#include "tests/support/test_paths.hpp"
#include "tools/common/image_io.hpp"

namespace tribors {
namespace {

constexpr int kFrames = 25;
constexpr int kCalls = 100;

TEST(SegmentDetectorAlloc, DetectAllocatesNothingOnRealFrames) {
  ASSERT_TRUE(test::HaveVisp()) << "visp-images-data is not installed";
  // Everything that allocates happens before counting: the frames, the detector, the outputs.
  std::vector<cv::Mat> frames;
  for (int i = 0; i < kFrames; ++i) {
    char rel[64];
    std::snprintf(rel, sizeof(rel), "mbt/cube/image%04d.pgm", i * 8);
    frames.push_back(tools::ReadGrey(test::VispPath(rel)));
  }
  std::vector<ImageView> views;
  for (const cv::Mat& f : frames)
    views.push_back(tools::View(f));
  SegmentDetectorOptions options;
  options.max_width = 640;
  options.max_height = 480;
  SegmentDetector detector(options);
  FixedVector<Segment> segments(options.max_segments);
  SegmentDetectorOptions tiny_options = options;
  tiny_options.max_segments = 3;
  SegmentDetector tiny(tiny_options);
  FixedVector<Segment> few(3);
  SegmentDetectorOptions small_options = options;
  small_options.max_width = 320;
  SegmentDetector small(small_options);

  std::size_t total = 0;
  int too_many = 0, too_large = 0;
  test::StartCountingAllocations();
  for (int i = 0; i < kCalls; ++i) {
    const ImageView& v = views[static_cast<std::size_t>(i) % views.size()];
    if (detector.Detect(v, segments) == DetectStatus::kOk) total += segments.size();
  }
  for (int i = 0; i < 5; ++i) {
    too_many +=
        tiny.Detect(views[static_cast<std::size_t>(i)], few) == DetectStatus::kTooManySegments;
    too_large +=
        small.Detect(views[static_cast<std::size_t>(i)], segments) == DetectStatus::kImageTooLarge;
  }
  const test::AllocStats stats = test::StopCountingAllocations();

  EXPECT_EQ(stats.allocations, 0u)
      << stats.bytes << " bytes in " << stats.allocations << " allocations during Detect()";
  EXPECT_GT(total, static_cast<std::size_t>(kCalls) * 50) << "the frames gave too few segments";
  EXPECT_EQ(too_many, 5);
  EXPECT_EQ(too_large, 5);
}

}  // namespace
}  // namespace tribors
