#include "drivers/camera/gige_frame.hpp"

#include <cinttypes>
#include <cstdio>

namespace tribors::camera {

namespace {

/// [bytes] the image data a frame of `w` x `h` needs with `stride` bytes between rows (the last
/// row's padding may be left out).
std::size_t NeededBytes(int w, int h, int bytes_per_pixel, std::ptrdiff_t stride) {
  if (w <= 0 || h <= 0) return 0;
  return static_cast<std::size_t>(stride) * static_cast<std::size_t>(h - 1) +
         static_cast<std::size_t>(w) * static_cast<std::size_t>(bytes_per_pixel);
}

std::ptrdiff_t Stride(const GigeBufferInfo& b, const GigeExpectedFrame& e) {
  return static_cast<std::ptrdiff_t>(e.width) * e.bytes_per_pixel + b.x_padding;
}

}  // namespace

GigeFrameVerdict CheckGigeFrame(const GigeBufferInfo& b, const GigeExpectedFrame& expected,
                                std::ptrdiff_t* row_stride) {
  if (b.larger_than_buffer) return GigeFrameVerdict::kLargerThanBuffer;
  if (!b.complete) return GigeFrameVerdict::kIncomplete;
  if (b.payload_type != kArvPayloadImage && b.payload_type != kArvPayloadExtendedChunkData)
    return GigeFrameVerdict::kNotAnImage;
  if (b.width != expected.width || b.height != expected.height) return GigeFrameVerdict::kOtherSize;
  if (b.pixel_format != expected.pixel_format) return GigeFrameVerdict::kOtherFormat;
  if (b.x_padding < 0 || !b.has_data ||
      b.size < NeededBytes(expected.width, expected.height, expected.bytes_per_pixel,
                           Stride(b, expected)))
    return GigeFrameVerdict::kTooShort;
  *row_stride = Stride(b, expected);
  return GigeFrameVerdict::kUse;
}

std::string DescribeGigeFrame(GigeFrameVerdict verdict, const GigeBufferInfo& b,
                              const GigeExpectedFrame& e) {
  char line[256];
  switch (verdict) {
    case GigeFrameVerdict::kUse:
      std::snprintf(line, sizeof(line), "%dx%d, as configured", b.width, b.height);
      break;
    case GigeFrameVerdict::kIncomplete:
      std::snprintf(line, sizeof(line), "incomplete (packets missing, timed out or aborted)");
      break;
    case GigeFrameVerdict::kLargerThanBuffer:
      std::snprintf(line, sizeof(line),
                    "the camera sent more than the %zu-byte buffers hold (its PayloadSize grew: "
                    "was the region, format or chunk data changed by another program?)",
                    b.buffer_size);
      break;
    case GigeFrameVerdict::kNotAnImage:
      std::snprintf(line, sizeof(line),
                    "payload type %d carries no image (expected an image, with or without chunk "
                    "data after it: check the camera's multipart and chunk settings)",
                    b.payload_type);
      break;
    case GigeFrameVerdict::kOtherSize:
      std::snprintf(line, sizeof(line),
                    "the image is %dx%d, the configuration %dx%d (was the camera's region changed "
                    "by another program?)",
                    b.width, b.height, e.width, e.height);
      break;
    case GigeFrameVerdict::kOtherFormat:
      std::snprintf(line, sizeof(line),
                    "pixel format 0x%08" PRIx32 ", configured 0x%08" PRIx32
                    " (was PixelFormat changed by another program?)",
                    b.pixel_format, e.pixel_format);
      break;
    case GigeFrameVerdict::kTooShort:
      if (!b.has_data || b.x_padding < 0)
        std::snprintf(line, sizeof(line), "no image data (padding %d bytes a row)", b.x_padding);
      else
        std::snprintf(line, sizeof(line),
                      "%zu bytes of image data, a %dx%d frame of %d byte(s) a pixel with %d "
                      "bytes of padding a row needs %zu",
                      b.size, e.width, e.height, e.bytes_per_pixel, b.x_padding,
                      NeededBytes(e.width, e.height, e.bytes_per_pixel, Stride(b, e)));
      break;
  }
  return line;
}

}  // namespace tribors::camera
