// GigeSource against Aravis' in-process fake GigE Vision camera on 127.0.0.1: real GVCP control
// and GVSP streaming over the loopback interface. Frames are the ViSP cube images injected with
// arv_fake_camera_set_fill_pattern; the image for a frame is chosen by its GVSP frame id, so
// every delivered frame can be checked bit for bit.
#include "drivers/camera/gige_source.hpp"

#include <arv.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "drivers/camera/uri.hpp"
#include "tests/support/fake_gige.hpp"
#include "tests/support/test_paths.hpp"

namespace tribors::camera {
namespace {

using Clock = std::chrono::steady_clock;
using test::CubeImages;
using test::Expected;
using test::FakeCamera;
using test::kH;
using test::kImages;
using test::kW;
using test::Pattern;

class GigeFake : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(tribors::test::HaveVisp()) << "visp-images-data is not installed";
    pattern_.images = CubeImages();
    for (const auto& image : pattern_.images)
      ASSERT_EQ(image.size(), static_cast<std::size_t>(kW * kH));
    serial_ = "TRB" + std::to_string(::getpid() % 100000) + "_" +
              ::testing::UnitTest::GetInstance()->current_test_info()->name();
    serial_ = serial_.substr(0, 15);
    camera_ = std::make_unique<FakeCamera>(serial_, &pattern_);
    ASSERT_TRUE(camera_->running()) << "the fake camera could not bind 127.0.0.1:3956";
  }
  void TearDown() override { camera_.reset(); }

  // Opens, configures 640x480 Mono8 at 50 Hz, starts. Returns the adjustments.
  std::vector<std::string> Start(FrameSource& source, StreamConfig config = {}) {
    std::vector<std::string> adjustments;
    EXPECT_EQ(source.open(), 0) << source.reason();
    if (config.width == 0) config.width = kW;
    if (config.height == 0) config.height = kH;
    if (config.frame_rate_hz == 0) config.frame_rate_hz = 50.0;
    EXPECT_EQ(source.configure(config, &adjustments), 0) << source.reason();
    EXPECT_EQ(source.start(), 0) << source.reason();
    return adjustments;
  }

  // Grabs until `n` frames were delivered or `seconds` passed; checks each bit for bit.
  int GrabExact(FrameSource& source, FrameSlot& slot, int n, double seconds) {
    int delivered = 0;
    const auto end = Clock::now() + std::chrono::duration<double>(seconds);
    while (delivered < n && Clock::now() < end) {
      const int rc = source.grab(slot, 1000);
      if (rc == -ETIMEDOUT) continue;
      EXPECT_EQ(rc, 0) << source.reason();
      if (rc != 0) break;
      EXPECT_EQ(slot.width, kW);
      EXPECT_EQ(slot.height, kH);
      const auto& want = Expected(pattern_, slot.frame_id);
      EXPECT_EQ(std::memcmp(slot.data, want.data(), want.size()), 0)
          << "frame " << slot.frame_id << " differs";
      ++delivered;
    }
    return delivered;
  }

  Pattern pattern_;
  std::string serial_;
  std::unique_ptr<FakeCamera> camera_;
};

TEST_F(GigeFake, FramesArriveBitExactBySerialIpAndDeviceId) {
  for (const std::string& id : {serial_, std::string("127.0.0.1"), "Aravis-Fake-" + serial_}) {
    SCOPED_TRACE(id);
    std::string error;
    auto source = CreateFrameSource("gige:" + id, &error);
    ASSERT_NE(source, nullptr) << error;
    Start(*source);
    EXPECT_EQ(source->info().serial, serial_);
    OwnedFrame frame(source->frame_bytes());
    EXPECT_EQ(GrabExact(*source, frame.slot(), 5, 10.0), 5);
    EXPECT_EQ(source->stats().delivered, 5u);
    source->close();
  }
}

