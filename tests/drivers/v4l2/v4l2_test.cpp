// V4L2Source against the kernel's vivid virtual capture device. Skips (with the reason) when no
// vivid node exists: load it with `sudo modprobe vivid` (n_devs=1 node_types=0x1).
#include "drivers/camera/v4l2_source.hpp"

#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <filesystem>
#include <string>

#include "drivers/camera/uri.hpp"

namespace tribors::camera {
namespace {

std::string FindVivid() {
  std::error_code ec;
  for (int i = 0; i < 64; ++i) {
    const std::string node = "/dev/video" + std::to_string(i);
    if (std::filesystem::exists(node, ec) && V4l2Source::IsVivid(node)) return node;
  }
  return {};
}

class Vivid : public ::testing::Test {
 protected:
  void SetUp() override {
    node_ = FindVivid();
    if (node_.empty())
      GTEST_SKIP() << "no vivid V4L2 device (/dev/video* from the vivid driver); "
                      "run `sudo modprobe vivid` to enable these tests";
  }
  std::string node_;
};

TEST_F(Vivid, StreamsGreyFramesWithIncreasingSequence) {
  std::string error;
  auto source = CreateFrameSource("v4l2:" + node_, &error);
  ASSERT_NE(source, nullptr) << error;
  ASSERT_EQ(source->open(), 0) << source->reason();
  StreamConfig config;
  config.width = 640;
  config.height = 480;
  config.frame_rate_hz = 30;
  std::vector<std::string> adjustments;
  ASSERT_EQ(source->configure(config, &adjustments), 0) << source->reason();
  for (const auto& a : adjustments)
    std::printf("adjusted: %s\n", a.c_str());
  ASSERT_EQ(source->start(), 0) << source->reason();
  OwnedFrame frame(source->frame_bytes());
  std::uint64_t last = 0;
  for (int i = 0; i < 10; ++i) {
    ASSERT_EQ(source->grab(frame.slot(), 2000), 0) << source->reason();
    EXPECT_EQ(frame.slot().width, config.width);
    if (i > 0) {
      EXPECT_GT(frame.slot().frame_id, last);
    }
    last = frame.slot().frame_id;
  }
  EXPECT_EQ(source->stop(), 0);
  source->close();
}

TEST_F(Vivid, EveryFormatConvertsToGrey8) {
  for (const char* format : {"grey", "y16", "yuyv"}) {
    SCOPED_TRACE(format);
    std::string error;
    auto source = CreateFrameSource("v4l2:" + node_ + "?format=" + format, &error);
    ASSERT_NE(source, nullptr) << error;
    ASSERT_EQ(source->open(), 0) << source->reason();
    StreamConfig config;
    config.width = 320;
    config.height = 240;
    const int rc = source->configure(config, nullptr);
    if (rc == -ENOTSUP) continue;  // this vivid instance does not offer it
    ASSERT_EQ(rc, 0) << source->reason();
    ASSERT_EQ(source->start(), 0) << source->reason();
    OwnedFrame frame(source->frame_bytes());
    ASSERT_EQ(source->grab(frame.slot(), 2000), 0) << source->reason();
    EXPECT_EQ(frame.slot().format, PixelFormat::kGrey8);
    source->close();
  }
}

TEST(V4l2, MissingDeviceFailsOpenWithTheReason) {
  V4l2Source source("/dev/video-nonexistent", {});
  EXPECT_EQ(source.open(), -ENOENT);
  EXPECT_NE(std::string(source.reason()).find("/dev/video-nonexistent"), std::string::npos);
  V4l2Source not_video("/dev/null", {});
  EXPECT_NE(not_video.open(), 0);
  EXPECT_NE(std::string(not_video.reason()).find("VIDIOC_QUERYCAP"), std::string::npos)
      << not_video.reason();
}

}  // namespace
}  // namespace tribors::camera
