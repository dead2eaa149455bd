#include "drivers/camera/convert.hpp"

#include <algorithm>
#include <cstring>

namespace tribors::camera {

void CopyGrey8(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height,
               std::uint8_t* dst, std::ptrdiff_t dst_stride) {
  if (src_stride == width && dst_stride == width) {
    std::memcpy(dst, src, static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
    return;
  }
  for (int y = 0; y < height; ++y)
    std::memcpy(dst + y * dst_stride, src + y * src_stride, static_cast<std::size_t>(width));
}

void Grey16ToGrey8(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height,
                   int significant_bits, std::uint8_t* dst, std::ptrdiff_t dst_stride) {
  if (significant_bits < 8) significant_bits = 8;
  if (significant_bits > 16) significant_bits = 16;
  const int shift = significant_bits - 8;
  for (int y = 0; y < height; ++y) {
    const std::uint8_t* s = src + y * src_stride;
    std::uint8_t* d = dst + y * dst_stride;
    for (int x = 0; x < width; ++x) {
      const unsigned v =
          static_cast<unsigned>(s[2 * x]) | (static_cast<unsigned>(s[2 * x + 1]) << 8);
      const unsigned o = v >> shift;
      d[x] = static_cast<std::uint8_t>(o > 255u ? 255u : o);
    }
  }
}

void YuyvToGrey8(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height,
                 std::uint8_t* dst, std::ptrdiff_t dst_stride) {
  for (int y = 0; y < height; ++y) {
    const std::uint8_t* s = src + y * src_stride;
    std::uint8_t* d = dst + y * dst_stride;
    for (int x = 0; x < width; ++x)
      d[x] = s[2 * x];
  }
}

void Grey8Msb(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height, int bits,
              std::uint8_t* dst, std::ptrdiff_t dst_stride) {
  const int shift = 8 - std::clamp(bits, 1, 8);
  for (int y = 0; y < height; ++y) {
    const std::uint8_t* s = src + y * src_stride;
    std::uint8_t* d = dst + y * dst_stride;
    for (int x = 0; x < width; ++x)
      d[x] = static_cast<std::uint8_t>(std::min(255, s[x] << shift));
  }
}

void Grey8ToGrey16(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height,
                   std::uint8_t* dst, std::ptrdiff_t dst_stride) {
  for (int y = 0; y < height; ++y) {
    const std::uint8_t* s = src + y * src_stride;
    std::uint8_t* d = dst + y * dst_stride;
    for (int x = 0; x < width; ++x) {
      d[2 * x] = s[x];
      d[2 * x + 1] = s[x];
    }
  }
}

std::uint64_t ImageBytes(std::uint64_t stride, int width, int height, int bytes_per_pixel) {
  if (width <= 0 || height <= 0 || bytes_per_pixel <= 0) return 0;
  return stride * static_cast<std::uint64_t>(height - 1) +
         static_cast<std::uint64_t>(width) * static_cast<std::uint64_t>(bytes_per_pixel);
}

void Grey16ToGrey16Msb(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height,
                       int significant_bits, std::uint8_t* dst, std::ptrdiff_t dst_stride) {
  const int shift = 16 - significant_bits;
  for (int y = 0; y < height; ++y) {
    const std::uint8_t* s = src + y * src_stride;
    std::uint8_t* d = dst + y * dst_stride;
    for (int x = 0; x < width; ++x) {
      const unsigned v = std::min(
          0xFFFFu, (static_cast<unsigned>(s[2 * x]) | (static_cast<unsigned>(s[2 * x + 1]) << 8))
                       << shift);
      d[2 * x] = static_cast<std::uint8_t>(v & 0xFFu);
      d[2 * x + 1] = static_cast<std::uint8_t>((v >> 8) & 0xFFu);
    }
  }
}

}  // namespace tribors::camera