TEST_F(GigeFake, Mono16IsScaledToEightBits) {
  GigeSource source(serial_, {});
  StreamConfig config;
  config.pixel_format = PixelFormat::kGrey16;  // asks for the deepest mono format
  std::vector<std::string> adjustments = Start(source, config);
  ASSERT_EQ(source.arv_pixel_format(), static_cast<std::uint32_t>(ARV_PIXEL_FORMAT_MONO_16));
  ASSERT_EQ(source.config().pixel_format, PixelFormat::kGrey16);
  OwnedFrame frame(source.frame_bytes());
  int rc = -ETIMEDOUT;
  for (int i = 0; i < 5 && rc == -ETIMEDOUT; ++i)
    rc = source.grab(frame.slot(), 1000);
  ASSERT_EQ(rc, 0) << source.reason();
  // Grey16 delivered as sent (Mono16 is MSB-aligned already).
  const auto& want = Expected(pattern_, frame.slot().frame_id);
  for (int i = 0; i < kW * kH; i += 997) {
    EXPECT_EQ(frame.slot().data[2 * i + 1], want[i]);
    EXPECT_EQ(frame.slot().data[2 * i], i & 0xFF);
  }
  source.close();

  // Mono16 from the camera delivered as Grey8: the high byte, bit-exact.
  std::string error;
  auto grey8 = CreateFrameSource("gige:" + serial_ + "?format=mono16", &error);
  ASSERT_NE(grey8, nullptr) << error;
  Start(*grey8);
  ASSERT_EQ(static_cast<GigeSource*>(grey8.get())->arv_pixel_format(),
            static_cast<std::uint32_t>(ARV_PIXEL_FORMAT_MONO_16));
  OwnedFrame frame8(grey8->frame_bytes());
  EXPECT_EQ(GrabExact(*grey8, frame8.slot(), 3, 10.0), 3);
}

TEST_F(GigeFake, ExposureGainAndTriggerModes) {
  GigeSource source(serial_, {});
  StreamConfig config;
  config.exposure_us = 2000.0;
  config.gain_db = 1.0;
  config.trigger = TriggerMode::kSoftware;
  Start(source, config);
  EXPECT_NEAR(source.config().exposure_us, 2000.0, 1.0);
  EXPECT_GE(source.config().gain_db, 0.0);
  OwnedFrame frame(source.frame_bytes());
  // Software trigger: nothing until triggered, then one frame.
  EXPECT_EQ(source.grab(frame.slot(), 300), -ETIMEDOUT);
  ASSERT_EQ(source.trigger(), 0) << source.reason();
  int rc = -ETIMEDOUT;
  for (int i = 0; i < 3 && rc == -ETIMEDOUT; ++i)
    rc = source.grab(frame.slot(), 1000);
  ASSERT_EQ(rc, 0) << source.reason();
  const auto& want = Expected(pattern_, frame.slot().frame_id);
  EXPECT_EQ(std::memcmp(frame.slot().data, want.data(), want.size()), 0);
  // A frame already queued is taken by grab() with timeout 0, which is how the cell empties the
  // queue before a trigger; with nothing queued, it times out.
  ASSERT_EQ(source.trigger(), 0) << source.reason();
  rc = -ETIMEDOUT;
  for (int i = 0; i < 30 && rc == -ETIMEDOUT; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the frame waits queued
    rc = source.grab(frame.slot(), 0);
  }
  EXPECT_EQ(rc, 0) << source.reason();
  EXPECT_EQ(source.grab(frame.slot(), 0), -ETIMEDOUT);
  source.stop();

  // Hardware trigger on Line0 (the fake has no line: no frames); Line3 does not exist.
  StreamConfig hw;
  hw.width = kW;
  hw.height = kH;
  hw.trigger = TriggerMode::kHardware;
  hw.trigger_line = 0;
  ASSERT_EQ(source.configure(hw, nullptr), 0) << source.reason();
  hw.trigger_line = 3;
  EXPECT_EQ(source.configure(hw, nullptr), -ENOTSUP);
  EXPECT_NE(std::string(source.reason()).find("Line3"), std::string::npos) << source.reason();

  // Back to free run; an oversized region is clamped and reported.
  StreamConfig free_run;
  free_run.width = 100000 % 65536;  // 34464 > sensor
  free_run.height = kH;
  std::vector<std::string> adjustments;
  ASSERT_EQ(source.configure(free_run, &adjustments), 0) << source.reason();
  ASSERT_FALSE(adjustments.empty());
  EXPECT_NE(adjustments[0].find("width: asked 34464"), std::string::npos) << adjustments[0];
}

