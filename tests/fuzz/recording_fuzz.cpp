// Recordings (.trrec): RecordingReader::open on a file of the input's bytes and every frame read
// as `tribors recording info` reads them (0 .. frame_count()), then the file played through
// ReplaySource (fast pace, 8-bit delivery: grey16 recordings are converted) to its end. A second
// pass makes the header CRC and every complete record's CRCs match, so mutations reach the
// checks behind them.
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "drivers/camera/frame.hpp"
#include "drivers/camera/recording.hpp"
#include "drivers/camera/replay_source.hpp"
#include "tests/fuzz/fuzz_support.hpp"

namespace {

using tribors::camera::FrameStatus;
using tribors::camera::RecordFrameHeader;
using tribors::camera::RecordingHeader;

void Exercise(const std::uint8_t* data, std::size_t size) {
  const std::string path = tribors::fuzz::WriteScratchFile("input.trrec", data, size);
  {
    tribors::camera::RecordingReader reader;
    if (reader.open(path) != 0) {
      if (reader.reason()[0] == '\0') __builtin_trap();
      return;
    }
    std::uint64_t good = 0;
    for (std::uint64_t i = 0; i < reader.frame_count(); ++i) {
      const tribors::camera::RecordedFrame f = reader.frame(i);
      if (f.status == FrameStatus::kOk) {
        if (f.pixels == nullptr || i >= reader.complete_records()) __builtin_trap();
        ++good;
      }
    }
    if (good > reader.complete_records()) __builtin_trap();
    // Frames bigger than the whole input are never allocated: such a file has no frame to play.
    if (reader.complete_records() == 0) return;
  }
  tribors::camera::ReplaySource source(path, {tribors::camera::ReplayPace::kFast, false, 1.0});
  if (source.open() != 0) __builtin_trap();  // the reader opened the same file above
  tribors::camera::StreamConfig config;
  std::vector<std::string> adjustments;
  if (source.configure(config, &adjustments) != 0 || source.start() != 0) return;
  tribors::camera::OwnedFrame frame(static_cast<std::size_t>(config.width) * config.height);
  const std::uint64_t frames = source.reader().frame_count();
  for (std::uint64_t i = 0; i <= frames; ++i) {
    const int rc = source.grab(frame.slot(), 0);
    if (rc == -ENODATA) break;
    if (rc != 0 && rc != -EBADMSG) __builtin_trap();
  }
  source.stop();
  source.close();
}

/// The header CRC, then the frame header and payload CRCs of every complete record.
void FixCrcs(std::vector<std::uint8_t>* bytes) {
  std::uint8_t* p = bytes->data();
  const std::size_t size = bytes->size();
  tribors::fuzz::PatchCrc(p, size, 0, offsetof(RecordingHeader, header_crc),
                          offsetof(RecordingHeader, header_crc));
  RecordingHeader h;
  std::memcpy(&h, p, sizeof h);
  if (h.record_bytes < sizeof(RecordFrameHeader) || h.header_size > size ||
      h.frame_bytes > h.record_bytes - sizeof(RecordFrameHeader))
    return;
  for (std::size_t at = h.header_size; size - at >= h.record_bytes; at += h.record_bytes) {
    const std::size_t payload = at + sizeof(RecordFrameHeader);
    tribors::fuzz::PatchCrc(p, size, payload, payload + h.frame_bytes,
                            at + offsetof(RecordFrameHeader, payload_crc));
    tribors::fuzz::PatchCrc(p, size, at, at + offsetof(RecordFrameHeader, header_crc),
                            at + offsetof(RecordFrameHeader, header_crc));
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Exercise(data, size);
  if (size >= sizeof(RecordingHeader)) {
    std::vector<std::uint8_t> fixed(data, data + size);
    FixCrcs(&fixed);
    Exercise(fixed.data(), fixed.size());
  }
  return 0;
}
