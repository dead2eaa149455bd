#pragma once
/// Pixel conversions into 8-bit grey, shared by the V4L2 and GigE Vision backends and replay.
/// Plain loops over caller memory: no allocation, any stride (in bytes), rows never overlap.

#include <cstddef>
#include <cstdint>

namespace tribors::camera {

/// Copies 8-bit rows (GREY / Mono8).
void CopyGrey8(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height,
               std::uint8_t* dst, std::ptrdiff_t dst_stride);
/// 8-bit samples of `bits` < 8 significant bits (a PGM of maxval 15 or 100) moved to the top of
/// the byte, as Grey16ToGrey8 keeps the top 8 of 10..16: (v << (8 - bits)), at most 255 (a sample
/// above maxval saturates).
void Grey8Msb(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height, int bits,
              std::uint8_t* dst, std::ptrdiff_t dst_stride);

/// 16-bit little-endian containers holding `significant_bits` (8..16) LSB-aligned values
/// (V4L2 Y10/Y12/Y16 when the data is LSB-aligned, GigE Mono10/Mono12/Mono16) -> 8 bits by
/// keeping the top 8 significant bits: out = value >> (significant_bits - 8), saturated at 255
/// (a 10-bit value above 1023 cannot occur in valid data but must not wrap).
void Grey16ToGrey8(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height,
                   int significant_bits, std::uint8_t* dst, std::ptrdiff_t dst_stride);

/// YUYV 4:2:2 (Y0 U Y1 V per 2 pixels) -> the luma plane. `width` is in pixels.
void YuyvToGrey8(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height,
                 std::uint8_t* dst, std::ptrdiff_t dst_stride);

/// [bytes] the smallest buffer that holds a whole image of `height` rows `stride` bytes apart,
/// each `width` pixels of `bytes_per_pixel`: every row but the last with its padding, the last
/// without (0 for an empty image). 64-bit: no wrap for any 32-bit geometry.
std::uint64_t ImageBytes(std::uint64_t stride, int width, int height, int bytes_per_pixel);

/// 16-bit little-endian LSB-aligned values of `significant_bits` (1..16) -> 16-bit little-endian
/// MSB-aligned (value << (16 - significant_bits)); a value wider than significant_bits (stray
/// high bits, a PGM sample above its maxval) saturates at 0xFFFF instead of wrapping.
void Grey16ToGrey16Msb(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height,
                       int significant_bits, std::uint8_t* dst, std::ptrdiff_t dst_stride);

/// 8-bit -> 16-bit little-endian MSB-aligned (value * 257, so 255 -> 65535).
void Grey8ToGrey16(const std::uint8_t* src, std::ptrdiff_t src_stride, int width, int height,
                   std::uint8_t* dst, std::ptrdiff_t dst_stride);

}  // namespace tribors::camera
