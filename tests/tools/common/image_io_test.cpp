// tools/common/image_io: images read by the offline tools come out as the cell's cameras deliver
// them (drivers/camera: the top 8 significant bits of a 16-bit sample).
#include "tools/common/image_io.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "tests/support/test_paths.hpp"

namespace tribors::tools {
namespace {

/// An 8-bit ramp of 64x4 pixels: 0, 4, 8, ..., 252 in each row.
cv::Mat Ramp() {
  cv::Mat m(4, 64, CV_8UC1);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      m.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(4 * x);
  return m;
}

/// A binary 16-bit PGM of `ramp` scaled to `maxval` (samples ramp << shift), with a comment.
std::string WritePgm16(const std::string& name, const cv::Mat& ramp, int maxval, int shift) {
  const std::string path = test::TempDir() + "/" + name;
  std::ofstream out(path, std::ios::binary);
  out << "P5\n# a comment line\n" << ramp.cols << " " << ramp.rows << "\n" << maxval << "\n";
  for (int y = 0; y < ramp.rows; ++y)
    for (int x = 0; x < ramp.cols; ++x) {
      const unsigned v = static_cast<unsigned>(ramp.at<std::uint8_t>(y, x)) << shift;
      out.put(static_cast<char>(v >> 8));
      out.put(static_cast<char>(v & 0xff));
    }
  return path;
}

// A 12-bit PGM (maxval 4095) came out 16 times too dark (divided by 257 as if 16-bit): detect
// rejected a frame that the cell, reading the same file through its images: camera, matched.
TEST(ImageIo, SixteenBitPgmsAreScaledByTheirMaxval) {
  const cv::Mat ramp = Ramp();
  for (const auto& [maxval, shift] :
       {std::pair{4095, 4}, std::pair{1023, 2}, std::pair{65535, 8}}) {
    SCOPED_TRACE(maxval);
    const cv::Mat got = ReadGrey(WritePgm16("ramp.pgm", ramp, maxval, shift));
    ASSERT_EQ(got.type(), CV_8UC1);
    EXPECT_EQ(cv::norm(got, ramp, cv::NORM_INF), 0.0);
  }
  // A 16-bit PNG uses all 16 bits: v * 257 reads back as v.
  cv::Mat png16;
  ramp.convertTo(png16, CV_16U, 257.0);
  const std::string png = test::TempDir() + "/ramp16.png";
  ASSERT_TRUE(cv::imwrite(png, png16));
  EXPECT_EQ(cv::norm(ReadGrey(png), ramp, cv::NORM_INF), 0.0);
}

// An 8-bit PGM of maxval 15 came out of OpenCV as 0..15 (`lines` found 33 segments instead of
// 139); it now reads as the cell's images: camera reads it: the samples at the top of the byte.
TEST(ImageIo, EightBitPgmsOfASmallMaxvalAreScaledAsTheCellScalesThem) {
  const std::string path = test::TempDir() + "/shallow.pgm";
  std::ofstream(path, std::ios::binary) << "P5\n# four bits\n4 1\n15\n"
                                        << std::string("\x00\x01\x0f\x14", 4);
  const cv::Mat got = ReadGrey(path);
  ASSERT_EQ(got.type(), CV_8UC1);
  EXPECT_EQ(got.at<std::uint8_t>(0, 0), 0);
  EXPECT_EQ(got.at<std::uint8_t>(0, 1), 16);
  EXPECT_EQ(got.at<std::uint8_t>(0, 2), 240);
  EXPECT_EQ(got.at<std::uint8_t>(0, 3), 255);
  const std::string full = test::TempDir() + "/full.pgm";
  std::ofstream(full, std::ios::binary) << "P5\n2 1\n200\n" << std::string("\x01\xc8", 2);
  EXPECT_EQ(ReadGrey(full).at<std::uint8_t>(0, 1), 200);  // 8 significant bits: as stored
}

}  // namespace
}  // namespace tribors::tools
