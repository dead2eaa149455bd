// Steady-state grabbing allocates nothing: replay (recorded pace and fast, looping over the
// seam, and through a bad frame) and image sequences, after start().
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <vector>

#include "drivers/camera/images_source.hpp"
#include "drivers/camera/pgm.hpp"
#include "drivers/camera/recording.hpp"
#include "drivers/camera/replay_source.hpp"
#include "tests/drivers/replay/recording_test_util.hpp"
#include "tests/support/alloc_counter.hpp"
#include "tests/support/test_paths.hpp"

namespace tribors::camera {
namespace {

TEST(FrameSourceAlloc, ReplayGrabAllocatesNothing) {
  const std::string path = tribors::test::TempDir() + "/alloc.trrec";
  ASSERT_EQ(testing::WriteRecording(path, 64, 48, 4, 1'000'000), "");
  // Corrupt frame 2 so the error path is exercised too.
  {
    std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(static_cast<std::streamoff>(256 + 2 * RecordBytes(64 * 48) + 100));
    f.put('\x55');
  }
  for (const ReplayPace pace : {ReplayPace::kRecorded, ReplayPace::kFast}) {
    ReplaySource source(path, {pace, true, 1.0});
    ASSERT_EQ(source.open(), 0) << source.reason();
    StreamConfig config;
    ASSERT_EQ(source.configure(config, nullptr), 0);
    ASSERT_EQ(source.start(), 0);
    OwnedFrame frame(source.frame_bytes());
    ASSERT_EQ(source.grab(frame.slot(), 1000), 0);  // warm-up
    tribors::test::StartCountingAllocations();
    int ok = 0, bad = 0;
    for (int i = 0; i < 20; ++i) {
      const int rc = source.grab(frame.slot(), 1000);
      ok += rc == 0;
      bad += rc == -EBADMSG;
    }
    const auto stats = tribors::test::StopCountingAllocations();
    EXPECT_EQ(stats.allocations, 0u) << stats.bytes << " bytes";
    EXPECT_EQ(ok, 15);
    EXPECT_EQ(bad, 5);
  }
}

TEST(FrameSourceAlloc, ImagesGrabAllocatesNothing) {
  const std::string dir = tribors::test::TempDir() + "/alloc_images";
  std::filesystem::create_directories(dir);
  std::vector<std::uint8_t> px(32 * 16, 9);
  for (int i = 0; i < 3; ++i)
    ASSERT_EQ(WritePgm((dir + "/i" + std::to_string(i) + ".pgm").c_str(), px.data(), 32, 16, 32, 1),
              0);
  for (const std::string& target : {dir, dir + "/i%d.pgm"}) {
    ImagesSource source(target, {0.0, true, -1});
    ASSERT_EQ(source.open(), 0) << source.reason();
    ASSERT_EQ(source.start(), 0);
    OwnedFrame frame(source.frame_bytes());
    ASSERT_EQ(source.grab(frame.slot(), 100), 0);
    tribors::test::StartCountingAllocations();
    for (int i = 0; i < 10; ++i)
      EXPECT_EQ(source.grab(frame.slot(), 100), 0);
    const auto stats = tribors::test::StopCountingAllocations();
    EXPECT_EQ(stats.allocations, 0u) << target << ": " << stats.bytes << " bytes";
  }
}

}  // namespace
}  // namespace tribors::camera
