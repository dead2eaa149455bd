// The .trrec format: round trip, crash (stale count), truncation at every frame boundary and in
// the middle of frames, and single-byte corruption anywhere in a frame.
#include "drivers/camera/recording.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <vector>

#include "core/util/crc32.hpp"
#include "tests/drivers/replay/recording_test_util.hpp"
#include "tests/support/test_paths.hpp"

namespace tribors::camera {
namespace {

using testing::MakeFrame;
using testing::WriteRecording;

constexpr int kW = 37;  // odd width: payload is not a multiple of 8, records are padded
constexpr int kH = 11;
constexpr int kFrames = 6;

std::string Temp(const std::string& name) {
  return tribors::test::TempDir() + "/" + name;
}

std::vector<char> ReadAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<char>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

void WriteAll(const std::string& path, const std::vector<char>& bytes, std::size_t size) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(size));
}

TEST(Crc32, KnownValues) {
  EXPECT_EQ(Crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(Crc32("", 0), 0u);
  // Incremental == one shot.
  const char* text = "The quick brown fox jumps over the lazy dog";
  EXPECT_EQ(Crc32(text, std::strlen(text)), 0x414FA339u);
  EXPECT_EQ(Crc32(text + 10, std::strlen(text) - 10, Crc32(text, 10)), 0x414FA339u);
}

TEST(Recording, RoundTripKeepsPixelsIdsTimestampsAndMetadata) {
  const std::string path = Temp("roundtrip.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, kFrames, 20'000'000), "");
  RecordingReader reader;
  ASSERT_EQ(reader.open(path), 0) << reader.reason();
  EXPECT_EQ(reader.width(), kW);
  EXPECT_EQ(reader.height(), kH);
  EXPECT_EQ(reader.format(), PixelFormat::kGrey8);
  EXPECT_EQ(reader.frame_count(), static_cast<std::uint64_t>(kFrames));
  EXPECT_EQ(reader.header().frame_count, static_cast<std::uint64_t>(kFrames));
  EXPECT_FALSE(reader.count_stale());
  EXPECT_STREQ(reader.header().camera_model, "Synthetic");
  EXPECT_STREQ(reader.header().camera_serial, "S123");
  EXPECT_STREQ(reader.header().source_uri, "test:synthetic");
  EXPECT_DOUBLE_EQ(reader.header().exposure_us, 5000.0);
  EXPECT_DOUBLE_EQ(reader.header().gain_db, 2.0);
  EXPECT_DOUBLE_EQ(reader.header().frame_rate_hz, 50.0);
  for (int i = 0; i < kFrames; ++i) {
    const RecordedFrame f = reader.frame(i);
    ASSERT_EQ(f.status, FrameStatus::kOk) << "frame " << i;
    EXPECT_EQ(f.frame_id, 100u + i);
    EXPECT_EQ(f.timestamp_ns, 1'000'000'000LL + i * 20'000'000LL);
    const auto expected = MakeFrame(kW, kH, i);
    EXPECT_EQ(std::memcmp(f.pixels, expected.data(), expected.size()), 0) << "frame " << i;
  }
  EXPECT_EQ(reader.frame(kFrames).status, FrameStatus::kTruncated);
  // File size is exactly header + records.
  EXPECT_EQ(std::filesystem::file_size(path), 256u + kFrames * RecordBytes(kW * kH));
}

TEST(Recording, StridedInputIsPacked) {
  const std::string path = Temp("strided.trrec");
  RecordingWriter writer;
  ASSERT_EQ(writer.open(path, 4, 3, PixelFormat::kGrey8, {}), 0) << writer.reason();
  const std::uint8_t rows[3][8] = {
      {1, 2, 3, 4, 99, 99, 99, 99}, {5, 6, 7, 8, 99, 99, 99, 99}, {9, 10, 11, 12, 99, 99, 99, 99}};
  ASSERT_EQ(writer.write(&rows[0][0], 8, 7, 42), 0) << writer.reason();
  ASSERT_EQ(writer.close(), 0);
  RecordingReader reader;
  ASSERT_EQ(reader.open(path), 0) << reader.reason();
  const RecordedFrame f = reader.frame(0);
  ASSERT_EQ(f.status, FrameStatus::kOk);
  for (int i = 0; i < 12; ++i)
    EXPECT_EQ(f.pixels[i], i + 1);
}

TEST(Recording, Grey16RoundTrip) {
  const std::string path = Temp("grey16.trrec");
  RecordingWriter writer;
  ASSERT_EQ(writer.open(path, 3, 2, PixelFormat::kGrey16, {}), 0);
  const std::uint16_t px[6] = {0, 1, 256, 4095, 40000, 65535};
  ASSERT_EQ(writer.write(reinterpret_cast<const std::uint8_t*>(px), 6, 1, 2), 0);
  writer.close();
  RecordingReader reader;
  ASSERT_EQ(reader.open(path), 0);
  EXPECT_EQ(reader.format(), PixelFormat::kGrey16);
  const RecordedFrame f = reader.frame(0);
  ASSERT_EQ(f.status, FrameStatus::kOk);
  EXPECT_EQ(std::memcmp(f.pixels, px, sizeof(px)), 0);
}

TEST(Recording, StaleCountAfterKilledWriterStillPlaysEveryCompleteFrame) {
  // A writer killed after a record but before the count update: the count is one short.
  const std::string path = Temp("stale.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, kFrames), "");
  auto bytes = ReadAll(path);
  const std::uint64_t stale = kFrames - 1;
  std::memcpy(bytes.data() + offsetof(RecordingHeader, frame_count), &stale, sizeof(stale));
  WriteAll(path, bytes, bytes.size());
  RecordingReader reader;
  ASSERT_EQ(reader.open(path), 0) << reader.reason();
  EXPECT_TRUE(reader.count_stale());
  EXPECT_EQ(reader.frame_count(), static_cast<std::uint64_t>(kFrames));
  for (int i = 0; i < kFrames; ++i)
    EXPECT_EQ(reader.frame(i).status, FrameStatus::kOk) << i;

  // A count of zero (killed right after the first record): still everything.
  const std::uint64_t zero = 0;
  std::memcpy(bytes.data() + offsetof(RecordingHeader, frame_count), &zero, sizeof(zero));
  WriteAll(path, bytes, bytes.size());
  ASSERT_EQ(reader.open(path), 0);
  EXPECT_EQ(reader.frame_count(), static_cast<std::uint64_t>(kFrames));
}

TEST(Recording, TruncationAtEveryBoundaryAndMidFrameKeepsTheCompleteFrames) {
  const std::string path = Temp("full.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, kFrames), "");
  const auto bytes = ReadAll(path);
  const std::size_t record = RecordBytes(kW * kH);
  const std::string cut = Temp("cut.trrec");
  for (int complete = 0; complete <= kFrames; ++complete) {
    // At the boundary, inside the frame header, just after it, mid-payload, one byte short.
    const std::size_t boundary = 256 + complete * record;
    std::vector<std::size_t> cuts = {boundary};
    if (complete < kFrames) {
      cuts.push_back(boundary + 1);
      cuts.push_back(boundary + 31);
      cuts.push_back(boundary + 32);
      cuts.push_back(boundary + 32 + (kW * kH) / 2);
      cuts.push_back(boundary + record - 1);
    }
    for (const std::size_t size : cuts) {
      SCOPED_TRACE("complete=" + std::to_string(complete) + " size=" + std::to_string(size));
      WriteAll(cut, bytes, size);
      RecordingReader reader;
      ASSERT_EQ(reader.open(cut), 0) << reader.reason();
      EXPECT_EQ(reader.complete_records(), static_cast<std::uint64_t>(complete));
      // The header still says kFrames: the missing/partial ones are reported, not hidden.
      EXPECT_EQ(reader.frame_count(), static_cast<std::uint64_t>(kFrames));
      for (int i = 0; i < kFrames; ++i) {
        const RecordedFrame f = reader.frame(i);
        if (i < complete) {
          ASSERT_EQ(f.status, FrameStatus::kOk) << "frame " << i;
          const auto expected = MakeFrame(kW, kH, i);
          EXPECT_EQ(std::memcmp(f.pixels, expected.data(), expected.size()), 0);
        } else {
          EXPECT_EQ(f.status, FrameStatus::kTruncated) << "frame " << i;
          EXPECT_EQ(f.pixels, nullptr);
        }
      }
    }
  }
}

TEST(Recording, TruncatedHeaderIsAFileError) {
  const std::string path = Temp("full2.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 1), "");
  const auto bytes = ReadAll(path);
  const std::string cut = Temp("cut_header.trrec");
  for (std::size_t size : {std::size_t{0}, std::size_t{7}, std::size_t{255}}) {
    WriteAll(cut, bytes, size);
    RecordingReader reader;
    EXPECT_EQ(reader.open(cut), -EINVAL) << size;
    EXPECT_NE(std::string(reader.reason()).find(cut), std::string::npos) << reader.reason();
  }
}

TEST(Recording, EverySingleByteCorruptionInAFrameIsCaughtAndOnlyThatFrameIsBad) {
  const std::string path = Temp("corrupt_src.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 3), "");
  const auto bytes = ReadAll(path);
  const std::size_t record = RecordBytes(kW * kH);
  const std::size_t frame1 = 256 + record;
  const std::size_t payload_end = 32 + kW * kH;  // padding after it is not covered
  const std::string bad = Temp("corrupt.trrec");
  for (std::size_t off = 0; off < payload_end; ++off) {
    auto copy = bytes;
    copy[frame1 + off] = static_cast<char>(copy[frame1 + off] ^ 0x5A);
    WriteAll(bad, copy, copy.size());
    RecordingReader reader;
    ASSERT_EQ(reader.open(bad), 0);
    EXPECT_EQ(reader.frame(0).status, FrameStatus::kOk);
    const FrameStatus s = reader.frame(1).status;
    if (off < 32)
      EXPECT_EQ(s, FrameStatus::kBadHeader) << "offset " << off;
    else
      EXPECT_EQ(s, FrameStatus::kBadPayload) << "offset " << off;
    EXPECT_EQ(reader.frame(2).status, FrameStatus::kOk) << "offset " << off;
  }
}

TEST(Recording, CorruptFileHeaderIsRejectedWithAReason) {
  const std::string path = Temp("hdr_src.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 1), "");
  const auto bytes = ReadAll(path);
  const std::string bad = Temp("hdr_bad.trrec");
  for (std::size_t off = 0; off < offsetof(RecordingHeader, frame_count); ++off) {
    auto copy = bytes;
    copy[off] = static_cast<char>(copy[off] ^ 0x01);
    WriteAll(bad, copy, copy.size());
    RecordingReader reader;
    EXPECT_NE(reader.open(bad), 0) << "offset " << off;
    EXPECT_STRNE(reader.reason(), "") << "offset " << off;
  }
  // Wrong version: a clear message.
  auto copy = bytes;
  const std::uint32_t v2 = 2;
  std::memcpy(copy.data() + offsetof(RecordingHeader, version), &v2, 4);
  WriteAll(bad, copy, copy.size());
  RecordingReader reader;
  EXPECT_EQ(reader.open(bad), -ENOTSUP);
  EXPECT_NE(std::string(reader.reason()).find("version 2"), std::string::npos) << reader.reason();
}

// A file that shrinks under its reader (truncated, or rewritten by another process's capture
// -o): the reader mapped the file, and touching a page past the new end killed the process with
// SIGBUS (the cell too, replaying). It reads now: the lost frames are truncated.
TEST(Recording, AFileThatShrinksUnderTheReaderGivesTruncatedFramesNotSigbus) {
  const std::string path = Temp("shrinks.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, kFrames), "");
  RecordingReader reader;
  ASSERT_EQ(reader.open(path), 0) << reader.reason();
  ASSERT_EQ(reader.frame(kFrames - 1).status, FrameStatus::kOk);
  const std::uint64_t keep = reader.header().header_size + 2 * reader.header().record_bytes;
  ASSERT_EQ(::truncate(path.c_str(), static_cast<off_t>(keep)), 0);
  EXPECT_EQ(reader.frame(0).status, FrameStatus::kOk);
  EXPECT_EQ(reader.frame(1).status, FrameStatus::kOk);
  for (int i = 2; i < kFrames; ++i)
    EXPECT_EQ(reader.frame(static_cast<std::uint64_t>(i)).status, FrameStatus::kTruncated) << i;
  ASSERT_EQ(::truncate(path.c_str(), 0), 0);
  EXPECT_EQ(reader.frame(0).status, FrameStatus::kTruncated);
}

// Header fields that the CRC seals but that no writer makes: sizes beyond the writer's 65535,
// text fields without their NUL (readers printed on into the next fields), settings that are not
// finite (copied into new recordings and printed as 300-digit numbers or "nan").
TEST(Recording, ImplausibleButSealedHeadersAreRejectedWithAReason) {
  const std::string path = Temp("sealed_src.trrec");
  ASSERT_EQ(WriteRecording(path, kW, kH, 1), "");
  const auto bytes = ReadAll(path);
  struct Case {
    const char* name;
    void (*mutate)(RecordingHeader*);
    const char* expect;
  };
  const Case cases[] = {
      {"width 70000",
       [](RecordingHeader* h) {
         h->width = 70000;
         h->height = 1;
         h->frame_bytes = 70000;
         h->record_bytes = static_cast<std::uint32_t>(RecordBytes(70000));
       },
       "image size 70000x1 out of range 1..65535"},
      {"source_uri", [](RecordingHeader* h) { std::memset(h->source_uri, 'A', 96); },
       "header field source_uri is not NUL-terminated"},
      {"camera_serial", [](RecordingHeader* h) { std::memset(h->camera_serial, 'C', 32); },
       "header field camera_serial is not NUL-terminated"},
      {"rate nan", [](RecordingHeader* h) { h->frame_rate_hz = std::nan(""); },
       "header settings out of range"},
      {"exposure inf", [](RecordingHeader* h) { h->exposure_us = HUGE_VAL; },
       "header settings out of range"},
      {"rate 1e300", [](RecordingHeader* h) { h->frame_rate_hz = 1e300; },
       "header settings out of range"},
  };
  const std::string bad = Temp("sealed_bad.trrec");
  for (const Case& c : cases) {
    auto copy = bytes;
    RecordingHeader h;
    std::memcpy(&h, copy.data(), sizeof h);
    c.mutate(&h);
    h.header_crc = Crc32(&h, offsetof(RecordingHeader, header_crc));
    std::memcpy(copy.data(), &h, sizeof h);
    WriteAll(bad, copy, copy.size());
    RecordingReader reader;
    EXPECT_EQ(reader.open(bad), -EINVAL) << c.name;
    EXPECT_NE(std::string(reader.reason()).find(c.expect), std::string::npos)
        << c.name << ": " << reader.reason();
  }
}

TEST(Recording, WriterRejectsBadArguments) {
  RecordingWriter writer;
  EXPECT_EQ(writer.open(Temp("w.trrec"), 0, 10, PixelFormat::kGrey8, {}), -EINVAL);
  EXPECT_EQ(writer.open("/nonexistent-dir/x.trrec", 10, 10, PixelFormat::kGrey8, {}), -ENOENT);
  EXPECT_NE(std::string(writer.reason()).find("/nonexistent-dir/x.trrec"), std::string::npos);
  ASSERT_EQ(writer.open(Temp("w.trrec"), 10, 10, PixelFormat::kGrey8, {}), 0);
  std::uint8_t px[100] = {};
  EXPECT_EQ(writer.write(px, 5, 0, 0), -EINVAL);  // stride < width
  FrameSlot slot;
  slot.data = px;
  slot.capacity = sizeof(px);
  slot.width = 9;
  slot.height = 10;
  slot.stride = 10;
  EXPECT_EQ(writer.write(slot), -EINVAL);
  EXPECT_EQ(writer.frame_count(), 0u);
}

TEST(Recording, MissingFileNamesThePath) {
  RecordingReader reader;
  EXPECT_EQ(reader.open("/nonexistent/run.trrec"), -ENOENT);
  EXPECT_NE(std::string(reader.reason()).find("/nonexistent/run.trrec"), std::string::npos);
}

}  // namespace
}  // namespace tribors::camera