TEST_F(GigeFake, PacketLossDropsIncompleteFramesAndDeliversOnlyCompleteOnes) {
  camera_.reset();
  camera_ = std::make_unique<FakeCamera>(serial_, &pattern_, 0.02);  // 2 % of GVSP packets lost
  GigeOptions options;
  options.packet_size = 8192;     // ~40 packets per 640x480 frame: ~45 % arrive complete
  options.packet_resend = false;  // the fake camera does not answer resend requests anyway
  options.frame_retention_ms = 100;
  GigeSource source(serial_, options);
  StreamConfig config;
  config.frame_rate_hz = 50.0;
  Start(source, config);
  EXPECT_EQ(source.packet_size(), 8192);
  OwnedFrame frame(source.frame_bytes());
  const int delivered = GrabExact(source, frame.slot(), 15, 20.0);
  EXPECT_GE(delivered, 15);
  EXPECT_GT(source.stats().dropped, 0u) << "no frame was dropped at 2 % packet loss";
  std::uint64_t completed = 0, failures = 0, missing = 0;
  source.stream_statistics(&completed, &failures, nullptr, nullptr, &missing);
  EXPECT_GT(missing, 0u);
  std::printf(
      "packet loss: delivered %d, dropped %llu (stream: %llu completed, %llu failures, "
      "%llu missing packets)\n",
      delivered, static_cast<unsigned long long>(source.stats().dropped),
      static_cast<unsigned long long>(completed), static_cast<unsigned long long>(failures),
      static_cast<unsigned long long>(missing));
}

TEST_F(GigeFake, StoppedCameraIsAnErrorThenReconnectsWhenItIsBack) {
  GigeOptions options;
  options.reconnect_initial_ms = 200;
  options.reconnect_max_ms = 1000;
  GigeSource source(serial_, options);
  Start(source);
  OwnedFrame frame(source.frame_bytes());
  ASSERT_EQ(GrabExact(source, frame.slot(), 3, 10.0), 3);

  camera_.reset();  // the camera goes away: no stream, no heartbeat answers
  int rc = 0;
  const auto lost_deadline = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < lost_deadline) {
    rc = source.grab(frame.slot(), 500);
    if (rc == -ENODEV) break;
    ASSERT_TRUE(rc == 0 || rc == -ETIMEDOUT) << rc << ": " << source.reason();  // 0: queued frames
  }
  ASSERT_EQ(rc, -ENODEV) << "control-lost not reported within 30 s";
  EXPECT_EQ(source.state(), SourceState::kError);
  EXPECT_NE(std::string(source.reason()).find("control lost"), std::string::npos)
      << source.reason();

  // While it is away, reconnect attempts fail with backoff and keep the Error state.
  const auto t0 = Clock::now();
  EXPECT_EQ(source.grab(frame.slot(), 300), -ENODEV);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 10.0);
  EXPECT_EQ(source.state(), SourceState::kError);

  camera_ = std::make_unique<FakeCamera>(serial_, &pattern_);  // back, same serial
  int delivered = 0;
  const auto back_deadline = Clock::now() + std::chrono::seconds(30);
  while (delivered < 3 && Clock::now() < back_deadline) {
    rc = source.grab(frame.slot(), 500);
    if (rc != 0) continue;
    const auto& want = Expected(pattern_, frame.slot().frame_id);
    EXPECT_EQ(std::memcmp(frame.slot().data, want.data(), want.size()), 0);
    ++delivered;
  }
  EXPECT_EQ(delivered, 3) << source.reason();
  EXPECT_EQ(source.state(), SourceState::kRunning);
  EXPECT_EQ(source.stats().reconnects, 1u);
}

// Releases Aravis' global device list at exit (keeps LeakSanitizer reports to real leaks).
class AravisEnvironment : public ::testing::Environment {
 public:
  void TearDown() override { arv_shutdown(); }
};
const auto* const kAravisEnvironment = ::testing::AddGlobalTestEnvironment(new AravisEnvironment);

TEST(Gige, MissingCameraFailsOpenWithTheReason) {
  GigeSource source("NoSuchCamera-42", {});
  EXPECT_EQ(source.open(), -ENODEV);
  EXPECT_NE(std::string(source.reason()).find("NoSuchCamera-42"), std::string::npos)
      << source.reason();
  EXPECT_EQ(source.state(), SourceState::kClosed);
}

}  // namespace
}  // namespace tribors::camera
