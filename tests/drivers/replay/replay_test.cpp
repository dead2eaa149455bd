// ReplaySource: playback of recordings through FrameSource, pacing (steady clock, tolerant
// bounds: behaviour, not performance), looping, bad frames, end of stream, configuration.
#include "drivers/camera/replay_source.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <vector>

#include "drivers/camera/uri.hpp"
#include "tests/drivers/replay/recording_test_util.hpp"
#include "tests/support/test_paths.hpp"

namespace tribors::camera {
namespace {

using testing::MakeFrame;
using testing::WriteRecording;
using Clock = std::chrono::steady_clock;

constexpr int kW = 32;
constexpr int kH = 24;

std::string Temp(const std::string& name) {
  return tribors::test::TempDir() + "/" + name;
}

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

std::unique_ptr<FrameSource> Open(const std::string& uri) {
  std::string error;
  auto source = CreateFrameSource(uri, &error);
  EXPECT_NE(source, nullptr) << error;
  if (!source) return nullptr;
  EXPECT_EQ(source->open(), 0) << source->reason();
  StreamConfig config;
  EXPECT_EQ(source->configure(config, nullptr), 0) << source->reason();
  EXPECT_EQ(source->start(), 0) << source->reason();
  return source;
}

/// Plays the six frames of `uri` and checks the recorded pace of 40 ms a frame: none early (a
/// sleep only overshoots), the last not absurdly late on a loaded machine.
void ExpectFortyMillisecondPace(const std::string& uri) {
  auto source = Open(uri);
  ASSERT_NE(source, nullptr);
  OwnedFrame frame(source->frame_bytes());
  ASSERT_EQ(source->grab(frame.slot(), 1000), 0);
  const auto t0 = Clock::now();
  std::vector<double> at;
  for (int i = 1; i < 6; ++i) {
    ASSERT_EQ(source->grab(frame.slot(), 1000), 0) << source->reason();
    at.push_back(Seconds(t0, Clock::now()));
  }
  for (int i = 0; i < 5; ++i)
    EXPECT_GE(at[i], 0.040 * (i + 1) - 0.002) << "frame " << i + 1;
  EXPECT_LT(at[4], 0.200 + 0.5);
}

TEST(Replay, FastPlaysEveryFrameOnceThenEnds) {
  const std::string path = Temp("fast.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 5, 200'000'000), "");  // 200 ms apart when recorded
  auto source = Open("replay:" + path + "?pace=fast");
  ASSERT_NE(source, nullptr);
  OwnedFrame frame(source->frame_bytes());
  const auto t0 = Clock::now();
  for (int i = 0; i < 5; ++i) {
    ASSERT_EQ(source->grab(frame.slot(), 1000), 0) << source->reason();
    EXPECT_EQ(frame.slot().frame_id, 100u + i);
    EXPECT_EQ(frame.slot().sequence, static_cast<std::uint64_t>(i));
    EXPECT_EQ(frame.slot().width, kW);
    EXPECT_EQ(frame.slot().height, kH);
    EXPECT_EQ(frame.slot().stride, kW);
    const auto expected = MakeFrame(kW, kH, i);
    EXPECT_EQ(std::memcmp(frame.slot().data, expected.data(), expected.size()), 0);
  }
  // As fast as possible: far less than the recorded 0.8 s.
  EXPECT_LT(Seconds(t0, Clock::now()), 0.4);
  EXPECT_EQ(source->grab(frame.slot(), 100), -ENODATA);
  EXPECT_EQ(source->state(), SourceState::kEnded);
  EXPECT_EQ(source->stats().delivered, 5u);
  EXPECT_NE(std::string(source->reason()).find("end of recording"), std::string::npos);
}

TEST(Replay, RecordedPaceFollowsTimestamps) {
  const std::string path = Temp("paced.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 6, 40'000'000), "");  // 40 ms apart: 200 ms in all
  ExpectFortyMillisecondPace("replay:" + path);                // pace=recorded is the default
}

// Timestamps that go back part-way (a camera whose clock restarted on a reconnect): the frames
// after the jump are still paced, one recorded interval after the last frame and 40 ms apart;
// they used to play as fast as possible.
TEST(Replay, RecordedPaceGoesOnAfterTheTimestampsJumpBack) {
  const std::string path = Temp("jump.trrec");
  {
    RecordingWriter writer;
    ASSERT_EQ(writer.open(path, kW, kH, PixelFormat::kGrey8, RecordingMetadata{}), 0)
        << writer.reason();
    const std::int64_t stamps_ms[] = {1000, 1040, 1080, 10, 50, 90};
    for (int i = 0; i < 6; ++i) {
      const auto f = MakeFrame(kW, kH, i);
      ASSERT_EQ(writer.write(f.data(), kW, 100 + i, stamps_ms[i] * 1'000'000), 0);
    }
    ASSERT_EQ(writer.close(), 0);
  }
  ExpectFortyMillisecondPace("replay:" + path);
}

// A timestamp far ahead (a corrupt clock, 30 years on) is a clock jump like one that goes
// back: the frames after it are paced on 40 ms apart. The replay used to wait out the gap,
// every grab() a timeout, until the caller gave up. With max_gap=0 the gap is waited out.
void WriteForwardJump(const std::string& path) {
  RecordingWriter writer;
  ASSERT_EQ(writer.open(path, kW, kH, PixelFormat::kGrey8, RecordingMetadata{}), 0)
      << writer.reason();
  const std::int64_t stamps_ns[] = {1'000'000'000,
                                    1'040'000'000,
                                    1'080'000'000,
                                    1'000'000'000'000'000'000,
                                    1'000'000'000'040'000'000,
                                    1'000'000'000'080'000'000};
  for (int i = 0; i < 6; ++i) {
    const auto f = MakeFrame(kW, kH, i);
    ASSERT_EQ(writer.write(f.data(), kW, 100 + i, stamps_ns[i]), 0);
  }
  ASSERT_EQ(writer.close(), 0);
}

TEST(Replay, RecordedPaceGoesOnAfterATimestampFarAhead) {
  const std::string path = Temp("ahead.trrec");
  WriteForwardJump(path);
  ExpectFortyMillisecondPace("replay:" + path);
  auto source = Open("replay:" + path);
  ASSERT_NE(source, nullptr);
  OwnedFrame frame(source->frame_bytes());
  for (int i = 0; i < 6; ++i)
    ASSERT_EQ(source->grab(frame.slot(), 1000), 0) << "frame " << i << ": " << source->reason();
  EXPECT_EQ(static_cast<ReplaySource*>(source.get())->clock_jumps(), 1u);
  EXPECT_EQ(source->stats().timeouts, 0u);
}

TEST(Replay, MaxGapZeroWaitsOutAGap) {
  const std::string path = Temp("ahead0.trrec");
  WriteForwardJump(path);
  auto source = Open("replay:" + path + "?max_gap=0");
  ASSERT_NE(source, nullptr);
  OwnedFrame frame(source->frame_bytes());
  for (int i = 0; i < 3; ++i)
    ASSERT_EQ(source->grab(frame.slot(), 1000), 0) << source->reason();
  EXPECT_EQ(source->grab(frame.slot(), 50), -ETIMEDOUT);
  EXPECT_EQ(static_cast<ReplaySource*>(source.get())->clock_jumps(), 0u);
}

TEST(Replay, SpeedFactorScalesThePace) {
  const std::string path = Temp("speed.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 5, 100'000'000), "");  // 400 ms recorded
  auto source = Open("replay:" + path + "?speed=4");
  ASSERT_NE(source, nullptr);
  OwnedFrame frame(source->frame_bytes());
  const auto t0 = Clock::now();
  for (int i = 0; i < 5; ++i)
    ASSERT_EQ(source->grab(frame.slot(), 1000), 0);
  const double s = Seconds(t0, Clock::now());
  EXPECT_GE(s, 0.100 - 0.002);
  EXPECT_LT(s, 0.400);
}

TEST(Replay, TimeoutShorterThanTheNextFrameReturnsTimedOutWithoutSkipping) {
  const std::string path = Temp("timeout.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 2, 300'000'000), "");
  auto source = Open("replay:" + path);
  ASSERT_NE(source, nullptr);
  OwnedFrame frame(source->frame_bytes());
  ASSERT_EQ(source->grab(frame.slot(), 1000), 0);
  const auto t0 = Clock::now();
  EXPECT_EQ(source->grab(frame.slot(), 50), -ETIMEDOUT);
  const double waited = Seconds(t0, Clock::now());
  EXPECT_GE(waited, 0.045);
  EXPECT_LT(waited, 0.250);
  EXPECT_EQ(source->stats().timeouts, 1u);
  ASSERT_EQ(source->grab(frame.slot(), 1000), 0);  // the same frame, not skipped
  EXPECT_EQ(frame.slot().frame_id, 101u);
}

TEST(Replay, LoopRestartsAfterTheLastFrame) {
  const std::string path = Temp("loop.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 3, 10'000'000), "");
  auto source = Open("replay:" + path + "?loop=1");
  ASSERT_NE(source, nullptr);
  EXPECT_FALSE(source->info().finite);
  OwnedFrame frame(source->frame_bytes());
  const auto t0 = Clock::now();
  for (int i = 0; i < 10; ++i) {
    ASSERT_EQ(source->grab(frame.slot(), 1000), 0) << source->reason();
    EXPECT_EQ(frame.slot().frame_id, 100u + i % 3) << i;
    EXPECT_EQ(frame.slot().sequence, static_cast<std::uint64_t>(i));
  }
  // 10 frames 10 ms apart, the loop seam one interval too: >= 90 ms.
  EXPECT_GE(Seconds(t0, Clock::now()), 0.090 - 0.002);
  EXPECT_EQ(static_cast<ReplaySource*>(source.get())->loops(), 3u);
}

// A one-frame recording played in a loop has no recorded interval: it looped at about 200,000
// frames per second; now at its nominal rate (25 Hz here).
TEST(Replay, AOneFrameRecordingLoopsAtItsNominalRate) {
  const std::string path = Temp("one.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 1, 40'000'000), "");
  auto source = Open("replay:" + path + "?loop=1");
  ASSERT_NE(source, nullptr);
  OwnedFrame frame(source->frame_bytes());
  ASSERT_EQ(source->grab(frame.slot(), 1000), 0) << source->reason();
  const auto t0 = Clock::now();
  for (int i = 0; i < 5; ++i)
    ASSERT_EQ(source->grab(frame.slot(), 1000), 0) << source->reason();
  const double s = Seconds(t0, Clock::now());
  EXPECT_GE(s, 0.200 - 0.002);
  EXPECT_LT(s, 0.200 + 0.5);
}

TEST(Replay, CorruptAndTruncatedFramesAreFrameLevelErrorsAndTheGoodOnesPlay) {
  const std::string path = Temp("bad.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 5), "");
  std::vector<char> bytes;
  {
    std::ifstream f(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  const std::size_t record = RecordBytes(kW * kH);
  bytes[256 + 1 * record + 40] ^= 0x01;  // payload of frame 1
  bytes[256 + 3 * record + 2] ^= 0x01;   // header of frame 3
  bytes.resize(bytes.size() - 10);       // frame 4 cut off
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  auto source = Open("replay:" + path + "?pace=fast");
  ASSERT_NE(source, nullptr);
  OwnedFrame frame(source->frame_bytes());
  std::vector<int> codes;
  std::vector<std::string> reasons;
  for (int i = 0; i < 6; ++i) {
    codes.push_back(source->grab(frame.slot(), 100));
    reasons.emplace_back(source->reason());
    if (codes.back() == 0) {
      EXPECT_EQ(frame.slot().frame_id, 100u + i);
    }
  }
  EXPECT_EQ(codes, (std::vector<int>{0, -EBADMSG, 0, -EBADMSG, -EBADMSG, -ENODATA}));
  EXPECT_NE(reasons[1].find("frame 1 of 5: payload CRC mismatch"), std::string::npos) << reasons[1];
  EXPECT_NE(reasons[3].find("frame 3 of 5: bad frame header"), std::string::npos) << reasons[3];
  EXPECT_NE(reasons[4].find("frame 4 of 5: truncated"), std::string::npos) << reasons[4];
  EXPECT_EQ(source->stats().delivered, 2u);
  EXPECT_EQ(source->stats().bad, 3u);
}

TEST(Replay, ConfigureReportsWhatItCannotChange) {
  const std::string path = Temp("cfg.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 1), "");
  ReplaySource source(path, {});
  ASSERT_EQ(source.open(), 0);
  EXPECT_EQ(source.info().native_width, kW);
  EXPECT_EQ(source.info().model, "Synthetic");
  StreamConfig config;
  config.width = 640;
  config.height = 480;
  config.exposure_us = 1000;
  config.trigger = TriggerMode::kSoftware;
  std::vector<std::string> adjustments;
  ASSERT_EQ(source.configure(config, &adjustments), 0);
  EXPECT_EQ(config.width, kW);
  EXPECT_EQ(config.height, kH);
  EXPECT_EQ(config.trigger, TriggerMode::kFreeRun);
  EXPECT_DOUBLE_EQ(config.exposure_us, 5000.0);  // the recorded value
  ASSERT_EQ(adjustments.size(), 4u);
  EXPECT_EQ(adjustments[0], "width: asked 640, using 32 (the recording's size)");

  StreamConfig invalid;
  invalid.buffer_count = 0;
  EXPECT_EQ(source.configure(invalid, nullptr), -EINVAL);
  EXPECT_NE(std::string(source.reason()).find("buffer_count"), std::string::npos);
}

TEST(Replay, StateMachineRejectsCallsOutOfOrder) {
  const std::string path = Temp("state.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 2), "");
  ReplaySource source(path, {ReplayPace::kFast, false, 1.0});
  OwnedFrame frame(kW * kH);
  EXPECT_EQ(source.grab(frame.slot(), 10), -EPIPE);
  StreamConfig config;
  EXPECT_EQ(source.configure(config, nullptr), -EPIPE);
  ASSERT_EQ(source.open(), 0);
  ASSERT_EQ(source.start(), 0);  // configures with defaults
  OwnedFrame small(10);
  EXPECT_EQ(source.grab(small.slot(), 10), -ENOSPC);
  EXPECT_EQ(source.grab(frame.slot(), 10), 0);
  EXPECT_EQ(source.stop(), 0);
  EXPECT_EQ(source.state(), SourceState::kConfigured);
  EXPECT_EQ(source.grab(frame.slot(), 10), -EPIPE);
  ASSERT_EQ(source.start(), 0);  // restarts from the first frame
  EXPECT_EQ(source.grab(frame.slot(), 10), 0);
  EXPECT_EQ(frame.slot().frame_id, 100u);
  source.close();
  EXPECT_EQ(source.state(), SourceState::kClosed);
}

TEST(Replay, MissingOrForeignFileFailsOpenWithTheReason) {
  ReplaySource missing("/nonexistent/run.trrec", {});
  EXPECT_EQ(missing.open(), -ENOENT);
  EXPECT_NE(std::string(missing.reason()).find("/nonexistent/run.trrec"), std::string::npos);
  const std::string path = Temp("foreign.trrec");
  {
    std::ofstream f(path, std::ios::binary);
    f << std::string(300, 'x');
  }
  ReplaySource foreign(path, {});
  EXPECT_EQ(foreign.open(), -EINVAL);
  EXPECT_NE(std::string(foreign.reason()).find("not a tribors recording"), std::string::npos);
}

}  // namespace
}  // namespace tribors::camera
