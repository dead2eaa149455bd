#pragma once
/// Whether a buffer that Aravis' stream handed back holds the frame GigeSource configured, and
/// where its rows lie. Kept free of Aravis types so that the cases a test camera cannot send
/// (chunk data after the image, row padding, another size or format) are tested directly.

#include <cstddef>
#include <cstdint>
#include <string>

namespace tribors::camera {

/// What the buffer says of itself (arv_buffer_get_*), copied out by the caller.
struct GigeBufferInfo {
  bool complete = false;            ///< status ARV_BUFFER_STATUS_SUCCESS (every packet arrived)
  bool larger_than_buffer = false;  ///< status ARV_BUFFER_STATUS_SIZE_MISMATCH
  std::size_t buffer_size = 0;      ///< [bytes] of the buffers the stream was given
  int payload_type = 0;             ///< ArvBufferPayloadType
  int width = 0, height = 0;        ///< [px] of the image part
  std::uint32_t pixel_format = 0;
  int x_padding = 0;      ///< [bytes] after each row (arv_buffer_get_image_padding)
  std::size_t size = 0;   ///< [bytes] of the image data (arv_buffer_get_image_data)
  bool has_data = false;  ///< the image data pointer is not null
};

/// The frame GigeSource expects: the configured size and the camera's pixel format in effect.
struct GigeExpectedFrame {
  int width = 0, height = 0;
  std::uint32_t pixel_format = 0;
  int bytes_per_pixel = 1;
};

enum class GigeFrameVerdict {
  kUse,               ///< the configured frame; rows `row_stride` bytes apart
  kIncomplete,        ///< packets missing, timed out or aborted: dropped, the next one may be whole
  kLargerThanBuffer,  ///< the camera sent more than a buffer holds (its PayloadSize grew)
  kNotAnImage,        ///< a complete buffer of another payload type (no image part)
  kOtherSize,         ///< a complete image of another width or height
  kOtherFormat,       ///< a complete image of another pixel format
  kTooShort,          ///< less data than its rows and padding need
};

/// ArvBufferPayloadType values (arvbuffer.h, Aravis 0.8) that carry an image GigeSource reads:
/// an image, or an image followed by chunk data (ChunkModeActive on the camera).
inline constexpr int kArvPayloadImage = 0x0001;
inline constexpr int kArvPayloadExtendedChunkData = 0x0005;

/// The verdict on `b`; for kUse, *row_stride is the distance between rows in bytes (width x bytes
/// per pixel plus the row padding).
GigeFrameVerdict CheckGigeFrame(const GigeBufferInfo& b, const GigeExpectedFrame& expected,
                                std::ptrdiff_t* row_stride);

/// What came, against what was expected, in one line (for the source's reason).
std::string DescribeGigeFrame(GigeFrameVerdict verdict, const GigeBufferInfo& b,
                              const GigeExpectedFrame& expected);

}  // namespace tribors::camera
