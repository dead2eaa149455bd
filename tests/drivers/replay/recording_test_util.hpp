#pragma once
// Helpers shared by the replay-area tests: synthetic frames and recordings.

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "drivers/camera/recording.hpp"

namespace tribors::camera::testing {

/// A deterministic 8-bit test frame: every pixel depends on (x, y, frame).
inline std::vector<std::uint8_t> MakeFrame(int width, int height, int frame) {
  std::vector<std::uint8_t> p(static_cast<std::size_t>(width) * height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      p[static_cast<std::size_t>(y) * width + x] =
          static_cast<std::uint8_t>((x * 7 + y * 13 + frame * 31) & 0xFF);
  return p;
}

/// Writes `frames` frames of width x height with timestamps `period_ns` apart (ids 100 + i).
inline std::string WriteRecording(const std::string& path, int width, int height, int frames,
                                  std::int64_t period_ns = 10'000'000) {
  RecordingWriter writer;
  RecordingMetadata meta;
  std::snprintf(meta.source_uri, sizeof(meta.source_uri), "test:synthetic");
  std::snprintf(meta.camera_model, sizeof(meta.camera_model), "Synthetic");
  std::snprintf(meta.camera_serial, sizeof(meta.camera_serial), "S123");
  meta.exposure_us = 5000.0;
  meta.gain_db = 2.0;
  meta.frame_rate_hz = 1e9 / static_cast<double>(period_ns);
  if (writer.open(path, width, height, PixelFormat::kGrey8, meta) != 0) return writer.reason();
  for (int i = 0; i < frames; ++i) {
    const auto f = MakeFrame(width, height, i);
    if (writer.write(f.data(), width, 100 + i, 1'000'000'000LL + i * period_ns) != 0)
      return writer.reason();
  }
  if (writer.close() != 0) return writer.reason();
  return {};
}

}  // namespace tribors::camera::testing
