// CheckGigeFrame: which buffers GigeSource hands out, drops or reports, for the cases Aravis'
// fake camera cannot send (chunk data after the image, row padding, another region or format
// set by another program, a payload larger than the buffers).
#include "drivers/camera/gige_frame.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "drivers/camera/convert.hpp"

namespace tribors::camera {
namespace {

constexpr std::uint32_t kMono8 = 0x01080001, kMono16 = 0x01100007;

GigeBufferInfo Whole(int w, int h, std::uint32_t format, int bpp, int padding = 0) {
  GigeBufferInfo b;
  b.complete = true;
  b.payload_type = kArvPayloadImage;
  b.width = w;
  b.height = h;
  b.pixel_format = format;
  b.x_padding = padding;
  b.size = static_cast<std::size_t>(w * bpp + padding) * static_cast<std::size_t>(h);
  b.has_data = true;
  b.buffer_size = b.size;
  return b;
}

TEST(GigeFrame, TheConfiguredFrameIsUsedWithItsRowPadding) {
  const GigeExpectedFrame e{640, 480, kMono8, 1};
  std::ptrdiff_t stride = 0;
  EXPECT_EQ(CheckGigeFrame(Whole(640, 480, kMono8, 1), e, &stride), GigeFrameVerdict::kUse);
  EXPECT_EQ(stride, 640);
  EXPECT_EQ(CheckGigeFrame(Whole(640, 480, kMono8, 1, 16), e, &stride), GigeFrameVerdict::kUse);
  EXPECT_EQ(stride, 656);
  const GigeExpectedFrame e16{640, 480, kMono16, 2};
  EXPECT_EQ(CheckGigeFrame(Whole(640, 480, kMono16, 2, 8), e16, &stride), GigeFrameVerdict::kUse);
  EXPECT_EQ(stride, 1288);
  // The last row's padding may be missing.
  GigeBufferInfo b = Whole(640, 480, kMono8, 1, 16);
  b.size -= 16;
  EXPECT_EQ(CheckGigeFrame(b, e, &stride), GigeFrameVerdict::kUse);
  b.size -= 1;
  EXPECT_EQ(CheckGigeFrame(b, e, &stride), GigeFrameVerdict::kTooShort);
  EXPECT_NE(DescribeGigeFrame(GigeFrameVerdict::kTooShort, b, e).find("16 bytes of padding a row"),
            std::string::npos);
}

TEST(GigeFrame, PaddedRowsAreCopiedWithoutTheirPadding) {
  // 4x3 Mono8 with 3 padding bytes a row (0xEE): the slot gets the pixels only.
  const std::vector<std::uint8_t> data = {1, 2, 3,    4,    0xEE, 0xEE, 0xEE, 5,  6,
                                          7, 8, 0xEE, 0xEE, 0xEE, 9,    10,   11, 12};
  GigeBufferInfo b = Whole(4, 3, kMono8, 1, 3);
  b.size = data.size();  // the last row without its padding
  std::ptrdiff_t stride = 0;
  ASSERT_EQ(CheckGigeFrame(b, {4, 3, kMono8, 1}, &stride), GigeFrameVerdict::kUse);
  std::vector<std::uint8_t> out(12);
  CopyGrey8(data.data(), stride, 4, 3, out.data(), 4);
  EXPECT_EQ(out, (std::vector<std::uint8_t>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12}));
}

TEST(GigeFrame, ChunkDataAfterTheImageIsAllowedOtherPayloadsAreNamed) {
  const GigeExpectedFrame e{640, 480, kMono8, 1};
  std::ptrdiff_t stride = 0;
  GigeBufferInfo b = Whole(640, 480, kMono8, 1);
  b.payload_type = kArvPayloadExtendedChunkData;
  b.size += 64;  // the chunks
  EXPECT_EQ(CheckGigeFrame(b, e, &stride), GigeFrameVerdict::kUse);
  for (int other : {0x0002, 0x0004, 0x0006, 0x000a}) {  // raw data, chunk only, JPEG, multipart
    b.payload_type = other;
    EXPECT_EQ(CheckGigeFrame(b, e, &stride), GigeFrameVerdict::kNotAnImage) << other;
  }
  b.payload_type = 0x0004;
  EXPECT_EQ(DescribeGigeFrame(GigeFrameVerdict::kNotAnImage, b, e).rfind("payload type 4", 0), 0u);
}

TEST(GigeFrame, AnotherRegionOrFormatIsReportedWithBoth) {
  const GigeExpectedFrame e{640, 480, kMono8, 1};
  std::ptrdiff_t stride = 0;
  const GigeBufferInfo big = Whole(1280, 1024, kMono8, 1);
  EXPECT_EQ(CheckGigeFrame(big, e, &stride), GigeFrameVerdict::kOtherSize);
  EXPECT_NE(DescribeGigeFrame(GigeFrameVerdict::kOtherSize, big, e)
                .find("the image is 1280x1024, the configuration 640x480"),
            std::string::npos);
  EXPECT_EQ(CheckGigeFrame(Whole(640, 479, kMono8, 1), e, &stride), GigeFrameVerdict::kOtherSize);
  const GigeBufferInfo deep = Whole(640, 480, kMono16, 2);
  EXPECT_EQ(CheckGigeFrame(deep, e, &stride), GigeFrameVerdict::kOtherFormat);
  EXPECT_NE(DescribeGigeFrame(GigeFrameVerdict::kOtherFormat, deep, e)
                .find("pixel format 0x01100007, configured 0x01080001"),
            std::string::npos);
}

TEST(GigeFrame, IncompleteIsDroppedOversizeAndMissingDataAreReported) {
  const GigeExpectedFrame e{640, 480, kMono8, 1};
  std::ptrdiff_t stride = 0;
  GigeBufferInfo b = Whole(640, 480, kMono8, 1);
  b.complete = false;
  EXPECT_EQ(CheckGigeFrame(b, e, &stride), GigeFrameVerdict::kIncomplete);
  b.larger_than_buffer = true;
  b.buffer_size = 307200;
  EXPECT_EQ(CheckGigeFrame(b, e, &stride), GigeFrameVerdict::kLargerThanBuffer);
  EXPECT_NE(DescribeGigeFrame(GigeFrameVerdict::kLargerThanBuffer, b, e).find("307200-byte"),
            std::string::npos);
  GigeBufferInfo none = Whole(640, 480, kMono8, 1);
  none.has_data = false;
  EXPECT_EQ(CheckGigeFrame(none, e, &stride), GigeFrameVerdict::kTooShort);
  none = Whole(640, 480, kMono8, 1);
  none.x_padding = -4;
  EXPECT_EQ(CheckGigeFrame(none, e, &stride), GigeFrameVerdict::kTooShort);
}

}  // namespace
}  // namespace tribors::camera
