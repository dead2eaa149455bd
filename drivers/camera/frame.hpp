#pragma once
/// A caller-owned frame slot: the memory a FrameSource writes one frame into. The caller allocates
/// it once (OwnedFrame, or its own memory) sized for the configured stream; grab() fills it and
/// never allocates. Pixels are always tightly described by width, height, stride and format.

#include <cstddef>
#include <cstdint>
#include <memory>

#include "core/image.hpp"

namespace tribors::camera {

/// Pixel formats a source delivers and a recording stores. Values are part of the .trrec ABI.
enum class PixelFormat : std::uint32_t {
  kGrey8 = 1,   ///< 8 bits per pixel
  kGrey16 = 2,  ///< 16 bits per pixel, little-endian, all 16 bits significant (MSB-aligned)
};

/// [bytes] per pixel of a format (0 for an unknown value).
constexpr int BytesPerPixel(PixelFormat format) {
  switch (format) {
    case PixelFormat::kGrey8:
      return 1;
    case PixelFormat::kGrey16:
      return 2;
  }
  return 0;
}
const char* PixelFormatName(PixelFormat format);

/// One frame. Memory is not owned: `data` points at `capacity` bytes the caller provides.
struct FrameSlot {
  std::uint8_t* data = nullptr;
  std::size_t capacity = 0;  ///< [bytes] available at `data`

  // Filled by FrameSource::grab():
  int width = 0;              ///< [px]
  int height = 0;             ///< [px]
  std::ptrdiff_t stride = 0;  ///< [bytes] between row starts
  PixelFormat format = PixelFormat::kGrey8;
  std::uint64_t frame_id = 0;     ///< the source's id (camera frame counter, recorded id, index)
  std::uint64_t sequence = 0;     ///< [frames] delivered by this source since start(), from 0
  std::int64_t timestamp_ns = 0;  ///< [ns] capture time (camera/recorded clock, see the source)

  /// The frame as an 8-bit view (empty unless format is kGrey8).
  [[nodiscard]] ImageView view() const {
    if (format != PixelFormat::kGrey8) return {};
    return {data, width, height, stride};
  }
  [[nodiscard]] std::size_t bytes() const {
    return static_cast<std::size_t>(stride) * static_cast<std::size_t>(height);
  }
};

/// A slot that owns its memory, allocated once at construction.
class OwnedFrame {
 public:
  explicit OwnedFrame(std::size_t capacity)
      : memory_(new std::uint8_t[capacity > 0 ? capacity : 1]) {
    slot_.data = memory_.get();
    slot_.capacity = capacity;
  }
  FrameSlot& slot() { return slot_; }
  const FrameSlot& slot() const { return slot_; }

 private:
  std::unique_ptr<std::uint8_t[]> memory_;
  FrameSlot slot_;
};

}  // namespace tribors::camera
