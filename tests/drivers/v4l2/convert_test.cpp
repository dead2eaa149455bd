// Pixel conversions to 8-bit grey (V4L2 GREY/Y16/YUYV, GigE Mono8/10/12/16): always run.
#include "drivers/camera/convert.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <vector>

namespace tribors::camera {
namespace {

TEST(Convert, CopyGrey8HonoursBothStrides) {
  const std::uint8_t src[2][5] = {{1, 2, 3, 0, 0}, {4, 5, 6, 0, 0}};
  std::uint8_t dst[2][4] = {{9, 9, 9, 9}, {9, 9, 9, 9}};
  CopyGrey8(&src[0][0], 5, 3, 2, &dst[0][0], 4);
  EXPECT_EQ(std::vector<int>(dst[0], dst[0] + 4), (std::vector<int>{1, 2, 3, 9}));
  EXPECT_EQ(std::vector<int>(dst[1], dst[1] + 4), (std::vector<int>{4, 5, 6, 9}));
  std::uint8_t packed[6];
  CopyGrey8(&src[0][0], 5, 3, 2, packed, 3);
  EXPECT_EQ(std::vector<int>(packed, packed + 6), (std::vector<int>{1, 2, 3, 4, 5, 6}));
}

std::vector<std::uint8_t> Le16(const std::vector<unsigned>& values) {
  std::vector<std::uint8_t> out;
  for (unsigned v : values) {
    out.push_back(static_cast<std::uint8_t>(v & 0xFF));
    out.push_back(static_cast<std::uint8_t>(v >> 8));
  }
  return out;
}

TEST(Convert, Y16AndMono16KeepTheHighByte) {
  const auto src = Le16({0x0000, 0x00FF, 0x0100, 0x7F80, 0xFFFF});
  std::uint8_t dst[5];
  Grey16ToGrey8(src.data(), 10, 5, 1, 16, dst, 5);
  EXPECT_EQ(std::vector<int>(dst, dst + 5), (std::vector<int>{0x00, 0x00, 0x01, 0x7F, 0xFF}));
}

TEST(Convert, Mono10And12AreScaledByTheirDepthAndSaturate) {
  const auto ten = Le16({0, 3, 4, 512, 1023, 4000});
  std::uint8_t dst[6];
  Grey16ToGrey8(ten.data(), 12, 6, 1, 10, dst, 6);
  EXPECT_EQ(std::vector<int>(dst, dst + 6), (std::vector<int>{0, 0, 1, 128, 255, 255}));
  const auto twelve = Le16({0, 15, 16, 2048, 4095});
  Grey16ToGrey8(twelve.data(), 10, 5, 1, 12, dst, 5);
  EXPECT_EQ(std::vector<int>(dst, dst + 5), (std::vector<int>{0, 0, 1, 128, 255}));
}

TEST(Convert, Grey16WithRowPadding) {
  // Two rows of 2 pixels, source stride 6 bytes (one padding pixel), destination stride 3.
  const auto src = Le16({0x1000, 0x2000, 0xDEAD, 0x3000, 0x4000, 0xBEEF});
  std::uint8_t dst[6] = {0, 0, 77, 0, 0, 77};
  Grey16ToGrey8(src.data(), 6, 2, 2, 16, dst, 3);
  EXPECT_EQ(std::vector<int>(dst, dst + 6), (std::vector<int>{0x10, 0x20, 77, 0x30, 0x40, 77}));
}

TEST(Convert, YuyvTakesTheLuma) {
  // Y0 U Y1 V  Y2 U Y3 V  per row; 4 pixels x 2 rows, stride 10 (2 bytes padding).
  const std::uint8_t src[2][10] = {{10, 128, 20, 128, 30, 64, 40, 192, 0, 0},
                                   {50, 1, 60, 2, 70, 3, 80, 4, 0, 0}};
  std::uint8_t dst[8];
  YuyvToGrey8(&src[0][0], 10, 4, 2, dst, 4);
  EXPECT_EQ(std::vector<int>(dst, dst + 8), (std::vector<int>{10, 20, 30, 40, 50, 60, 70, 80}));
}

TEST(Convert, Grey8ToGrey16SpansTheFullRange) {
  const std::uint8_t src[3] = {0, 128, 255};
  std::uint8_t dst[6];
  Grey8ToGrey16(src, 3, 3, 1, dst, 6);
  std::uint16_t v[3];
  std::memcpy(v, dst, 6);
  EXPECT_EQ(v[0], 0);
  EXPECT_EQ(v[1], 128 * 257);
  EXPECT_EQ(v[2], 65535);
}

}  // namespace
}  // namespace tribors::camera

namespace tribors::camera {
namespace {

TEST(Convert, Grey16ToGrey16MsbShiftsToTheTop) {
  // Two 12-bit pixels, 0x0ABC and 0x0FFF, little-endian, then row padding.
  const std::uint8_t src[6] = {0xBC, 0x0A, 0xFF, 0x0F, 0x77, 0x77};
  std::uint8_t dst[4] = {};
  Grey16ToGrey16Msb(src, 6, 2, 1, 12, dst, 4);
  EXPECT_EQ(dst[0] | (dst[1] << 8), 0xABC0);
  EXPECT_EQ(dst[2] | (dst[3] << 8), 0xFFF0);
  Grey16ToGrey16Msb(src, 6, 2, 1, 16, dst, 4);  // 16 bits: a plain copy
  EXPECT_EQ(dst[0] | (dst[1] << 8), 0x0ABC);
  // Values wider than 12 bits (stray high bits, a sample above its PGM maxval) saturate instead
  // of wrapping to dark: 0x1000 << 4 would be 0x0000, 0xFFFF << 4 0xFFF0.
  const std::uint8_t wide[4] = {0x00, 0x10, 0xFF, 0xFF};
  Grey16ToGrey16Msb(wide, 4, 2, 1, 12, dst, 4);
  EXPECT_EQ(dst[0] | (dst[1] << 8), 0xFFFF);
  EXPECT_EQ(dst[2] | (dst[3] << 8), 0xFFFF);
}

TEST(Convert, ImageBytesCountsTheLastRowWithoutItsPadding) {
  // V4L2 takes a frame as whole only with this many bytes: 640 x 480 GREY with 704-byte lines
  // needs 479 padded lines and 640 bytes of the last (one row short is not enough).
  EXPECT_EQ(ImageBytes(704, 640, 480, 1), 704u * 479u + 640u);
  EXPECT_LT(704u * 479u, ImageBytes(704, 640, 480, 1));
  EXPECT_EQ(ImageBytes(1280, 640, 480, 2), 1280u * 480u);  // YUYV, no padding
  EXPECT_EQ(ImageBytes(100, 0, 10, 1), 0u);
  EXPECT_EQ(ImageBytes(100, 10, 0, 1), 0u);
  // No 32-bit wrap: 65536 x 65536 x 2 bytes.
  EXPECT_EQ(ImageBytes(131072, 65536, 65536, 2), 131072ull * 65535ull + 131072ull);
}

}  // namespace
}  // namespace tribors::camera
